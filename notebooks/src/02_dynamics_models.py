# %% [markdown]
# # 02 · Dynamics models: DDM against the Gaussian ensemble (Table I, Fig. 2, Fig. 3)

# %% [markdown]
# **Running this notebook.** Interactively: `make lab` (JupyterLab on `notebooks/` with the project's
# kernel), then open `02_dynamics_models.ipynb`; the budget (`smoke`, `cpu` or `paper`), the dataset and the seeds
# are set in the parameters cell below. The source of truth is `notebooks/src/02_dynamics_models.py`: the `.ipynb`
# is built from it (`python -m docirl.pipeline build --execute notebooks/src/02_dynamics_models.py`, which also
# re-runs the committed copy at `smoke`), so an edit made only in the notebook is lost at the next build.
# Run interactively (`out_dir = None`), its figures and tables go to
# `reports/interactive/<budget>/figures/` and `.../tables/` (not tracked by git); `make paper` and
# `python -m docirl.pipeline run 02_dynamics_models --budget <budget>` write to `reports/<budget>/` instead.
#
# **Cost.** `reports/index-<budget>.md` lists, for every figure and table this notebook writes at that
# budget, the wall-clock time its run took to reach it (with what it read cached or in the ledger).
# At `cpu` and `paper` it fits every Table I model on several datasets and seeds: hours of fits
# unless the fitted models are cached under `results/<budget>/dynamics/` or their records are in
# `ledger/` (then it only reads them).

# %% [markdown]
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
# (`Budget.default_datasets("dynamics")`): at `cpu` the medium datasets of all four environments
# (fitting is cheap next to IRL), at `smoke` hopper only; seeds `Budget.default_seeds("dynamics")`
# (3 at `cpu`). The NFE sweep and the s'/Δs comparison use the first dataset.
#
# ## What each model computes
#
# **DDM (EDM preconditioning, Karras et al. 2022).** The network F_φ is wrapped so that its input
# and output have unit scale at every noise level σ. With x the noisy z-scored target (Δs) and
# σ_d = 1 (the targets are z-scored):
#
# $$D_\phi(x;\sigma \mid s,a) = c_{\mathrm{skip}}(\sigma)\,x + c_{\mathrm{out}}(\sigma)\,F_\phi\big(c_{\mathrm{in}}(\sigma)\,x,\; c_{\mathrm{noise}}(\sigma) \mid s,a\big),$$
#
# $$c_{\mathrm{skip}} = \frac{\sigma_d^2}{\sigma^2+\sigma_d^2},\quad c_{\mathrm{out}} = \frac{\sigma\,\sigma_d}{\sqrt{\sigma^2+\sigma_d^2}},\quad c_{\mathrm{in}} = \frac{1}{\sqrt{\sigma^2+\sigma_d^2}},\quad c_{\mathrm{noise}} = \tfrac14 \ln\sigma .$$
#
# At small σ the skip path passes x through (D ≈ x); at large σ the network's output is the whole
# prediction. **Training** minimises the denoising loss of paper Eq. 4 with EDM's noise distribution
# and weight, plus, for the Bayesian layers, the KL term of the ELBO (N training transitions). EDM's
# images use P_mean = −1.2, P_std = 1.2; docirl's DDM trains at P_mean = 1.2 (a measured choice, shown
# below in "The noise range"):
#
# $$\mathcal{L}(\phi) = \mathbb{E}_{(s,a,y)\sim\mathcal{D},\ \ln\sigma\sim\mathcal{N}(P_{\mathrm{mean}},\,P_{\mathrm{std}}^2),\ n\sim\mathcal{N}(0,\sigma^2 I)}\Big[\lambda(\sigma)\,\big\|D_\phi(y+n;\sigma\mid s,a) - y\big\|_2^2\Big] + \frac{\mathrm{KL}\big(q(\phi)\,\|\,p(\phi)\big)}{N},\qquad \lambda(\sigma) = \frac{1}{c_{\mathrm{out}}(\sigma)^2}.$$
#
# The denoiser gives the score (Eq. 5), $\nabla_x \log p(x;\sigma) = (D_\phi(x;\sigma) - x)/\sigma^2$, which
# the sampler integrates from σ_max down to 0 to draw s' = s + Δs.
#
# **Ensemble (ML-IRL / MBPO).** Member i predicts a Gaussian over the raw Δs, mean μ_i(s,a) and
# log-variance ℓ_i(s,a) (soft-clamped between learnable bounds ℓ_max, ℓ_min). Each member minimises
# the Gaussian negative log-likelihood (up to constants) on its bootstrap sample, averaged over the
# batch of B rows and the d state dimensions:
#
# $$\mathcal{L}_i = \frac{1}{Bd}\sum_{b=1}^{B}\sum_{j=1}^{d}\Big[\big(\mu_{i,j}(s_b,a_b) - \Delta s_{b,j}\big)^2 e^{-\ell_{i,j}(s_b,a_b)} + \ell_{i,j}(s_b,a_b)\Big],$$
#
# summed over members, plus $0.01\,(\sum\ell_{\max} - \sum\ell_{\min})$ and per-layer weight decay. A
# prediction picks a random elite and samples $s' = s + \mu_i + e^{\ell_i/2}\,\varepsilon$.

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
import numpy as np
import pandas as pd
import matplotlib.pyplot as plt

