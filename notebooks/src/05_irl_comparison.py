# %% [markdown]
# # 05 · Offline IRL: ML-IRL, CLARE and Ours (Table II)
#
# Three learners, each recovering a reward from expert demonstrations and an offline dataset, with a
# policy trained by SAC inside a learned dynamics model:
#
# * **ML-IRL** (Zeng et al.): Gaussian ensemble, MOPO-family penalty −λu, reward gradient Eq. 11;
# * **CLARE** (Yue et al.): ensemble, uncertainty-weighted reward objective, SAC with a BC term;
# * **Ours** = ML-IRL + DDM + U + TSR (Eq. 8): Q ← r_θ + αH − δU − ηZ + γE[V(s')], with
#   U = U_aleatoric + U_epistemic from the Bayesian DDM and Z from TSR in the *stability* orientation
#   (notebook 04; the literal orientation is in notebook 06). **docirl adds CLARE's BC term** (weight
#   0.25 on expert pairs) to ML-IRL's SAC whenever the model is the DDM. This is not in the paper. The
#   reason was measured in notebook 03: the DDM's U hardly rises on off-data *actions*. Without the
#   term, ML-IRL's SAC exploited those actions, and Ours fell below a random policy on
#   halfcheetah-medium (README; `docirl.irl.methods`). Labels with the term say "+BC", and the column
#   **ML-IRL + BC** (the ensemble ML-IRL with the same term, a docirl control) separates the term's
#   effect from the DDM's.
#
# On tasks that terminate (Hopper, Walker2d, Ant) every method uses a non-negative reward output
# (`sigmoid`, `docirl.irl.methods.reward_output`): with ML-IRL's clamped reward the learned reward turns
# negative on the agent's states and the policy learns to fall (measured; see README). HalfCheetah keeps
# ML-IRL's clamp.
#
# **The learner never sees the true reward**: it gets copies of the dataset and demonstrations whose
# rewards are NaN. Evaluation alone reads the true reward: the learned policy runs ≥ 10 deterministic
# episodes in the real Gymnasium MuJoCo environment; "reward gain" is the raw return (as in Table II)
# and we also give the D4RL-normalised score. Every cell is mean ± std over seeds. Each run lives in
# `results/<budget>/irl/<dataset>/<method>/seed<k>/` and resumes after an interruption; a complete run
# is not recomputed.

# %% tags=["parameters"]
dataset = "hopper-medium-v2"
budget = "smoke"
seeds = None
device = "cpu"
out_dir = None
datasets = None               # None: the budget's datasets
results_dir = None
workers = None                # parallel runs (None: one per CPU core, one on a GPU)

# %%
import numpy as np
import pandas as pd
import matplotlib.pyplot as plt

from docirl import envs, plots
from docirl.experiments import reporting
from docirl.config import get_budget
from docirl.data import load_dataset
from docirl.data.stats import source_label
from docirl.data.registry import expert_demonstrations, parse_dataset_name
from docirl.evaluate import random_policy_return
from docirl.irl.statistics import aggregate_comparison, score_matrices, statistics_frame
from docirl.experiments.report import (TABLE2_METHODS, learned_vs_true_reward, learning_curve, paper_table2, per_seed_values,
                               read_summary, results_table)
from docirl.experiments.runs import run_experiments

plots.set_style()
cfg = get_budget(budget)
seeds = list(cfg.seeds) if seeds is None else list(seeds)
datasets = list(cfg.datasets) if not datasets else list(datasets)
out_dir = reporting.resolve_out_dir(out_dir, budget)
results = reporting.results_root(results_dir)
METHODS = TABLE2_METHODS  # label -> method; "+BC": docirl's BC term, "ML-IRL+BC" its control
sources = {ds: source_label(load_dataset(ds, budget=budget)) for ds in datasets}
meta = reporting.provenance(budget, ", ".join(sorted(set(sources.values()))), seeds, device, datasets=datasets)

# %% [markdown]
# ## Run (or resume) every (dataset, method, seed)

# %%
# One worker process per CPU core (one on a GPU), one torch thread each; a run whose inputs changed
# (e.g. new behaviour policies, hence new data) is moved aside to `<run>.stale-<time>` and rerun.
summaries = run_experiments([(method, ds, seed) for ds in datasets for method in METHODS.values() for seed in seeds],
                            budget, out_dir=results, device=device, workers=workers, replace_stale=True)

# %% [markdown]
# ## Table II: reward gain (raw return in the real environment)

# %%
table2 = results_table(results, budget, datasets, METHODS, seeds, key="final_return_mean")
normalised = results_table(results, budget, datasets, METHODS, seeds, key="final_normalized_mean")
paper = paper_table2(datasets)
reporting.save_table(table2, "table2-irl", out_dir, meta, caption="Table II (ours): raw return, mean±sample std over seeds")
reporting.save_table(normalised, "table2-irl-normalized", out_dir, meta, caption="Table II (ours): D4RL-normalised score")
reporting.save_table(paper, "table2-paper", out_dir, {**meta, "data_source": "the paper (D4RL)"},
                     caption="Table II as published (D4RL raw returns), for comparison only")
table2

# %%
normalised

# %%
paper

# %% [markdown]
# ## Statistics over seeds
# Per-seed final returns of every cell, mean ± sample std (ddof = 1), and the interquartile mean
# (IQM: the mean of the middle 50% of runs) with a 95% stratified-bootstrap interval, computed with
# `rliable` (`docirl.irl.statistics`). Across datasets, on D4RL-normalised scores: each method's IQM
# and the probability that Ours improves on it, P(Ours > X), with 95% intervals. With fewer than two
# seeds an interval is undefined (nan).

