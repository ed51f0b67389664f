# %% [markdown]
# # 04 · Transition stability regularizer (TSR): Var[s'] and Z on data vs off data

# %% [markdown]
# **Running this notebook.** Interactively: `make lab` (JupyterLab on `notebooks/` with the project's
# kernel), then open `04_transition_stability.ipynb`; the budget (`smoke`, `cpu` or `paper`), the dataset and the seeds
# are set in the parameters cell below. The source of truth is `notebooks/src/04_transition_stability.py`: the `.ipynb`
# is built from it (`python -m docirl.pipeline build --execute notebooks/src/04_transition_stability.py`, which also
# re-runs the committed copy at `smoke`), so an edit made only in the notebook is lost at the next build.
# Run interactively (`out_dir = None`), its figures and tables go to
# `reports/interactive/<budget>/figures/` and `.../tables/` (not tracked by git); `make paper` and
# `python -m docirl.pipeline run 04_transition_stability --budget <budget>` write to `reports/<budget>/` instead.
#
# **Cost.** `reports/index-<budget>.md` lists, for every figure and table this notebook writes at that
# budget, the wall-clock time its run took to reach it (with what it read cached or in the ledger).
# It fits the dataset's DDM: at `cpu` hours of fitting unless the model is cached under
# `results/<budget>/dynamics/` (notebooks 02-03 and the IRL runs share it), plus the sampling of
# every probe with both samplers.

# %% [markdown]
# TSR (Eq. 9) scores a transition by the spread of M sampled next states:
# $Z(s,a) = \exp(-\mathrm{Var}[s'])$, and Eq. 8 **subtracts** ηZ in the Bellman target.
#
# As written, that is backwards: Z is largest (→ 1) for the most *stable* transitions (Var → 0), so
# subtracting ηZ penalises stable transitions hardest and unstable ones least — while the text says TSR
# "penalize[s] the variance in predicted states". docirl implements both:
#
# | orientation | penalty term | penalises |
# |---|---|---|
# | `literal` (Eq. 8–9 as printed) | η·exp(−Var) | stable transitions most |
# | `stability` (the text's intent, docirl's default for "Ours") | η·(1 − exp(−Var)) | unstable transitions most |
#
# The two are tied by an identity: η·exp(−Var) = η − η·(1 − exp(−Var)). Subtracting the literal term
# is therefore a constant −η plus a **bonus** for variance — the opposite ranking of the stability
# form. (A constant shift of the reward is not harmless either in tasks that terminate, Hopper and
# Walker2d: a negative constant makes ending the episode early attractive.)
# Var[s'] is the mean over state dimensions of the sampled next states' variance in z-scored units
# (`tsr_var` of the DDM). The IRL notebooks measure both orientations.

# %% tags=["parameters"]
dataset = "hopper-medium-v2"
budget = "smoke"
seeds = None
device = "cpu"
out_dir = None
datasets = None
results_dir = None

# %%
import os
import numpy as np
import pandas as pd
import torch
import matplotlib.pyplot as plt

from docirl import plots
from docirl import ledger
from docirl.paper.model_configs import ddm_config_for
from docirl.experiments import reporting, setup, source_label, tsr_table
from docirl.experiments.probe_records import notebook_probes

cfg, seeds, datasets, out_dir, results = setup(budget, seeds, datasets, out_dir, results_dir)
seed = seeds[0]
# The DDM's measurement on the probes with each sampler, from the ledger when it holds it, else with
# the cached (or freshly fitted) DDM, then recorded. With notebook 03's eight error samples the variance
# sampler's measurement is the very record notebook 03 made (its terms and first error do not depend on
# the extra samples, which are drawn after them).
ERROR_SAMPLES = 8
data, by_kind, _, sources = notebook_probes(dataset, cfg, seed, ("ddm",), results, device,
                                            error_samples=ERROR_SAMPLES)  # the variance sampler
_, by_kind_fast, _, sources_fast = notebook_probes(dataset, cfg, seed, ("ddm",), results, device, sampler="rollout")
measured, measured_fast = by_kind["ddm"], by_kind_fast["ddm"]
probes = list(measured)
ddm_config = ddm_config_for(cfg, seed=seed)
variance_sampler, rollout_sampler = ddm_config.variance_sampler_config(), ddm_config.sampler_config()
meta = {**reporting.provenance(budget, source_label(data), [seed], device, dataset=dataset),
        "ledger": ledger.sources_phrase(sources + sources_fast)}

