# %% [markdown]
# # 03 · Uncertainty: aleatoric and epistemic terms of the DDM against the ensemble's heuristics
#
# The DDM reports (per input, mean over state dimensions, in z-scored target units):
#
# * `aleatoric_bound` — the closed-form noise its sampler injects (EDM analogue of Eq. 6; notebook 01).
#   It is **the same for every (s, a)**: a bound, not a signal that can rank inputs;
# * `aleatoric` — the state-dependent counterpart: variance of sampled s' with the weights held fixed;
# * `epistemic` (Eq. 7) — variance of the prediction over K posterior weight samples of the Bayesian
#   layers, with the sampler's noise held **common** across the K draws so only the weights vary;
# * `tsr_var` — Var[s'] pooled over all samples (input of TSR, notebook 04).
#
# The ensemble's heuristics (ML-IRL / MOPO, over the elites, raw units): `mopo_max_std` = max_i ‖σ_i‖,
# `ensemble_var`, `ensemble_std`.
#
# **Penalty used by "Ours"** (notebook 05): U = U_aleatoric + U_epistemic with the *state-dependent*
# aleatoric term (the closed-form bound is constant and cannot change which actions are preferred).
#
# We probe three input sets of the held-out data: the data itself, dataset states with uniform random
# actions, and states perturbed by one standard deviation. Their true next states come from the real
# simulator, so we can also check **calibration**: how well each term ranks the model's actual error
# (Spearman correlation).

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
import matplotlib.pyplot as plt

from docirl import plots
from docirl.experiments import reporting
from docirl.config import get_budget
from docirl.data import load_dataset
from docirl.data.stats import source_label
from docirl.dynamics.analysis import (POLICY_PROBE, calibration_table, ood_table, prepare_models, probe_inputs,
                                      probe_uncertainties)

plots.set_style()
cfg = get_budget(budget)
seeds = list(cfg.seeds) if seeds is None else list(seeds)
out_dir = reporting.resolve_out_dir(out_dir, budget)
results = reporting.results_root(results_dir)
seed = seeds[0]
data, heldout, models = prepare_models(dataset, budget, seed, ("ddm", "ensemble"), results, device)
task = data.meta["task"]
meta = reporting.provenance(budget, source_label(data), [seed], device, dataset=dataset)
rows = 300 if budget == "smoke" else 2000
probes = probe_inputs(heldout, task, rows=rows, seed=seed, level=data.meta["level"])
measured = {kind: probe_uncertainties(m, probes, seed=seed) for kind, m in models.items()}

# %% [markdown]
# ## In-distribution vs out-of-distribution
# Four probes of (s, a): the held-out data itself; its states with uniformly random actions; its
# states shifted by one standard deviation of Gaussian noise; and **`other_policy`**, the states and
# actions that docirl's behaviour policy of another level visits in the real environment (the expert
# policy for a medium dataset, the medium policy for an expert one, a noisy expert for medium-expert):
# where a policy goes, which is where a learned policy takes the model. Every probe's true s' comes
# from the real simulator. Median of each term per probe, and its ratio to the on-data median (also
# for the actual error). A useful penalty grows off-data about as much as the error does.
# `U` is the DDM's aleatoric + epistemic term, the U of the Ours penalty (Eq. 8).

# %%
ood = ood_table(measured)
reporting.save_table(ood.round(5).reset_index().set_index("model"), f"uncertainty-ood-{dataset}", out_dir, meta,
                     caption=f"Median uncertainty on data vs shifted inputs and another policy's visits, {dataset}")
ood

# %%
fig, axes = plt.subplots(1, 3, figsize=(13, 3.4))
for ax, (kind, term) in zip(axes, [("ddm", "epistemic"), ("ddm", "aleatoric"), ("ensemble", "mopo_max_std")]):
    for i, probe in enumerate(probes):
        v = measured[kind][probe]["terms"][term]
        ax.hist(np.log10(v + 1e-12), bins=40, alpha=0.5, color=f"C{i}", label=probe)
    ax.set(title=f"{kind}: {term}", xlabel=f"log10 {term} ({'z-units²' if kind == 'ddm' else 'raw units'})",
           ylabel="inputs")
axes[0].legend(fontsize=8)
fig.tight_layout()
reporting.save_figure(fig, f"uncertainty-histograms-{dataset}", out_dir, meta)

# %% [markdown]
# ## Calibration: does the uncertainty rank the actual error?
# Spearman correlation between each term and the model's actual one-sample error, per probe and pooled
# over all probes (pooled is what a penalty faces: it must rank off-data inputs above on-data ones).
# The closed-form `aleatoric_bound` is constant, so its correlation is undefined (NaN).

# %%
calibration = calibration_table(measured)
reporting.save_table(calibration.round(3).reset_index().set_index("model"), f"uncertainty-calibration-{dataset}",
                     out_dir, meta, caption=f"Spearman(uncertainty, actual error), {dataset}")
calibration

# %% [markdown]
# ## What we see
# Computed from the tables above (so it stays true when the numbers change): on the states and
# actions another policy visits, does the DDM's U rank the model's actual error at least as well as
# the ensemble's max-σ heuristic (`mopo_max_std`, the penalty of MOPO and ML-IRL), and does it rise
# off-data as much as the error does?

# %%
u_rank = calibration.loc[("ddm", "U"), POLICY_PROBE]
ens_rank = calibration.loc[("ensemble", "mopo_max_std"), POLICY_PROBE]
u_rise = ood.loc[("ddm", "U"), f"{POLICY_PROBE} / data"]
err_rise = ood.loc[("ddm", "actual error"), f"{POLICY_PROBE} / data"]
print(f"On {POLICY_PROBE} ({dataset}, {budget} budget, seed {seed}): Spearman(U, DDM error) = {u_rank:.2f}, "
      f"Spearman(ensemble max-sigma, ensemble error) = {ens_rank:.2f}: the DDM's U ranks its error "
      f"{'at least as well as' if u_rank >= ens_rank else 'worse than'} the ensemble heuristic ranks the ensemble's. "
      f"Off the data the DDM's error grows {err_rise:.2f}x and its U {u_rise:.2f}x"
      f"{': U does not keep up with the error' if u_rise < err_rise else ''}.")
