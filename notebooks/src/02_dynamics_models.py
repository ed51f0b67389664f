# %% [markdown]
# # 02 · Dynamics models: DDM against the Gaussian ensemble (Table I, Fig. 2, Fig. 3)
#
# Every model of T(s' | s, a) the paper names, trained on the same by-trajectory training split and
# scored on the held-out trajectories:
#
# * **DDM (EDM)**: the EDM-preconditioned denoiser D(x; σ | s, a) (Eq. 4–5) with the residual MLP of
#   Appendix F, sampled with EDM's sampler (few-step Euler by default: Heun with ≤ 3 steps diverges),
#   **plain** and **Bayesian** (Bayes-by-backprop layers, Sec. III-B: the DDM the IRL runs use);
# * **DDM (ScoreSDE)**: the same network as the noise model of a VE, VP or sub-VP score SDE (Eq. 1–3);
# * **Ensemble**: the ML-IRL Gaussian ensemble (7 members, 5 elites, 4×200 SiLU, Δs targets).
#
# **How the metrics are computed.** *One sample*: one sampled s' per held-out input (for the ensemble
# a random elite's Gaussian sample, for a DDM one sampler run). *Mean prediction*: the ensemble's
# elite mean, a DDM's average of 8 samples. RMSD is over raw (unnormalised) state entries; Pearson is
# over the *flattened* entries of s' (as the paper's magnitudes suggest) and, because s' ≈ s inflates
# it, also over flattened Δs = s' − s. Mean ± sample std (ddof = 1) over the seeds; the per-seed
# values are in `table1-dynamics-per-seed`. The paper's numbers (D4RL) sit in the same table; ours
# are on the data source in its `data` column (D4RL when the D4RL files are in `$D4RL_DATASET_DIR`).
#
# **Datasets and seeds.** The budget's `dynamics_datasets`, else its `datasets`
# (`Budget.table1_datasets()`): at `cpu` the medium datasets of all four environments (fitting is
# cheap next to IRL), at `smoke` hopper only; seeds `Budget.table1_seeds()` (3 at `cpu`). The NFE
# sweep and the s'/Δs comparison use the first dataset.

# %% tags=["parameters"]
dataset = "hopper-medium-v2"
budget = "smoke"
seeds = None
device = "cpu"
out_dir = None
datasets = None               # None: the budget's Table I datasets
results_dir = None            # None: <repo>/results

# %%
import os
import pandas as pd
import matplotlib.pyplot as plt

from docirl import plots
from docirl.experiments import reporting
from docirl.config import get_budget
from docirl.data import load_dataset
from docirl.data.stats import source_label
from docirl.data.registry import train_heldout_split
from docirl.dynamics import bayes_tuning
from docirl.dynamics.ddm import ddm_config_for
from docirl.dynamics.analysis import accuracy_vs_nfe, heldout_metrics, mean_pm_std
from docirl.dynamics.table1 import TABLE1_MODELS, paper_table1_frame, per_seed_frame, table1_frame, table1_metrics
from docirl.dynamics.sampler import SamplerConfig
from docirl.dynamics.store import fit_cached_dynamics, load_or_train_dynamics
from docirl.experiments.parallel import default_workers, run_jobs
from docirl.experiments.runs import dynamics_dir

plots.set_style()
cfg = get_budget(budget)
seeds = list(cfg.table1_seeds()) if seeds is None else list(seeds)
datasets = list(datasets or cfg.table1_datasets())
out_dir = reporting.resolve_out_dir(out_dir, budget)
results = reporting.results_root(results_dir)
KINDS = {"ddm": "Diffusion (DDM)", "ensemble": "Ensemble"}  # Fig. 2 and the NFE sweep

# %% [markdown]
# ## Train (or load) every model
# Models are cached under `results/<budget>/dynamics/<dataset>/<kind>/seed<k>/`, the same place the
# IRL runs read them from, so nothing is trained twice.

# %%
# Fit whatever is not cached yet, side by side (one process per core, one torch thread each), then load.
fit_jobs = [dict(kind=spec.kind, dataset=ds, budget=budget, seed=seed, device=device, replace_stale=True,
                 overrides=spec.overrides, directory=dynamics_dir(results, budget, ds, name, seed))
            for ds in datasets for name, spec in TABLE1_MODELS.items() for seed in seeds]