# %% [markdown]
# ## Var[s'] and both orientations of Z, per probe and per sampler
# Var[s'] is estimated by running the sampler M times per input. The DDM's rollouts use a fast
# few-step Euler sampler, which lands near the conditional mean and **shrinks the spread** (with an
# exact Gaussian denoiser, 3 Euler steps return 0.10-0.52 of the true std; `tests/dynamics/test_sampler.py`).
# So docirl estimates TSR and the aleatoric term with a separate **variance sampler** (Heun, 18 steps,
# within 10% of the true std in that test); the table shows both. "stability / on data" is how much
# larger the stability penalty is on each probe than on the data.

# %%
tsr_summary = tsr_table({f"variance ({variance_sampler.kind}, {variance_sampler.steps} steps)": measured,
                         f"rollout ({rollout_sampler.kind}, {rollout_sampler.steps} steps)": measured_fast})
reporting.save_table(tsr_summary.reset_index().set_index("sampler").round(4), f"tsr-{dataset}", out_dir, meta,
                     caption=f"TSR on data vs shifted inputs (mean penalty per unit η), both samplers, {dataset}")
tsr_summary

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
v = np.logspace(-4, 1.5, 200)
axes[0].plot(v, np.exp(-v), color="k", ls="--", label="literal: exp(−Var)")
axes[0].plot(v, 1 - np.exp(-v), color="k", ls="-", label="stability: 1 − exp(−Var)")
axes[0].set(xscale="log", xlabel="Var[s'] (z-units²)", ylabel="penalty per unit η (no unit)", title="What each orientation penalises")
axes[0].legend(fontsize=8)
all_var = np.concatenate([measured[p]["terms"]["tsr_var"] for p in probes] + [measured_fast["data"]["terms"]["tsr_var"]])
bins = np.logspace(np.log10(max(all_var.min(), 1e-12)), np.log10(all_var.max()) + 1e-9, 40)
for probe in probes:
    axes[1].hist(measured[probe]["terms"]["tsr_var"], bins=bins, histtype="step", lw=1.6,
                 color=plots.PROBE_COLOURS.get(probe, "0.5"), label=f"{probe.replace('_', ' ')}, variance sampler")
axes[1].hist(measured_fast["data"]["terms"]["tsr_var"], bins=bins, histtype="stepfilled", alpha=0.25, color="k",
             label="data, rollout sampler")
plots.log_ticks(axes[1], "x")
axes[1].set(xlabel="Var[s'] (z-units², log scale)", ylabel="inputs per bin (count)",
            title=f"{dataset}: spread of sampled s'")
axes[1].legend(fontsize=7)
fig.tight_layout()
reporting.save_figure(fig, f"tsr-{dataset}", out_dir, meta,
                      caption="Left: the penalty per unit η (no unit) of each TSR orientation against Var[s'] "
                              "(z-units², log x axis): literal exp(−Var), as Eq. 8-9 are printed, and stability "
                              "1 − exp(−Var). Right: histogram of the DDM's Var[s'] per input (count per bin, log x "
                              f"axis) on each probe with the variance sampler, and on the data with the rollout sampler "
                              f"(shaded), {dataset}, seed {seed}. Look at whether the off-data probes sit right of the "
                              "data, where the stability orientation penalises more and the literal one less, and at "
                              "how much the rollout sampler shrinks the spread.")

# %% [markdown]
# Reading the table: if off-data probes have larger Var[s'], the `stability` orientation penalises them
# more than data transitions (the conservative behaviour the paper describes), and the `literal`
# orientation penalises them *less* — it pushes the policy towards the transitions the model is least
# sure about.

# %% [markdown]
# ## What we see
# Built from the TSR table above (so it stays true when the numbers change).

# %%
from IPython.display import Markdown
from docirl import conclusions

variance_label, rollout_label = list(dict.fromkeys(tsr_summary.index.get_level_values("sampler")))
Markdown(f"{dataset}, {budget} budget, seed {seed}:\n\n" + conclusions.tsr_orientation(tsr_summary, variance_label)
         + "\n- " + conclusions.sampler_spread(tsr_summary, variance_label, rollout_label))
