"""What the report figures and conclusions read from the result files (notebooks 02, 05, 06).

The notebooks call these instead of building job lists or opening result files by path:

* ``irl_jobs``: the (method, dataset, seed) grid of ``docirl.experiments.runs.run_experiments``;
* ``fit_histories``: the dynamics models' fit histories (paper Fig. 3);
* ``fit_time_table``: their fits' wall-clock, stated next to Table I;
* ``parameter_counts``: the model sizes of paper Fig. 2, with what a Bayesian layer counts;
* ``curves_with_final``: IRL learning curves whose last point is the run's final evaluation, the
  number of Tables II / III;
* ``reference_returns`` / ``expert_gap_table``: the random, behaviour-data and expert returns a
  learned policy is read against.

Evaluation-side code: it may read true rewards and returns (the learner never does).
"""

from __future__ import annotations

import os
from typing import Iterable, Optional

import numpy as np

from docirl.config import Budget
from docirl.paper.store import dynamics_dir, fit_time
from docirl.utils import read_json

FIT_HISTORY = "fit_history.json"


def fit_time_table(results: str, budget: str, datasets: Iterable[str], models: dict, seeds: Iterable[int]):
    """Wall-clock of each cached model's fit (``docirl.paper.store.fit_time``): one row per
    (dataset, model) with the gradient steps, the torch threads and the fit seconds as mean ± sample
    std over the seeds that recorded one (``models``: ``{name: spec}`` with a ``label``, e.g.
    ``TABLE1_MODELS``; the directory is the name, as ``fit_job``'s ``variant``). Models saved
    before fit times were recorded are counted in ``seeds without a time``
    (``docirl.experiments.model_records.fit_time_frame`` on the cached files)."""
    from docirl.experiments.model_records import Table1Book, fit_time_frame

    datasets = list(datasets)
    book = Table1Book({(ds, name, s): {"fit_time": fit_time(dynamics_dir(results, budget, ds, name, s))}
                       for ds in datasets for name in models for s in seeds})
    return fit_time_frame(book, datasets, models)


def irl_jobs(methods: Iterable[str], datasets: Iterable[str], seeds: Iterable[int]) -> list[tuple[str, str, int]]:
    """(method, dataset, seed) for every combination, dataset-major (the order of the tables)."""
    methods, seeds = list(methods), list(seeds)
    return [(m, ds, s) for ds in datasets for m in methods for s in seeds]


def fit_histories(results: str, budget: str, datasets: Iterable[str], kinds: Iterable[str], seeds: Iterable[int],
                  key: str = "heldout_pearson_delta") -> dict:
    """``{(dataset, kind): (steps [T], values [S, T], seeds)}`` of ``key`` in each cached model's
    ``fit_history.json`` (``docirl.paper.store``); a model without the file, or whose history
    lacks ``key``, is left out (and a (dataset, kind) with no seed at all).

    Seeds that logged at the same steps share them as they are. Where they differ (the ensemble
    logs once per epoch, and an epoch's length in steps depends on each seed's train split), every
    seed is linearly interpolated onto the first seed's steps inside the range all seeds cover, so
    the mean over seeds is a curve, not the few steps that happen to coincide
    (``docirl.experiments.model_records.fit_history_curves`` on the cached files)."""
    from docirl.experiments.model_records import Table1Book, fit_history_curves

    datasets, kinds, book = list(datasets), list(kinds), Table1Book()
    for ds in datasets:
        for kind in kinds:
            for seed in seeds:
                path = os.path.join(dynamics_dir(results, budget, ds, kind, seed), FIT_HISTORY)
                if not os.path.exists(path):
                    continue
                hist = read_json(path, "a dynamics model's fit history (docirl.paper.store)", keys=("step",))
                if key in hist and len(hist[key]) != len(hist["step"]):
                    raise ValueError(f"{path}: '{key}' has {len(hist[key])} entries, 'step' {len(hist['step'])}")
                book.results[ds, kind, seed] = {"fit_history": hist}
    return fit_history_curves(book, datasets, kinds, key)