fit_jobs += [dict(kind="ddm", dataset=datasets[0], budget=budget, seed=seed, device=device, replace_stale=True,
                  overrides={"target": "next"}, directory=dynamics_dir(results, budget, datasets[0], "ddm-next", seed))
             for seed in seeds]  # the s'-target variant compared below
run_jobs(fit_cached_dynamics, fit_jobs, default_workers(device, len(fit_jobs)), desc="dynamics models",
         label=lambda job: job["directory"])

models, heldouts, sources = {}, {}, {}
for ds in datasets:
    data = load_dataset(ds, budget=budget, seed=0)
    sources[ds] = source_label(data)
    for seed in seeds:
        _, heldouts[ds, seed] = train_heldout_split(data, cfg, seed)
        for name, spec in TABLE1_MODELS.items():
            models[ds, name, seed] = load_or_train_dynamics(spec.kind, data, cfg, seed, dynamics_dir(results, budget, ds, name, seed),
                                                            device, overrides=spec.overrides, progress=False)
meta = reporting.provenance(budget, ", ".join(sorted(set(sources.values()))), seeds, device, datasets=datasets)
print({ds: src for ds, src in sources.items()})

# %% [markdown]
# ## Table I: held-out accuracy, the paper's numbers beside ours
# The last column compares the paper's orderings (its DDM against its ensemble, in RMSD and in
# Pearson) with ours (the Bayesian DDM against the ensemble, one-sample means over seeds).

# %%
per_seed = {(ds, name): {s: table1_metrics(models[ds, name, s], heldouts[ds, s], rows=10_000, seed=s, n_mean=8)
                         for s in seeds} for ds in datasets for name in TABLE1_MODELS}
table1 = table1_frame(per_seed, sources)
source_text = ", ".join(sorted(set(sources.values())))
reporting.save_table(table1.reset_index().set_index("dataset"), "table1-dynamics", out_dir, meta,
                     caption=f"Table I (ours on {source_text}; the paper's on D4RL): held-out RMSD (raw units) "
                             "and flattened Pearson of one sample and of the mean prediction, mean ± sample std "
                             f"over seeds {seeds}")
reporting.save_table(per_seed_frame(per_seed, sources).set_index("dataset"), "table1-dynamics-per-seed", out_dir, meta,
                     caption=f"Table I per seed (ours on {source_text})")
paper = paper_table1_frame()
reporting.save_table(paper, "table1-paper", out_dir, {**meta, "data_source": "the paper (D4RL)"},
                     caption="Table I as published (D4RL), for comparison only")
table1

# %% [markdown]
# ## The Bayesian DDM's posterior, chosen by measurement
# A Bayesian DDM should predict as accurately as the plain one while its epistemic term (Eq. 7) rises
# off the data. `docirl.dynamics.bayes_tuning` fit the plain DDM and Bayesian DDMs with several initial
# posterior stds on a *tuning* seed that no table uses, and scored both prediction rules (one posterior
# draw shared by the batch, or the posterior-mean weights); `ddm_config_for`'s defaults are its choice.
# The committed measurement (`reports/bench/bayes_tuning.json`, its command and machine in
# `reports/bench/bayes_tuning.md`) is below. What it shows: with the plain ELBO (KL weight 1) the
# posterior std grows to 0.02–0.05 from every initialisation and the one-sample RMSD stays well above
# the plain DDM's whichever prediction rule is used (the training noise, not the rule, costs the
# accuracy); a tempered KL (weight 0.01) keeps the std near its start, matches the plain DDM, and the
# epistemic term still rises off-data (ratios > 1), from a much smaller on-data value.

# %%
tuning = bayes_tuning.load_result(os.path.join(reporting.REPO_ROOT, "reports", "bench", "bayes_tuning.json"))
print(bayes_tuning.describe_settings(tuning))
chosen = bayes_tuning.chosen_defaults(tuning)  # the most accurate Bayesian case whose epistemic term rises off-data
print("measured best:", chosen)
print("this budget's DDM:", {k: getattr(ddm_config_for(budget), k) for k in chosen})
bayes_tuning.tuning_table(tuning)

# %% [markdown]
# ## Fig. 2: parameter counts
# One DDM against the *whole* ensemble (all 7 members, which is what is stored and evaluated).

# %%
# NBVAL_CHECK_OUTPUT
counts = pd.DataFrame({KINDS[k]: [models[ds, k, seeds[0]].num_parameters() for ds in datasets] for k in KINDS},
                      index=pd.Index(datasets, name="dataset"))