from docirl import ledger, plots
from docirl.tuning import noise_range
from docirl.experiments import model_records
from docirl.experiments.model_records import fit_history_curves, fit_time_frame, parameter_frame, table1_book
from docirl.experiments import (PAPER_TABLE1, TABLE1_MODELS, bayes_tuning, ddm_config_for, load_dataset, mean_pm_std,
                                paper_table1_frame, per_seed_frame, reporting, setup, source_label, table1_frame)

cfg, seeds, datasets, out_dir, results = setup(budget, seeds, datasets, out_dir, results_dir, experiment="dynamics")
KINDS = {"ddm": "Diffusion (DDM)", "ensemble": "Ensemble"}  # Fig. 2 and the NFE sweep

# %% [markdown]
# ## Train (or read from the ledger) every model
# Each (dataset, model, seed)'s Table I scores, fit history, fit time and parameter count are a record
# in the ledger (`ledger/`, tracked in git; `docirl.experiments.model_records`): a record whose key (the
# model's config, the data's fingerprint, the scoring protocol) matches is read as it is. Only the
# models the ledger lacks are fitted (side by side, one process per core, one torch thread each),
# cached under `results/<budget>/dynamics/<dataset>/<model>/seed<k>/` (shared with the IRL runs),
# scored and recorded. `DOCIRL_LEDGER=` (empty) recomputes everything.

# %%
book = table1_book(results, cfg, datasets, seeds, device=device)
sources = {ds: source_label(load_dataset(ds, cfg, seed=0)) for ds in datasets}
meta = reporting.provenance(budget, ", ".join(sorted(set(sources.values()))), seeds, device, datasets=datasets,
                            ledger=book.source_summary())
print(book.source_summary())

# %% [markdown]
# ## Table I: held-out accuracy, the paper's numbers beside ours
# The last column compares the paper's orderings (its DDM against its ensemble, in RMSD and in
# Pearson) with ours (the Bayesian DDM against the ensemble, one-sample means over seeds).

# %%
per_seed = book.per_seed()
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
# ## What each model's fit cost
# Table I compares models trained for the budget's gradient steps (`dynamics_train_steps`; the
# ensemble stops early when its holdout loss stops improving). The wall-clock of each fit, on the
# machine that made the cached models (one torch thread per fit, two fits side by side), says what
# each row got for its accuracy. The learning rate stays constant for the DDMs: a cosine decay was
# measured on a tuning seed and did not help (`DDMConfig.lr_schedule`).

# %%
fit_times = fit_time_frame(book, datasets, TABLE1_MODELS)
reporting.save_table(fit_times.set_index("dataset"), "table1-fit-time", out_dir, meta,
                     caption=f"Wall-clock of each Table I model's fit (mean ± sample std over seeds {seeds}; "
                             f"{meta.get('hardware', 'this machine')})")
fit_times

# %% [markdown]
# ## The Bayesian DDM's posterior, chosen by measurement
# A Bayesian DDM should predict as accurately as the plain one while its epistemic term (Eq. 7) rises
# off the data. `docirl.tuning.bayes_tuning` fit the plain DDM and Bayesian DDMs with several initial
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
print("this budget's DDM:", {k: getattr(ddm_config_for(cfg), k) for k in chosen})
bayes_tuning.tuning_table(tuning)

