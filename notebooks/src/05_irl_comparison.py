# %% [markdown]
# # 05 · Offline IRL: ML-IRL, CLARE and Ours (Table II)

# %% [markdown]
# **Running this notebook.** Interactively: `make lab` (JupyterLab on `notebooks/` with the project's
# kernel), then open `05_irl_comparison.ipynb`; the budget (`smoke`, `cpu` or `paper`), the dataset and the seeds
# are set in the parameters cell below. The source of truth is `notebooks/src/05_irl_comparison.py`: the `.ipynb`
# is built from it (`python -m docirl.pipeline build --execute notebooks/src/05_irl_comparison.py`, which also
# re-runs the committed copy at `smoke`), so an edit made only in the notebook is lost at the next build.
# Run interactively (`out_dir = None`), its figures and tables go to
# `reports/interactive/<budget>/figures/` and `.../tables/` (not tracked by git); `make paper` and
# `python -m docirl.pipeline run 05_irl_comparison --budget <budget>` write to `reports/<budget>/` instead.
#
# **Cost.** `reports/index-<budget>.md` lists, for every figure and table this notebook writes at that
# budget, the wall-clock time its run took to reach it (with what it read cached or in the ledger).
# At `cpu` every (dataset, method, seed) is an IRL run with its own dynamics model: hours of fits
# and runs unless `ledger/` holds their records or `results/<budget>/irl/` their finished runs
# (then it only reads them); `methods` in the parameters cell runs a subset.

