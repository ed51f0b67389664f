# %% [markdown]
# # 04 · Transition stability regularizer (TSR): Var[s'] and Z on data vs off data
#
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
from docirl.experiments import reporting
from docirl.config import get_budget
from docirl.data import load_dataset
from docirl.data.stats import source_label
from docirl.dynamics.analysis import prepare_models, probe_inputs, probe_uncertainties, tsr_table

plots.set_style()
cfg = get_budget(budget)
seeds = list(cfg.seeds) if seeds is None else list(seeds)
out_dir = reporting.resolve_out_dir(out_dir, budget)
results = reporting.results_root(results_dir)
seed = seeds[0]
data, heldout, models = prepare_models(dataset, budget, seed, ("ddm",), results, device)
task = data.meta["task"]
ddm = models["ddm"]
meta = reporting.provenance(budget, source_label(data), [seed], device, dataset=dataset)
probes = probe_inputs(heldout, task, rows=300 if budget == "smoke" else 2000, seed=seed, level=data.meta["level"])
measured = probe_uncertainties(ddm, probes, seed=seed)  # the variance sampler (the DDM's default)
measured_fast = probe_uncertainties(ddm, probes, seed=seed, sampler=ddm.sampler_cfg)

# %% [markdown]
# ## Var[s'] and both orientations of Z, per probe and per sampler
# Var[s'] is estimated by running the sampler M times per input. The DDM's rollouts use a fast
# few-step Euler sampler, which lands near the conditional mean and **shrinks the spread** (with an
# exact Gaussian denoiser, 3 Euler steps return 0.10-0.52 of the true std; `tests/dynamics/test_sampler.py`).
# So docirl estimates TSR and the aleatoric term with a separate **variance sampler** (Heun, 18 steps,
# within 10% of the true std in that test); the table shows both. "stability / on data" is how much
# larger the stability penalty is on each probe than on the data.

# %%
tsr_summary = tsr_table({f"variance ({ddm.variance_sampler_cfg.kind}, {ddm.variance_sampler_cfg.steps} steps)": measured,
                         f"rollout ({ddm.sampler_cfg.kind}, {ddm.sampler_cfg.steps} steps)": measured_fast})
reporting.save_table(tsr_summary.reset_index().set_index("sampler").round(4), f"tsr-{dataset}", out_dir, meta,
                     caption=f"TSR on data vs shifted inputs (mean penalty per unit η), both samplers, {dataset}")
tsr_summary

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
v = np.logspace(-4, 1.5, 200)
axes[0].plot(v, np.exp(-v), label="literal: exp(−Var)")
axes[0].plot(v, 1 - np.exp(-v), label="stability: 1 − exp(−Var)")
axes[0].set(xscale="log", xlabel="Var[s'] (z-units)", ylabel="penalty per unit η", title="What each orientation penalises")
axes[0].legend(fontsize=8)
for i, probe in enumerate(probes):
    axes[1].hist(np.log10(measured[probe]["terms"]["tsr_var"] + 1e-12), bins=40, alpha=0.5, color=f"C{i}", label=probe)
axes[1].hist(np.log10(measured_fast["data"]["terms"]["tsr_var"] + 1e-12), bins=40, histtype="step", color="k",
             label="data, rollout sampler")
axes[1].set(xlabel="log10 Var[s'] (z-units², variance sampler)", ylabel="inputs", title=f"{dataset}: spread of sampled s'")
axes[1].legend(fontsize=8)
fig.tight_layout()
reporting.save_figure(fig, f"tsr-{dataset}", out_dir, meta)

# %% [markdown]
# Reading the table: if off-data probes have larger Var[s'], the `stability` orientation penalises them
# more than data transitions (the conservative behaviour the paper describes), and the `literal`
# orientation penalises them *less* — it pushes the policy towards the transitions the model is least
# sure about.