# %% [markdown]
# ## The noise range: where training puts its noise levels, where the sampler starts
# EDM trains the denoiser on ln σ ~ N(P_mean, P_std²) (Eq. 4) and samples from σ_max down to σ_min
# (EDM's schedule). EDM's image settings, P_mean = −1.2 and σ_max = 80, were made for 18+-step
# samplers; docirl's rollout sampler takes 3 Euler steps, which query the network at σ_max, at an
# intermediate σ of order 1 and at σ_min, so how well training covers those levels decides what a
# sample is worth. `docirl.tuning.noise_range` fitted the plain DDM under several training
# distributions on a *tuning* seed (no table uses it) and sampled each fit from several σ_max with the
# rollout sampler. The committed measurements (`reports/bench/noise_range*.json`, one per dataset,
# each with its command, machine and the share of training noise levels at or above each σ_max in the
# `.md` beside it) are below: one-sample held-out RMSD, mean ± std over evaluation draws. The rule
# (`noise_range.common_best`): among the settings measured on every dataset, the lowest mean
# one-sample RMSD relative to each dataset's best; `DDMConfig` takes its result. The printed lines
# compare it with this budget's DDM and with docirl's setting before the measurement (P_mean −1.2,
# σ_max 20). The *variance* sampler of the uncertainty terms keeps its own ceiling,
# `DDMConfig.variance_sigma_max` = 20: from 80, 18 Heun steps overstate a small spread by 12%.

# %%
noise = noise_range.committed_results(os.path.join(reporting.REPO_ROOT, "reports", "bench"))
noise_setting = (ddm_config_for(cfg).P_mean, ddm_config_for(cfg).sigma_max)  # this budget's DDM
noise_best = noise_range.common_best(noise)
print(f"rule's choice: P_mean {noise_best[0]:g}, sigma_max {noise_best[1]:g} (RMSD relative to each dataset's best: "
      + ", ".join(f"{ds} {v:.3f}" for ds, v in noise_best[2].items()) + f"); this budget's DDM: P_mean "
      f"{noise_setting[0]:g}, sigma_max {noise_setting[1]:g}")
for ds_noise, result in noise.items():
    print(f"{ds_noise}: {noise_range.compare_with(result, *noise_setting)}")
pd.concat({ds_noise: noise_range.rmsd_grid(result) for ds_noise, result in noise.items()}, names=["dataset"])

# %% [markdown]
# ## Fig. 2: parameter counts
# One DDM against the *whole* ensemble (all 7 members, which is what is stored and evaluated). The
# DDM's layers are Bayesian: each weight has a posterior mean μ and a scale ρ, so the stored DDM
# counts two numbers per weight. The middle bar is the DDM without the ρ's, the size a non-Bayesian
# copy of the same network would have.

# %%
# NBVAL_CHECK_OUTPUT
counts = parameter_frame(book, datasets, seeds[0])
print(counts.to_string())
fig = plots.parameter_figure(counts)
reporting.save_figure(fig, "fig2-parameters", out_dir, meta,
                      caption=f"Trainable parameters (count) per dataset, seed {seeds[0]}: one Bayesian DDM as stored "
                              "(a mean and a scale per weight), the same DDM's weight means only (the size of a "
                              "non-Bayesian copy), and the whole ensemble (every member). Look at how the ensemble's "
                              "bar compares with the DDM's two bars.")

# %% [markdown]
# ## Fig. 3: held-out Pearson against training steps
# From each Table I model's fit history (the ensemble evaluates once per epoch, the DDMs every
# `eval_every` steps): every seed a thin line labelled `s<k>` at its end (seeds that end together
# share one label), the mean over seeds thick, each model in a colour and dash pattern of its own.

# %%
histories = fit_history_curves(book, datasets, TABLE1_MODELS)
fig = plots.convergence_figure(histories, datasets, list(TABLE1_MODELS),
                               labels={name: spec.label for name, spec in TABLE1_MODELS.items()})
reporting.save_figure(fig, "fig3-convergence", out_dir, meta,
                      caption="Held-out Pearson r of Δs (dimensionless) of every Table I model against training steps "
                              f"(gradient updates), one panel per dataset: thick lines the mean over seeds {seeds}, thin "
                              "lines one seed each, labelled `s<k>` at their end (seeds that end together share a label). "
                              "The ensemble is scored once per epoch, the DDMs every `eval_every` steps. Look at which "
                              "model rises first and which plateaus highest.")