def parameter_counts(models: dict, datasets: Iterable[str], seed: int):
    """DataFrame indexed by dataset with ``ddm`` (all stored parameters of the Bayesian DDM: μ and
    ρ of every Bayesian weight, LayerNorms once), ``ddm_means`` (without the ρ's: the size of a
    non-Bayesian copy) and ``ensemble`` (all members); ``models[(dataset, kind, seed)]``
    (``docirl.experiments.model_records.parameter_frame`` on the loaded models)."""
    from docirl.experiments.model_records import Table1Book, parameter_count, parameter_frame

    datasets = list(datasets)
    book = Table1Book({(ds, kind, seed): {"parameters": parameter_count(models[ds, kind, seed])}
                       for ds in datasets for kind in ("ddm", "ensemble") if (ds, kind, seed) in models})
    return parameter_frame(book, datasets, seed)


def curves_with_final(results: str, budget: str, dataset: str, method: str, seeds: Iterable[int],
                      key: str = "eval_return_mean", final_key: str = "final_return_mean"):
    """(iterations [T], values [S, T], seeds) of a run's learning curve where the point at the
    run's last iteration is its **final evaluation** (``summary.json``'s ``final_key``: the
    budget's full number of episodes, the value of Tables II / III) instead of the shorter periodic
    evaluation logged at that iteration. Seeds without ``metrics.csv`` are left out; a seed that has
    not finished keeps its periodic points. Iterations are those every kept seed has."""
    from docirl.experiments.report import learning_curve, read_summary

    per_seed = {}
    for seed in seeds:
        it, values = learning_curve(results, budget, dataset, method, [seed], key=key)
        if values.size == 0:
            continue
        curve = dict(zip(it.tolist(), values[0].tolist()))
        summary = read_summary(results, budget, dataset, method, seed)
        if summary and summary.get(final_key) is not None:
            curve[int(summary.get("iterations", max(curve)))] = float(summary[final_key])
        per_seed[seed] = curve
    if not per_seed:
        return np.zeros(0), np.zeros((0, 0)), []
    common = sorted(set.intersection(*(set(c) for c in per_seed.values())))
    return (np.asarray(common, float), np.asarray([[c[t] for t in common] for c in per_seed.values()], float),
            list(per_seed))


def behaviour_return(dataset: str, budget: "Budget") -> float:
    """The mean trajectory return of the offline ``dataset`` at ``budget`` (truncated trajectories count
    as they are): ``reference_returns``' ``behaviour data``, without its environment episodes."""
    from docirl.paper.data import load_dataset

    return float(np.mean(load_dataset(dataset, budget).episode_returns()))


def reference_returns(dataset: str, budget: "Budget", random_episodes: int = 10) -> dict[str, Optional[float]]:
    """The returns a learned policy on ``dataset`` is read against: ``random policy`` (uniform
    random actions in the environment, ``random_episodes`` episodes), ``behaviour data`` (the mean
    trajectory return of the offline dataset; truncated trajectories count as they are) and
    ``expert`` (the return of the policy behind the task's expert data: its behaviour policy for
    the stand-in, D4RL's reference expert score otherwise)."""
    from docirl import envs
    from docirl.paper.data import load_dataset
    from docirl.data.registry import parse_dataset_name
    from docirl.evaluate import random_policy_return

    task, _ = parse_dataset_name(dataset)
    expert_data = load_dataset(f"{task}-expert-v2", budget)
    expert = (expert_data.meta.get("policy_info") or {}).get("return_mean", envs.get_task(task).ref_max_score)
    return {"random policy": float(random_policy_return(task, episodes=random_episodes).return_mean),
            "behaviour data": behaviour_return(dataset, budget),
            "expert": float(expert)}


def expert_gap_table(results: str, budget: str, datasets: Iterable[str], methods: dict[str, str],
                     seeds: Iterable[int], references: dict[str, dict]):
    """Mean over seeds of each finished run's final return, beside the random and expert returns
    of ``references[dataset]`` (``reference_returns``) and the fraction of the expert's return;
    empty when no run has finished. ``methods``: label -> method name."""
    import pandas as pd

    from docirl.experiments.report import read_summary

    rows = []
    seeds = list(seeds)
    for ds in datasets:
        ref = references[ds]
        for label, method in methods.items():
            for seed in seeds:
                s = read_summary(results, budget, ds, method, seed)
                if s:
                    rows.append({"dataset": ds, "method": label, "seed": seed, "return": s["final_return_mean"],
                                 "random return": ref["random policy"], "expert return": ref["expert"],
                                 "fraction of expert": s["final_return_mean"] / ref["expert"]})
    if not rows:
        return pd.DataFrame()
    cols = ["return", "random return", "expert return", "fraction of expert"]
    return pd.DataFrame(rows).groupby(["dataset", "method"], sort=False)[cols].mean()
