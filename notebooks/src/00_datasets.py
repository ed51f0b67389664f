# %% [markdown]
# # 00 · Datasets
#
# Every experiment in docirl starts from an offline dataset in **D4RL's schema**
# (`observations, actions, next_observations, rewards, terminals, timeouts`).
# `docirl.data.load_dataset(name)` resolves a paper name such as `hopper-medium-v2` to, in order:
#
# 1. a real **D4RL** hdf5 file in `$D4RL_DATASET_DIR` or `~/.d4rl/datasets`;
# 2. a **Minari** dataset (`mujoco/<env>/<level>-v0`) already in the local Minari store;
# 3. the **built-in stand-in**: rolled out from docirl's own SAC behaviour policies in Gymnasium
#    MuJoCo v5 and cached. The stand-in is *not* D4RL: same schema, same recipe
#    (medium ≈ 1/3 of the expert's return, medium-expert = both), different physics version and policies.
#
# This notebook shows, for one dataset: where it came from, its size, the returns of its trajectories,
# its state statistics, and the behaviour policy that produced it (for the stand-in). A
# medium-expert dataset is the union of two policies' data, so it has two behaviour policies: both
# returns are drawn as reference lines. Files from D4RL or Minari carry no policy of docirl's.
# The rewards are read here for *description only*; the IRL learners never see them.

# %% tags=["parameters"]
dataset = "hopper-medium-v2"  # one of docirl.data.DATASETS
budget = "smoke"              # smoke | cpu | paper (docirl.config.BUDGETS)
seeds = None                  # None: the budget's seeds
device = "cpu"
out_dir = None                # None: reports/interactive/<budget>
datasets = None               # the datasets of this run (used by global notebooks)

# %%
import numpy as np
import pandas as pd

from docirl import envs, plots
from docirl.experiments import reporting
from docirl.config import get_budget
from docirl.data import load_dataset
from docirl.data.stats import behaviour_returns, source_label, state_statistics, summary

plots.set_style()
cfg = get_budget(budget)
seeds = list(cfg.seeds) if seeds is None else list(seeds)
out_dir = reporting.resolve_out_dir(out_dir, budget)
data = load_dataset(dataset, budget=budget, seed=seeds[0])
task = data.meta["task"]
meta = reporting.provenance(budget, source_label(data), seeds, device, dataset=dataset)
print(data.meta["description"])

# %% [markdown]
# ## Size and returns

# %%
# NBVAL_CHECK_OUTPUT
info = summary(data)
for key in ("transitions", "obs_dim", "act_dim"):  # fixed by the budget and the task
    print(f"{key:>13}: {info[key]}")

# %%
for key in ("trajectories", "terminals", "timeouts", "mean_length"):  # depend on the behaviour policy
    print(f"{key:>13}: {info[key]}")

# %%
returns = data.episode_returns()
reference = {"D4RL random": envs.get_task(task).ref_min_score, "D4RL expert": envs.get_task(task).ref_max_score,
             **behaviour_returns(data)}  # stand-in only: one line per behaviour policy (two for medium-expert)
fig = plots.return_histogram(returns, f"{dataset} ({data.meta['source']})", reference)
reporting.save_figure(fig, f"returns-{dataset}", out_dir, meta)
print(f"return {returns.mean():.1f} ± {returns.std():.1f} over {len(returns)} trajectories; "
      f"D4RL-normalised {envs.normalized_score(task, returns.mean()):.1f}")

# %% [markdown]
# ## State statistics
# Per-dimension statistics of the observations. Dynamics models z-score states with statistics of
# the *training split only* (`Transitions.split` holds out whole trajectories).

# %%
stats = state_statistics(data)
reporting.save_table(stats.round(4), f"state-stats-{dataset}", out_dir, meta,
                     caption=f"Observation statistics of {dataset}")
fig = plots.state_statistics_plot(stats["mean"].values, stats["std"].values, f"{dataset}: observations")
reporting.save_figure(fig, f"state-stats-{dataset}", out_dir, meta)
stats.head()

# %% [markdown]
# ## The behaviour policy
# For the stand-in, the data come from docirl's SAC policies (`docirl.policies.load(task, level)`),
# trained in the real environment by `make behaviour-policies`. The learning curve is the one the
# committed policies came from; the dots mark the selected medium and expert checkpoints.
# A policy marked *provisional* was taken from a run that had not finished.

# %%
from docirl import policies
from docirl.policies.curves import learning_curve

curve, marks = learning_curve(task)
if curve is not None:
    fig = plots.learning_curve(curve["step"], curve["return_mean"], curve["return_std"],
                               f"SAC on {envs.get_task(task).gym_id}", marks)
    reporting.save_figure(fig, f"behaviour-curve-{task}", out_dir, meta)
pd.DataFrame({level: policies.load(task, level).info for level in ("medium", "expert")}).T[
    ["training_steps", "return_mean", "return_std", "eval_episodes", "provisional"]]