# %% [markdown]
# ## Accuracy against sampler steps (NFE)
# The DDM's cost per next state is its number of network evaluations. Euler uses N evaluations,
# Heun 2N − 1. The ensemble costs one (batched) forward pass of 7 members.

# %%
ds0 = datasets[0]
sweep, sweep_source = model_records.nfe_sweep(results, cfg, ds0, seeds[0], device)  # a ledger measurement
nfe, ens = pd.DataFrame(sweep["samplers"]), sweep["ensemble"]
nfe_meta = {**meta, "ledger": ledger.sources_phrase([sweep_source])}  # this measurement's own source
reporting.save_table(nfe.set_index("sampler").round(4), f"ddm-nfe-{ds0}", out_dir, nfe_meta,
                     caption=f"DDM accuracy against sampler steps on {ds0} (seed {seeds[0]})")
fig, ax = plt.subplots()
for (kind, grp), (marker, ls) in zip(nfe.groupby("sampler"), (("o", "-"), ("s", "--"))):
    ax.plot(grp["nfe"], grp["rmsd"], marker=marker, ls=ls, color=plots.method_style("ddm")["color"], label=f"DDM, {kind} sampler")
ax.axhline(ens["rmsd"], color=plots.method_style("ensemble")["color"], ls=":", lw=1.5, label="ensemble (1 forward pass)")
ax.set(xscale="log", xlabel="network evaluations per sample (NFE)", ylabel="held-out RMSD (raw state units)", title=ds0)
ax.legend(fontsize=8)
reporting.save_figure(fig, f"ddm-nfe-{ds0}", out_dir, nfe_meta,
                      caption="Held-out RMSD (raw state units) of the DDM's one-sample prediction against its network "
                              f"evaluations per sample (NFE, log x axis), for the {' and '.join(nfe['sampler'].unique())} "
                              f"samplers, on {ds0} (seed {seeds[0]}); dotted line: the ensemble, one forward pass. Look "
                              "at how many evaluations the DDM needs to reach the ensemble's error, and whether more "
                              "steps keep helping.")
nfe

# %% [markdown]
# ## Predicting s' or Δs?
# The DDM can generate the next state itself (`target="next"`) or the change Δs = s' − s
# (`target="delta"`, the default). Both are z-scored with training statistics. We train the
# s'-variant with the same budget and seeds and keep the better one as the default; the table shows
# why: Pearson on s' hides the difference (s' ≈ s), RMSD and Pearson on Δs show it.

# %%
target_rows, target_sources = model_records.target_comparison(results, cfg, ds0, seeds, device)  # ledger measurements
targets = pd.DataFrame(target_rows).groupby("target")[["rmsd", "pearson", "pearson_delta"]].agg(
    lambda v: mean_pm_std(v))
reporting.save_table(targets, f"ddm-target-{ds0}", out_dir, {**meta, "ledger": ledger.sources_phrase(target_sources)},
                     caption=f"DDM target: s' vs Δs on {ds0}")
targets

# %% [markdown]
# ## What we see
# Built from the tables and histories above (so it stays true when the numbers change): which model
# is more accurate on each dataset, against the paper's ordering on D4RL; how the model sizes compare
# (Fig. 2); and which model converges first and higher (Fig. 3).

# %%
from IPython.display import Markdown
from docirl.experiments import conclusions

accuracy = pd.DataFrame([{"dataset": ds, "kind": kind,
                          "rmsd": np.mean([m["rmsd_sample"] for m in per_seed[ds, kind].values()]),
                          "pearson_delta": np.mean([m["pearson_delta_sample"] for m in per_seed[ds, kind].values()])}
                         for ds in datasets for kind in KINDS]).set_index(["dataset", "kind"])
paper_rmsd = {task: {"ddm": rows["Diffusion"][0], "ensemble": rows["Ensemble"][0]} for task, rows in PAPER_TABLE1.items()}
Markdown("\n\n".join([conclusions.dynamics_accuracy(accuracy, paper_rmsd, budget, ", ".join(sorted(set(sources.values())))),
                       conclusions.model_size(counts), conclusions.convergence(histories, datasets),
                       *(f"Noise range (plain DDM, tuning seed {r['settings']['seed']}, {ds_noise}): "
                         f"{noise_range.compare_with(r, *noise_setting)}." for ds_noise, r in noise.items())]))
