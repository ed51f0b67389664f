# %% [markdown]
# # 00 · Datasets

# %% [markdown]
# **Running this notebook.** Interactively: `make lab` (JupyterLab on `notebooks/` with the project's
# kernel), then open `00_datasets.ipynb`; the budget (`smoke`, `cpu` or `paper`), the dataset and the seeds
# are set in the parameters cell below. The source of truth is `notebooks/src/00_datasets.py`: the `.ipynb`
# is built from it (`python -m docirl.pipeline build --execute notebooks/src/00_datasets.py`, which also
# re-runs the committed copy at `smoke`), so an edit made only in the notebook is lost at the next build.
# Run interactively (`out_dir = None`), its figures and tables go to
# `reports/interactive/<budget>/figures/` and `.../tables/` (not tracked by git); `make paper` and
# `python -m docirl.pipeline run 00_datasets --budget <budget>` write to `reports/<budget>/` instead.
#
# **Cost.** `reports/index-<budget>.md` lists, for every figure and table this notebook writes at that
# budget, the wall-clock time its run took to reach it (with what it read cached or in the ledger).
# It trains nothing: its cost is rolling out the stand-in dataset the first time at a budget
# (cached afterwards).

# %% [markdown]
# Every experiment in docirl starts from an offline dataset in **D4RL's schema**
# (`observations, actions, next_observations, rewards, terminals, timeouts`).
# `docirl.data.load_dataset(name, sizes)` resolves a paper name such as `hopper-medium-v2` to, in order:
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

from docirl import plots
from docirl.experiments import (behaviour_returns, get_task, load_dataset, normalized_score, reporting, setup,
                                source_label, state_statistics, summary)

cfg, seeds, datasets, out_dir, results = setup(budget, seeds, datasets, out_dir)
data = load_dataset(dataset, cfg, seed=seeds[0])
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
reference = {"D4RL random": get_task(task).ref_min_score, "D4RL expert": get_task(task).ref_max_score,
             **behaviour_returns(data)}  # stand-in only: one line per behaviour policy (two for medium-expert)
fig = plots.return_histogram(returns, f"{dataset} ({data.meta['source']})", reference)
reporting.save_figure(fig, f"returns-{dataset}", out_dir, meta,
                      caption="Histogram of the returns (true reward, read for description only) of the "
                              f"{len(returns)} trajectories of {dataset} ({data.meta['source']}). Vertical lines: D4RL's random and "
                              "expert reference returns and, for the stand-in, the mean return of each behaviour "
                              "policy that generated the data. Look at where the mass sits between the random and "
                              "expert lines.")
print(f"return {returns.mean():.1f} ± {returns.std():.1f} over {len(returns)} trajectories; "
      f"D4RL-normalised {normalized_score(task, returns.mean()):.1f}")

# %% [markdown]
# ## State statistics
# Per-dimension statistics of the observations. Dynamics models z-score states with statistics of
# the *training split only* (`Transitions.split` holds out whole trajectories).

# %%
stats = state_statistics(data)
reporting.save_table(stats.round(4), f"state-stats-{dataset}", out_dir, meta,
                     caption=f"Observation statistics of {dataset}")
fig = plots.state_statistics_plot(stats["mean"].values, stats["std"].values, f"{dataset}: observations")
reporting.save_figure(fig, f"state-stats-{dataset}", out_dir, meta,
                      caption=f"Mean ± std of each of the {len(stats)} observation dimensions of {dataset} (raw "
                              "observation units, which differ between dimensions: positions, angles, velocities). "
                              "Look at how unequal the spreads are: the dynamics models z-score every dimension with "
                              "the training split's statistics.")
stats.head()

# %% [markdown]
# ## The behaviour policy
# For the stand-in, the data come from docirl's SAC policies (`docirl.policies.load(task, level)`),
# trained in the real environment by `make behaviour-policies`. The learning curve is the one the
# committed policies came from; the dots mark the selected medium and expert checkpoints.
# A policy marked *provisional* was taken from a run that had not finished.

# %%
from docirl.experiments import behaviour_curve, behaviour_policy

curve, marks = behaviour_curve(task)
if curve is not None:
    fig = plots.learning_curve(curve["step"], curve["return_mean"], curve["return_std"],
                               f"SAC on {get_task(task).gym_id}", marks)
    reporting.save_figure(fig, f"behaviour-curve-{task}", out_dir, meta,
                          caption=f"Deterministic evaluation return (true reward) of the SAC behaviour policy on "
                                  f"{get_task(task).gym_id} against environment steps: mean (line) ± std (band) "
                                  "over the evaluation episodes of each checkpoint; the dots are the checkpoints "
                                  "selected as the medium and expert policies, with their return and step in the "
                                  "legend. Look at where the two selected checkpoints sit on the curve.")
pd.DataFrame({level: behaviour_policy(task, level).info for level in ("medium", "expert")}).T[
    ["training_steps", "return_mean", "return_std", "eval_episodes", "provisional"]]

# %% [markdown]
# ## Conclusion
# Built from the dataset's summary and reference returns above (so it stays true when the data
# change): where the data come from, their size, and the returns of their trajectories against
# D4RL's random and expert references and against the behaviour policies that produced them.

# %%
from IPython.display import Markdown
from docirl.experiments import behaviour_policy, behaviour_returns, conclusions, get_task, source_label, summary

expert_policy = behaviour_policy(task, "expert").info.get("return_mean") if data.meta.get("source") == "standin" else None
Markdown(f"{budget} budget:\n\n" + conclusions.dataset_overview({dataset: {
    "source": source_label(data), "summary": summary(data), "random": get_task(task).ref_min_score,
    "expert": get_task(task).ref_max_score, "behaviour": behaviour_returns(data), "expert_policy": expert_policy}}))