# %% [markdown]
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
#   halfcheetah-medium (`docs/deviations.md`; `docirl.irl.methods`). Labels with the term say "+BC", and the column
#   **ML-IRL + BC** (the ensemble ML-IRL with the same term, a docirl control) separates the term's
#   effect from the DDM's.
#
# Four more docirl rows make each step from one column to the next change one thing:
#
# * **BC**: behaviour cloning of the same expert demonstrations (`docirl.irl.bc`: the same actor network,
#   as many gradient steps as ML-IRL's SAC, no reward, no model). IRL has to beat it to be worth its cost.
# * **ML-IRL + BC, no penalty**: ML-IRL + BC without the ensemble's penalty λu. Against ML-IRL + BC it
#   measures that penalty.
# * **ML-IRL + DDM, no penalty** (+BC): Ours without U and Z. Ours against it is the paper's claim (the
#   penalty helps); against ML-IRL + BC, no penalty it is the model's contribution alone (the ensemble
#   and the DDM, neither penalised).
# * **Ours-E** (a labelled variant, not the paper's method): Ours with U = the spread of three plain
#   DDMs trained from different initialisations (`ours-seeds-epistemic`, `docirl.dynamics.ddm_seeds`),
#   the field's usual epistemic term for a learned model. Against ML-IRL + DDM, no penalty it asks
#   whether a U that rises with the model's error helps, as opposed to a penalty that stays off.
#
# The columns appear in that order: BC, ML-IRL, ML-IRL + BC, ML-IRL + BC no penalty, ML-IRL + DDM no
# penalty, Ours, Ours-E, CLARE. See `docs/deviations.md` for why each docirl addition exists.
#
# **The reward output.** On tasks that terminate (Hopper, Walker2d, Ant) a learned reward that can be
# negative makes falling attractive: with ML-IRL's clamped reward the policy learned to fall (measured;
# `docs/deviations.md`). docirl's starting point was therefore a non-negative output (`sigmoid`) on those
# tasks and ML-IRL's clamp on HalfCheetah (`docirl.irl.methods.reward_output`). The tuning re-chose it on
# the tuning seeds: the ML-IRL family (ML-IRL and its controls, ML-IRL + DDM, Ours, Ours-E) uses the
# `sigmoid` output on every task, CLARE the `clamp` (its public code's linear output, within docirl's
# bounds) on every task (`docirl.irl.methods.CHOICES`; `reports/<budget>/tuning.md`).
#
# **The learner never sees the true reward**: it gets copies of the dataset and demonstrations whose
# rewards are NaN. Evaluation alone reads the true reward: the learned policy runs ≥ 10 deterministic
# episodes in the real Gymnasium MuJoCo environment; "reward gain" is the raw return (as in Table II)
# and we also give a normalised score (D4RL's references on D4RL data, the stand-in's own random and
# expert returns on the stand-in). Every cell is mean ± std over seeds. Each run lives in
# `results/<budget>/irl/<dataset>/<method>/seed<k>/` and resumes after an interruption; a complete run
# is not recomputed.
#
# ## The objectives
#
# **Offline ML-IRL** (Zeng et al. 2023) learns the reward r_θ whose soft-optimal policy in the
# conservative model MDP makes the expert's actions most likely, a bi-level problem:
#
# $$\max_\theta\; \mathbb{E}_{\tau\sim\pi_E}\Big[\sum_t \gamma^t \log \pi_\theta(a_t\mid s_t)\Big]
# \quad\text{s.t.}\quad \pi_\theta = \arg\max_\pi\; \mathbb{E}_{\pi,\hat T}\Big[\sum_t \gamma^t\big(r_\theta(s_t,a_t) - \lambda\,u(s_t,a_t) + \alpha\,\mathcal{H}(\pi(\cdot\mid s_t))\big)\Big],$$
#
# with u the ensemble's MOPO-family penalty (e.g. $u = \max_i \|\sigma_i(s,a)\|_2$). The lower level is
# solved by SAC in the model; the upper level by the gradient of paper Eq. 11,
#
# $$\nabla_\theta J(\theta) = \mathbb{E}_{(s,a)\sim\mathcal{D}^E}\big[\nabla_\theta r_\theta(s,a)\big] - \mathbb{E}_{(s,a)\sim\pi}\big[\nabla_\theta r_\theta(s,a)\big],$$
#
# i.e. docirl minimises $\overline{r_\theta}_{\,\pi} - \overline{r_\theta}_{\,E}$, the agent side being the policy
# rolled out in the model from the demonstrations' initial states.
#
# **CLARE** (Yue et al. 2023) instead weights the offline tuples by the model's uncertainty. With
# $\tilde u = u / \max_{\mathcal D} u$, a threshold $u_0$, $N_D = |\mathcal D|$, $N_E = |\mathcal D^E|$: tuples with
# $\tilde u < u_0$ get $w_+ = \frac{N_D}{N_E}\frac{n_{\text{high},E}}{n_{\text{low}}}$, expert tuples with $\tilde u > u_0$ get
# $w_- = -\frac{N_D}{N_E}$, the rest 0, and $z = 1 + \overline{w}_{\mathcal D}$. The reward minimises
#
# $$\mathcal{L}(\theta) = z\,\mathbb{E}_{\hat T,\pi}[r_\theta] - \mathbb{E}_{\mathcal D}[w\,r_\theta] - \mathbb{E}_{\mathcal D^E}[r_\theta] + \lambda z\,\frac{\sum_{\text{model}} r_\theta^2 + \sum_{\mathcal D} r_\theta^2}{n_{\text{model}} + n_{\mathcal D}},$$
#
# and its policy is SAC in the model with the behaviour-cloning term $0.25\,(-\log \pi(a_E\mid s_E))$.
#
# **Ours** (paper Eq. 8) keeps ML-IRL's reward update and changes the policy's Bellman target in
# the DDM:
#
# $$Q(s,a) \leftarrow r_\theta(s,a) + \alpha\,\mathcal{H}(\pi(\cdot\mid s)) - \delta\,U(s,a) - \eta\,Z(s,a) + \gamma\,\mathbb{E}_{s'\sim\hat T(s,a;\phi)}[V(s')],
# \qquad U = U_{\text{aleatoric}} + U_{\text{epistemic}},$$
#
# with TSR (Eq. 9) $Z(s,a) = \exp(-\mathrm{Var}[s'])$ as printed (`literal`) or $Z = 1 - \exp(-\mathrm{Var}[s'])$
# (`stability`, penalising variance as the text intends; notebook 04). Var[s'] is the mean over
# state dimensions of the sampled next states' variance (z-units²).
#
# **δ and η by a rule** (the paper gives neither; `docirl.irl.methods.ddm_penalty_coefficients`): U and
# Z are each divided by their mean over the offline data (computed once per run, `u_scale`, `z_scale`),
# and $\delta = \eta = \rho\,c$ with $c$ the reward's output bound (10) and $\rho = 0.3$, so on data-like
# transitions each term costs 3/10 of the reward bound on average; only where U or Z exceed their
# on-data level does the penalty grow. $\rho$ was chosen by the tuning protocol (`docirl.tuning.plan`:
# tuning seeds 100-102 only, a rule stated before the runs; `reports/<budget>/tuning.md`) among 0.1 (the
# value before the tuning), 0.3 and the control $\rho = 0$ (no penalty: measured, never chosen, and
# reported as its own row, ML-IRL + DDM without a penalty). The adopted values are
# `docirl.irl.methods.CHOICES`.
#
# **Survival bias and the reward floor.** On the tasks that terminate (Hopper, Walker2d, Ant) a
# penalised reward below 0 makes ending the episode worth more than going on. docirl's default before
# the tuning floored it there, $\tilde r = \max\big(r_\theta - \text{penalty},\ \min(r_\theta, 0)\big)$
# (`PenaltyConfig.reward_floor`); the tuning measured that guard against Eq. 8 as printed (no floor)
# and chose **no floor**, so the reported runs use Eq. 8 as printed. The learner logs the share of
# model transitions whose penalised
# reward would be negative (`penalized_negative_fraction`, from the learned reward only).