# %%
per_seed = per_seed_values(results, budget, datasets, METHODS, seeds, key="final_return_mean")
seed_stats = statistics_frame(per_seed).set_index("dataset")
reporting.save_table(seed_stats.round(2), "table2-irl-statistics", out_dir, meta,
                     caption="Table II (ours): per-seed raw returns, mean, sample std, IQM and its 95% CI")
normalised_runs = score_matrices(per_seed_values(results, budget, datasets, METHODS, seeds,
                                                 key="final_normalized_mean"))
aggregate = aggregate_comparison(normalised_runs, target="Ours (+BC)")
reporting.save_table(aggregate.round(3), "table2-irl-aggregate", out_dir, meta,
                     caption="IQM of the D4RL-normalised score over datasets x seeds, and P(Ours > method), 95% CIs")
seed_stats

# %%
aggregate

# %% [markdown]
# ## How far from the expert?
# The expert's return is that of the behaviour policy that generated the expert data (stand-in) or
# D4RL's reference expert score (real D4RL data). The random return is measured here: uniformly
# random actions in the same (Gymnasium v5) environment, 10 episodes, the floor a learned policy must
# clearly beat.

# %%
gap_rows = []
for ds in datasets:
    task, _ = parse_dataset_name(ds)
    expert_data = load_dataset(f"{task}-expert-v2", budget=budget)
    expert_return = (expert_data.meta.get("policy_info") or {}).get("return_mean", envs.get_task(task).ref_max_score)
    random_return = random_policy_return(task).return_mean
    for label, method in METHODS.items():
        for seed in seeds:
            s = read_summary(results, budget, ds, method, seed)
            if s:
                gap_rows.append({"dataset": ds, "method": label, "seed": seed, "return": s["final_return_mean"],
                                 "random return": random_return, "expert return": expert_return,
                                 "fraction of expert": s["final_return_mean"] / expert_return})
gaps = pd.DataFrame(gap_rows)
if len(gaps):
    gaps = gaps.groupby(["dataset", "method"])[["return", "random return", "expert return", "fraction of expert"]].mean()
    reporting.save_table(gaps.round(3).reset_index().set_index("dataset"), "irl-expert-gap", out_dir, meta,
                         caption="Mean return of each method against a random policy's and the expert's return")
gaps

# %% [markdown]
# ## Learning curves (real return at the evaluation iterations)

# %%
fig, axes = plt.subplots(1, len(datasets), figsize=(5 * len(datasets), 3.4), squeeze=False)
for ax, ds in zip(axes[0], datasets):
    for i, (label, method) in enumerate(METHODS.items()):
        it, values = learning_curve(results, budget, ds, method, seeds)
        if values.size:
            ax.plot(it, values.mean(0), color=f"C{i}", label=label)
            ax.fill_between(it, values.mean(0) - values.std(0), values.mean(0) + values.std(0), color=f"C{i}", alpha=0.2)
    ax.set(title=ds, xlabel="IRL iteration", ylabel="real return")
    ax.legend(fontsize=8)
fig.tight_layout()
reporting.save_figure(fig, "irl-learning-curves", out_dir, meta)

# %% [markdown]
# ## Where the policy goes: model error, uncertainty and the model's optimism
# At every evaluation the runner also measures, on the states and actions the policy visits in the
# real environment (evaluation only, `docirl.irl.diagnostics`; the learner never sees them):
# the model's one-step error there relative to its error on the offline data, the method's own
# uncertainty U there relative to the data, and how much more learned reward the policy collects in
# the model than in the environment over the same episodes. A penalty that can keep the policy where
# the model is right has its U ratio rise with the error ratio; a growing model − env gap is the
# policy exploiting the model. Thin lines are seeds, thick lines their mean.

# %%
diag_curves = {(ds, label, column): learning_curve(results, budget, ds, method, seeds, key=column)
               for ds in datasets for label, method in METHODS.items() for column, _ in plots.DIAGNOSTIC_PANELS}
fig = plots.diagnostics_grid(diag_curves, datasets, list(METHODS))
reporting.save_figure(fig, "irl-diagnostics", out_dir, meta)

# %% [markdown]
# ## Learned vs true reward
# On the expert demonstrations (evaluation only). IRL recovers a reward up to shaping and scale, so a
# positive correlation, not equality, is what to look for.

# %%
fig, axes = plt.subplots(len(datasets), len(METHODS), figsize=(4 * len(METHODS), 3.2 * len(datasets)), squeeze=False)
for r, ds in enumerate(datasets):
    demos = expert_demonstrations(ds, budget=budget)
    for c, (label, method) in enumerate(METHODS.items()):
        ax = axes[r][c]
        try:
            true, learned = learned_vs_true_reward(results, budget, ds, method, seeds[0], demos)
        except FileNotFoundError:
            ax.set_title(f"{label}: not run")
            continue
        ax.scatter(true, learned, s=3, alpha=0.4)
        ax.set(title=f"{ds}\n{label}: r={np.corrcoef(true, learned)[0, 1]:.2f}", xlabel="true reward", ylabel="learned reward")
fig.tight_layout()
reporting.save_figure(fig, "irl-reward-scatter", out_dir, meta)