print(counts.to_string())
fig, ax = plt.subplots()
counts.plot.bar(ax=ax, rot=0)
ax.set(ylabel="parameters", title="Model size (Fig. 2)")
reporting.save_figure(fig, "fig2-parameters", out_dir, meta)

# %% [markdown]
# ## Fig. 3: held-out Pearson against training steps
# From each Table I model's fit history (the ensemble evaluates once per epoch, the DDMs every
# `eval_every` steps), one line per seed.

# %%
import json
fig, axes = plt.subplots(1, len(datasets), figsize=(5 * len(datasets), 3.4), squeeze=False)
for ax, ds in zip(axes[0], datasets):
    for i, (name, spec) in enumerate(TABLE1_MODELS.items()):
        label = spec.label
        for seed in seeds:
            path = os.path.join(results, budget, "dynamics", ds, name, f"seed{seed}", "fit_history.json")
            with open(path) as f:
                hist = json.load(f)
            if "heldout_pearson_delta" in hist:
                ax.plot(hist["step"], hist["heldout_pearson_delta"], color=f"C{i}", alpha=0.8,
                        label=label if seed == seeds[0] else None)
    ax.set(title=ds, xlabel="training steps", ylabel="held-out Pearson (Δs)")
    ax.legend(fontsize=8)
fig.tight_layout()
reporting.save_figure(fig, "fig3-convergence", out_dir, meta)

# %% [markdown]
# ## Accuracy against sampler steps (NFE)
# The DDM's cost per next state is its number of network evaluations. Euler uses N evaluations,
# Heun 2N − 1. The ensemble costs one (batched) forward pass of 7 members.

# %%
ds0 = datasets[0]
ddm = models[ds0, "ddm", seeds[0]]
samplers = [SamplerConfig(kind=k, steps=n, sigma_max=ddm.config.sigma_max)
            for k, ns in (("euler", (1, 2, 3, 4, 6, 10)), ("heun", (4, 8, 18))) for n in ns]
nfe = pd.DataFrame(accuracy_vs_nfe(ddm, heldouts[ds0, seeds[0]], samplers, rows=5000, seed=0))
ens = heldout_metrics(models[ds0, "ensemble", seeds[0]], heldouts[ds0, seeds[0]], rows=5000, seed=0)
reporting.save_table(nfe.set_index("sampler").round(4), f"ddm-nfe-{ds0}", out_dir, meta,
                     caption=f"DDM accuracy against sampler steps on {ds0} (seed {seeds[0]})")
fig, ax = plt.subplots()
for i, (kind, grp) in enumerate(nfe.groupby("sampler")):
    ax.plot(grp["nfe"], grp["rmsd"], "o-", color=f"C{i}", label=f"DDM {kind}")
ax.axhline(ens["rmsd"], color="k", ls="--", label="ensemble")
ax.set(xscale="log", xlabel="network evaluations per sample (NFE)", ylabel="held-out RMSD", title=ds0)
ax.legend(fontsize=8)
reporting.save_figure(fig, f"ddm-nfe-{ds0}", out_dir, meta)
nfe

# %% [markdown]
# ## Predicting s' or Δs?
# The DDM can generate the next state itself (`target="next"`) or the change Δs = s' − s
# (`target="delta"`, the default). Both are z-scored with training statistics. We train the
# s'-variant with the same budget and seeds and keep the better one as the default; the table shows
# why: Pearson on s' hides the difference (s' ≈ s), RMSD and Pearson on Δs show it.

# %%
target_rows = []
for seed in seeds:
    data = load_dataset(ds0, budget=budget, seed=0)
    ddm_next = load_or_train_dynamics("ddm", data, cfg, seed, dynamics_dir(results, budget, ds0, "ddm-next", seed),
                                      device, overrides={"target": "next"}, progress=False)
    for name, model in (("Δs (default)", models[ds0, "ddm", seed]), ("s'", ddm_next)):
        target_rows.append({"target": name, "seed": seed,
                            **heldout_metrics(model, heldouts[ds0, seed], rows=10_000, seed=seed)})
targets = pd.DataFrame(target_rows).groupby("target")[["rmsd", "pearson", "pearson_delta"]].agg(
    lambda v: mean_pm_std(v))
reporting.save_table(targets, f"ddm-target-{ds0}", out_dir, meta, caption=f"DDM target: s' vs Δs on {ds0}")
targets