# %% tags=["parameters"]
dataset = "hopper-medium-v2"
budget = "smoke"
seeds = None
device = "cpu"
out_dir = None
datasets = None               # None: the budget's datasets
results_dir = None
workers = None                # parallel runs (None: one per CPU core, one on a GPU)
methods = None                # None: all of Table II's methods; else docirl names, e.g. ["mlirl", "ours-stability"]

# %%
import numpy as np
import pandas as pd
import matplotlib.pyplot as plt

from docirl import plots
from docirl.experiments import (provenance, select_methods, TABLE2_METHODS, curves_with_final, expert_gap_table, irl_jobs, reference_returns, aggregate_comparison, expert_demonstrations, get_task,
                                learned_vs_true_reward, learning_curve, load_dataset, paper_table2, parse_dataset_name,
                                per_seed_values, random_policy_return, read_summary, reporting, results_table,
                                run_experiments, score_matrices, setup, source_label, statistics_frame)

from docirl.experiments.report import cells_table, normalised_per_seed

cfg, seeds, datasets, out_dir, results = setup(budget, seeds, datasets, out_dir, results_dir, experiment="comparison")
METHODS = select_methods(TABLE2_METHODS, methods)  # label -> method; "+BC": docirl's BC term, "ML-IRL+BC" its control
sources = {ds: source_label(load_dataset(ds, cfg)) for ds in datasets}
meta = reporting.provenance(budget, ", ".join(sorted(set(sources.values()))), seeds, device, datasets=datasets)

# %% [markdown]
# ## Run (or resume) every (dataset, method, seed)
# A run the ledger (`ledger/`, tracked in git) holds with this configuration is restored from its record
# and not recomputed; a run computed here is recorded there when it completes.

# %%
from docirl.experiments import run_records

# One worker process per CPU core (one on a GPU), one torch thread each; a run whose inputs changed
# (e.g. new behaviour policies, hence new data) is moved aside to `<run>.stale-<time>` and rerun.
summaries = run_experiments(irl_jobs(METHODS.values(), datasets, seeds), cfg, out_dir=results, device=device,
                            workers=workers, replace_stale=True)
meta["ledger"] = run_records.sources_phrase(results, budget, datasets, METHODS.values(), seeds)  # which runs the ledger gave
print(meta["ledger"])

# %% [markdown]
# ## Table II: reward gain (raw return in the real environment)

# %%
table2 = results_table(results, budget, datasets, METHODS, seeds, key="final_return_mean")
# Normalised score: D4RL's reference scores only on D4RL data; on the stand-in its own random and
# expert returns (a stand-in score is never read against D4RL's references)
references = {ds: reference_returns(ds, cfg) for ds in datasets}
d4rl_data = {ds: sources[ds].startswith("D4RL") for ds in datasets}
per_seed_normalised = normalised_per_seed(per_seed_values(results, budget, datasets, METHODS, seeds),
                                          per_seed_values(results, budget, datasets, METHODS, seeds, key="final_normalized_mean"),
                                          references, d4rl_data)
normalised = cells_table(per_seed_normalised, METHODS, datasets)
scales = ", ".join(sorted(set(per_seed_normalised["scale"].dropna())))
paper = paper_table2(datasets)
reporting.save_table(table2, "table2-irl", out_dir, meta, caption=f"Table II (ours): raw return, {provenance.seeds_phrase(seeds)}")
reporting.save_table(normalised, "table2-irl-normalized", out_dir, meta,
                     caption=f"Table II (ours): normalised score 100 (R - R_random) / (R_expert - R_random), against {scales}")
reporting.save_table(paper, "table2-paper", out_dir, provenance.published(meta, datasets),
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
# `rliable` (`docirl.irl.statistics`). Across datasets, on the normalised scores above: each method's IQM
# and the probability that Ours improves on it, P(Ours > X), with 95% intervals. Intervals are
# computed from five seeds on (`MIN_SEEDS_FOR_INTERVAL`); with fewer the table gives the range of the
# seeds (`min`, `max`, `interval` column) and the interval columns are empty (nan).

# %%
per_seed = per_seed_values(results, budget, datasets, METHODS, seeds, key="final_return_mean")
seed_stats = statistics_frame(per_seed).set_index("dataset")
reporting.save_table(seed_stats.round(2), "table2-irl-statistics", out_dir, meta,
                     caption="Table II (ours): per-seed raw returns, mean, sample std, IQM and its 95% CI")
normalised_runs = score_matrices(per_seed_normalised.drop(columns="scale"))
OURS = "Ours (+BC)"  # the comparison's target; a --methods selection without it has no P(Ours > method)
aggregate = aggregate_comparison(normalised_runs, target=OURS) if OURS in METHODS else "Ours not selected (--methods)"
if OURS in METHODS:
    reporting.save_table(aggregate.round(3), "table2-irl-aggregate", out_dir, meta,
                         caption=f"IQM of the normalised score (against {scales}) over datasets x seeds, and P(Ours > method); "
                                 "95% CIs from five seeds on")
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
gaps = expert_gap_table(results, budget, datasets, METHODS, seeds, references)
if len(gaps):
    reporting.save_table(gaps.round(3).reset_index().set_index("dataset"), "irl-expert-gap", out_dir, meta,
                         caption="Mean return of each method against a random policy's and the expert's return")
gaps

# %% [markdown]
# ## Learning curves (real return at the evaluation iterations)
# Every seed a thin line (`s<k>`), the mean over seeds thick. The periodic evaluations use fewer
# episodes than the final one; the last point of each curve (the dot) is the run's **final
# evaluation**, the number in Table II. Horizontal lines: a random policy, the offline data's mean
# trajectory return and the expert's return.

# %%
curves = {(ds, label): curves_with_final(results, budget, ds, method, seeds)
          for ds in datasets for label, method in METHODS.items()}
fig = plots.learning_curves_figure(
    curves, datasets, METHODS, references,
    note=f"{budget} budget, {', '.join(sorted(set(sources.values())))}; periodic points: min(5, {cfg.eval_episodes}) "
         f"deterministic episodes; final point: {cfg.eval_episodes} episodes (Table II).")
reporting.save_figure(fig, "irl-learning-curves", out_dir, meta,
                      caption="Real return (true reward, evaluation only) of each method's policy against IRL iteration, "
                              f"one panel per dataset: thick lines the mean over seeds {seeds}, thin lines one seed each "
                              "(labelled `s<k>`), the dot the final evaluation (the Table II value). Horizontal lines, "
                              "labelled in the panel: a random policy, the offline data's mean trajectory return and the "
                              "expert. Look at which methods rise above the behaviour data and whether any collapses "
                              "after its peak.")

# %% [markdown]
# ## Where the policy goes: model error, uncertainty and the model's optimism
# At every evaluation the runner also measures, on the states and actions the policy visits in the
# real environment (evaluation only, `docirl.measure.diagnostics`; the learner never sees them):
# the model's one-step error there relative to its error on the offline data, the method's own
# uncertainty U there relative to the data, and how much more learned reward the policy collects in
# the model than in the environment over the same episodes. A penalty that can keep the policy where
# the model is right has its U ratio rise with the error ratio; a growing model − env gap is the
# policy exploiting the model. Thin lines are seeds, thick lines their mean.

# %%
diag_curves = {(ds, label, column): learning_curve(results, budget, ds, method, seeds, key=column)
               for ds in datasets for label, method in METHODS.items() for column, _ in plots.DIAGNOSTIC_PANELS}
u_labels = {(ds, label): plots.u_quantity(method, ds, cfg) for ds in datasets for label, method in METHODS.items()}
fig = plots.diagnostics_grid(diag_curves, datasets, list(METHODS), u_labels)
reporting.save_figure(fig, "irl-diagnostics", out_dir, meta,
                      caption="Diagnostics at each evaluation, on the states and actions the policy visits in the real "
                              "environment, one row per dataset: the model's one-step error there relative to its error "
                              "on the offline data (log y), the method's own uncertainty U there relative to the data "
                              "(log y; U is a different quantity per method, named beside each row), Spearman's rank "
                              "correlation of U with the model's error on those states, and the learned return r_θ "
                              "collected in the model minus in the environment over the same episodes. Thick lines: the "
                              f"mean over seeds {seeds}; thin: one seed. Look at whether a method's U ratio rises with "
                              "its error ratio, and whether the model − env gap grows as the policy exploits the model.")

# %% [markdown]
# What the diagnostics say, per method, between each method's best evaluation (seed mean) and its
# last one: did the model's error on the policy's states grow, did U grow with it, and did the policy
# start collecting learned reward in the model that it does not get in the environment? A method
# whose final evaluation is below 80% of its own peak (median over seeds of final / own peak) is
# called a collapse, and for a collapse the sentence names the cause the diagnostics measure.

# %%
from IPython.display import Markdown
from docirl.experiments import conclusions

eval_curves = {(ds, label): learning_curve(results, budget, ds, method, seeds)
               for ds in datasets for label, method in METHODS.items()}
Markdown(conclusions.collapse_diagnostics(eval_curves, diag_curves, datasets, list(METHODS)))

# %% [markdown]
# ## Learned vs true reward
# On the expert demonstrations (evaluation only). IRL recovers a reward up to shaping and scale, so a
# positive correlation, not equality, is what to look for.

# %%
import textwrap

REWARD_METHODS = {label: method for label, method in METHODS.items() if method != "bc"}  # BC learns no reward
cols = min(3, max(len(REWARD_METHODS), 1))
rows_per_ds = -(-len(REWARD_METHODS) // cols)
fig, axes = plt.subplots(len(datasets) * rows_per_ds, cols, figsize=(4.2 * cols, 3.4 * len(datasets) * rows_per_ds),
                         squeeze=False)
for ax in axes.ravel():
    ax.axis("off")
for r, ds in enumerate(datasets):
    demos = expert_demonstrations(ds, cfg)
    for k, (label, method) in enumerate(REWARD_METHODS.items()):
        ax = axes[r * rows_per_ds + k // cols][k % cols]
        ax.axis("on")
        name = textwrap.fill(label, 30)
        try:
            true, learned = learned_vs_true_reward(results, budget, ds, method, seeds[0], demos)
        except FileNotFoundError:
            ax.set_title(f"{ds}\n{name}: not run", fontsize=10)
            continue
        ax.scatter(true, learned, s=3, alpha=0.4, color=plots.method_style(method)["color"])
        ax.set_title(f"{ds}\n{name}\nr = {np.corrcoef(true, learned)[0, 1]:.2f} (seed {seeds[0]})", fontsize=10)
        ax.set(xlabel="true reward per step (evaluation only)", ylabel="learned reward r_θ (no unit)" if k % cols == 0 else "")
fig.tight_layout()
reporting.save_figure(fig, "irl-reward-scatter", out_dir, {**meta, "seeds": seeds[:1]},  # one seed's reward
                      caption="Learned reward r_θ (no unit) against the true reward per step on the expert "
                              f"demonstrations (evaluation only), one panel per dataset and method that learns a reward (BC "
                              f"learns none), seed {seeds[0]}; r in each title is Pearson's correlation. IRL recovers a reward up to shaping and scale: look "
                              "for a positive correlation, not for equality.")

# %% [markdown]
# ## Why CLARE's reward barely moves (tuning seeds)
# CLARE trains its reward with 50 Adam steps at 5e-5 in the whole run, as its public code does (one "reward
# step" is one gradient step on one minibatch of 5000 model tuples from a replay of every outer iteration's
# rollouts, 5000 weighted data and 5000 expert tuples), and its
# SAC carries a behaviour-cloning term. Four suspects could leave such a CLARE measuring "SAC + BC", each with a
# test fixed before it was read (`docirl.tuning.clare_diagnosis`; its docstring gives the reasoning):
#
# * **(a1) Q at its fixed point.** With a near-constant reward r̄ the corrected critic should settle near
#   (r̄ + αH)/(1 − γ); far above it, Q runs away on actions the data never showed (CLARE has no Bellman penalty).
# * **(a2) Cloning steers the actor** when the BC term's gradient exceeds the Q term's.
# * **(b) Survival is never taught** when 5-step rollouts from expert states almost never reach a terminal
#   state: a non-negative reward then never says that falling is bad.
# * **(c) The reward does not move**: the expert-minus-model contrast stays small; `l2_pull` (2λz r̄) above 1
#   says the L2 term outweighs each contrastive term, as with a sigmoid output that starts at 5.
# * **(d) The published critic** (bootstrap × done: a one-step critic) runs as a labelled variant beside the
#   corrected one; it is measured, never chosen.
#
# The floor docirl holds its CLARE to: a learned reward that correlates positively with the true reward on
# the expert data and on the policy's own states, and on hopper a return at least behaviour cloning's. These
# read the tuning seeds' ledger records only (no reported seed); a check waits until every tuning seed is in.
# The last paragraph below is generated (`clare_diagnosis.finding`): for the CLARE that Table II reports (the
# adopted reward output), the floor's verdict and the suspects that hold in every one of its runs.

# %%
from IPython.display import display

from docirl.tuning import clare_diagnosis

if clare_diagnosis.has_tuning_grid(cfg):
    clare_found = clare_diagnosis.diagnosis(cfg, results)
    display(pd.DataFrame(clare_found["floor"]).set_index("variant"))
    display(pd.DataFrame(clare_found["suspects"]).set_index("suspect"))
    display(Markdown("**Floor:** " + clare_diagnosis.floor_summary(clare_found["floor"]) + "."))
    display(Markdown(clare_found["finding"]))
else:
    display(Markdown(f"The {budget} budget reports the tuning seeds, so it has no tuning runs to read."))

# %% [markdown]
# ## One change per step
# Each row compares two columns that differ in one thing (`docirl.claims.TABLE2_STEPS`), by the claims
# page's rule read on "A above B": Welch's 95% interval of A − B over the seeds. The row *the penalty U + TSR
# helps* is the paper's claim with the penalty isolated; *a U that tracks the model's error (Ours-E) helps*
# asks whether Ours-E beats ML-IRL + DDM without a penalty, and its verdict here is the answer.

# %%
from docirl import claims as claims_rules

display(Markdown(claims_rules.STEP_RULE + "."))
display(pd.DataFrame(claims_rules.step_rows(claims_rules.cells_from_seeds(per_seed), datasets)).set_index("dataset"))

# %% [markdown]
# ## What we see
# Built from the per-seed final returns above (so it stays true when the numbers change): per
# dataset, which method comes out ahead, Ours against each baseline with the paper's difference on
# D4RL beside it, and how far Ours gets from a random policy towards the expert.

# %%
from docirl.experiments import PAPER_TABLE2

paper_means = {}
for ds in datasets:
    task, level = parse_dataset_name(ds)
    paper_means[ds] = {k: conclusions.leading_number(v) for k, v in PAPER_TABLE2[(level, task)].items()}
Markdown(f"{budget} budget, {', '.join(sorted(set(sources.values())))}, seeds {seeds}. "
         + (conclusions.irl_comparison(per_seed, OURS, {label: key for label, key in {
             "Off. ML-IRL": "mlirl", "CLARE": "clare", "Off. ML-IRL+BC (control)": ""}.items() if label in METHODS},
             paper_means, references) if OURS in METHODS else "Ours was not selected (--methods): no comparison."))
