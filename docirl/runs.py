"""Run one configured IRL experiment into its own directory, resumably.

    python -m docirl.runs --method ours --dataset hopper-medium-v2 --budget cpu --seed 0

Layout (``out_dir`` is the results root, default ``results``)::

    <out_dir>/<budget>/irl/<dataset>/<method>/seed<k>/
        config.json      everything that determines the run (a changed config is refused)
        metrics.csv      one row per iteration: losses, penalties, timings (rollout / SAC / reward),
                         and on evaluation iterations the real return and reward correlations
        checkpoint.pt    learner state (SAC, reward + optimiser, iteration, RNGs, model buffer)
        reward.pt, policy.pt   final reward-net and actor state_dicts
        summary.json     written last: its presence (with the same config) marks a complete run
    <out_dir>/<budget>/dynamics/<dataset>/<kind>/seed<k>/   the cached dynamics model

The learner never sees the true reward: it receives copies of the dataset and of the expert
demonstrations whose ``rewards`` are NaN (``blind``); only evaluation reads true rewards.
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import math
import os
import time
from contextlib import nullcontext
from dataclasses import replace
from typing import Any, Iterable, Optional

import numpy as np
import torch
from tqdm.auto import tqdm

from docirl.config import get_budget
from docirl.data.transitions import Transitions
from docirl.evaluate import evaluate_in_env, reward_correlation
from docirl.irl.diagnostics import policy_diagnostics
from docirl.irl.dynamics_cache import fit_cached_dynamics, load_or_train_dynamics, set_aside
from docirl.irl.methods import build_learner, canonical_method, method_config
from docirl.parallel import default_workers, resolve_backend, run_jobs
from docirl.utils import (atomic_path, atomic_torch_save, atomic_write_json, directory_lock, load_torch_state,
                          read_json)

CONFIG, METRICS, SUMMARY, CHECKPOINT = "config.json", "metrics.csv", "summary.json", "checkpoint.pt"


def run_dir(out_dir: str, budget: str, dataset: str, method: str, seed: int) -> str:
    """``<out_dir>/<budget>/irl/<dataset>/<canonical method>/seed<k>``."""
    return os.path.join(out_dir, budget, "irl", dataset, canonical_method(method), f"seed{seed}")


def dynamics_dir(out_dir: str, budget: str, dataset: str, kind: str, seed: int) -> str:
    """``<out_dir>/<budget>/dynamics/<dataset>/<kind>/seed<k>``: the cached dynamics model."""
    return os.path.join(out_dir, budget, "dynamics", dataset, kind, f"seed{seed}")


def blind(data: Transitions) -> Transitions:
    """A copy of ``data`` whose ``rewards`` are NaN: what the IRL learner is given."""
    return Transitions(data.observations.copy(), data.actions.copy(), data.next_observations.copy(),
                       np.full(len(data), np.nan, np.float32), data.terminals.copy(), data.timeouts.copy(),
                       meta={**data.meta, "rewards": "removed (NaN): the IRL learner never sees them"})


def _normalise(obj: Any) -> Any:
    return json.loads(json.dumps(obj, sort_keys=True, default=str))


def _read_rows(path: str, up_to: int) -> list[dict[str, float]]:
    if not os.path.exists(path):
        return []
    with open(path) as f:
        rows = [{k: float(v) for k, v in r.items() if v not in ("", None)} for r in csv.DictReader(f)]
    return [r for r in rows if r["iteration"] <= up_to]


def _write_rows(path: str, rows: list[dict[str, float]]) -> None:
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, restval="")
        writer.writeheader()
        writer.writerows(rows)


def _evaluate(learner, task: str, expert_true: Transitions, episodes: int, diagnostics: bool = True) -> dict[str, float]:
    """Real-env return (deterministic actions), reward correlations and, with ``diagnostics``, the
    model's error and uncertainty on the policy's own states (``docirl.irl.diagnostics``); all
    evaluation only: nothing here reaches the learner."""
    res = evaluate_in_env(learner, task, episodes=episodes, collect=True)
    r_fn = learner.reward.predict_numpy
    out = {**{f"eval_{k}": v for k, v in res.summary().items()},
           "reward_corr_expert": reward_correlation(r_fn, expert_true),
           "reward_corr_policy": reward_correlation(r_fn, res.transitions)}
    if diagnostics:
        out.update(policy_diagnostics(learner, res.transitions, seed=learner.seed + learner.iteration))
    return out


def _load_data(dataset: str, budget: str, data: Optional[Transitions], expert: Optional[Transitions]):
    if data is None or expert is None:
        from docirl.data.registry import expert_demonstrations, load_dataset

        data = load_dataset(dataset, budget=budget, seed=0) if data is None else data
        expert = expert_demonstrations(dataset, budget=budget, seed=0) if expert is None else expert
    for name, d in (("data", data), ("expert", expert)):
        if not np.isfinite(d.rewards).all():
            raise ValueError(f"run_experiment: {name}.rewards must hold the true rewards (evaluation needs "
                             f"them; the learner gets a blinded copy)")
    return data, expert


def _holding_run_lock(run: Any) -> Any:
    """``run_experiment`` under the lock of its run directory (``docirl.utils.directory_lock``): a
    second process on the same run gets ``AlreadyRunningError`` instead of both writing into it."""
    @functools.wraps(run)
    def locked(method: str, dataset: str, budget: str, seed: int, out_dir: str = "results", *args, **kwargs):
        with directory_lock(run_dir(out_dir, get_budget(budget).name, dataset, method, seed), "IRL run"):
            return run(method, dataset, budget, seed, out_dir, *args, **kwargs)
    return locked


@_holding_run_lock
def run_experiment(method: str, dataset: str, budget: str, seed: int, out_dir: str = "results",
                   dynamics: Any = None, device: str = "cpu", progress: bool = True, *,
                   data: Optional[Transitions] = None, expert: Optional[Transitions] = None,
                   overrides: Optional[dict] = None, eval_every: Optional[int] = None,
                   eval_episodes: Optional[int] = None, checkpoint_every: int = 1, save_buffer: bool = True,
                   stop_after_iterations: Optional[int] = None, replace_stale: bool = False,
                   diagnostics: bool = True) -> Optional[dict]:
    """Run (or resume, or skip when complete) ``method`` on ``dataset`` at ``budget`` with ``seed``.

    ``dynamics``: a dynamics model to use as is (else the cached/trained model of the method's
    kind). ``data`` / ``expert``: the offline dataset and demonstrations with TRUE rewards (default:
    ``docirl.data.registry``); the learner gets blinded copies. ``overrides``: fields of the
    learner config to replace. ``eval_every`` iterations (default: 10 evaluations per run) with
    ``eval_episodes`` episodes (default min(5, budget's)); the final evaluation uses the budget's
    ``eval_episodes``. ``stop_after_iterations`` returns None after that many iterations of this
    call (checkpointed), as an interruption would. ``replace_stale``: when ``out_dir`` holds this
    run with a different configuration (e.g. the data changed because the behaviour policies did),
    move it aside (``set_aside``) and run afresh, instead of raising. ``diagnostics``: log the
    model's error and uncertainty on the policy's own states at each evaluation
    (``docirl.irl.diagnostics``; evaluation only). Returns the summary dict.
    A second process running the same run directory meanwhile gets ``AlreadyRunningError``.
    """
    b = get_budget(budget)
    name = canonical_method(method)
    mc = method_config(name, dataset, b)
    if overrides:
        mc = replace(mc, learner=replace(mc.learner, **overrides))
    cfg = mc.learner
    data, expert = _load_data(dataset, b.name, data, expert)
    task = data.meta.get("task") or dataset.split("-")[0]
    directory = run_dir(out_dir, b.name, dataset, name, seed)
    every = eval_every or max(1, cfg.iterations // 10)
    config = _normalise({
        "method": name, "dataset": dataset, "task": task, "budget": b.name,
        "seed": seed, "method_config": mc.to_dict(), "eval_every": every,
        "eval_episodes": eval_episodes or min(5, b.eval_episodes), "final_eval_episodes": b.eval_episodes,
        "data": {"description": data.meta.get("description", ""), "n": len(data),
                 "fingerprint": data.fingerprint()},
        "expert": {"description": expert.meta.get("description", ""), "n": len(expert),
                   "fingerprint": expert.fingerprint()},
        "dynamics": (f"given: {type(dynamics).__name__}" if dynamics is not None
                     else {"kind": mc.spec.model_kind, "overrides": mc.dynamics_overrides}),
    })
    cfg_path, sum_path = os.path.join(directory, CONFIG), os.path.join(directory, SUMMARY)
    if os.path.exists(cfg_path):
        old = read_json(cfg_path, "the run's config.json")
        if old != config:
            changed = sorted(k for k in set(old) | set(config) if old.get(k) != config.get(k))
            if not replace_stale:
                raise ValueError(f"{cfg_path} holds a different configuration (differs in {changed}); use "
                                 f"another out_dir, delete {directory}, or pass replace_stale=True to rerun")
            set_aside(directory, f"its configuration differs in {changed}")
        elif os.path.exists(sum_path):
            return read_json(sum_path, "the run's summary.json")
    os.makedirs(directory, exist_ok=True)
    atomic_write_json(config, cfg_path)

    learner_data, learner_expert = blind(data), blind(expert)
    if dynamics is None:
        dynamics = load_or_train_dynamics(mc.spec.model_kind, learner_data, b, seed,
                                          dynamics_dir(out_dir, b.name, dataset, mc.spec.model_kind, seed),
                                          device, mc.dynamics_overrides, progress, replace_stale=replace_stale)
    learner = build_learner(mc, learner_data, learner_expert, dynamics, task, seed, device)
    ckpt_path, metrics_path = os.path.join(directory, CHECKPOINT), os.path.join(directory, METRICS)
    if os.path.exists(ckpt_path):
        # on the CPU first: generator states must be CPU tensors; the learner moves the rest
        learner.load_state_dict(load_torch_state(ckpt_path, "an IRL learner checkpoint (docirl.runs)",
                                                 keys=("name", "iteration", "sac", "reward")))
    rows = _read_rows(metrics_path, learner.iteration)
    done_now = 0
    bar = tqdm(total=cfg.iterations, initial=learner.iteration, disable=not progress, desc=f"{name} {dataset}")
    while learner.iteration < cfg.iterations:
        row = learner.step()
        it = learner.iteration
        if it % every == 0 or it == cfg.iterations:
            t0 = time.perf_counter()
            row.update(_evaluate(learner, task, expert, config["eval_episodes"], diagnostics))
            row["time_eval"] = time.perf_counter() - t0
            bar.set_postfix(ret=f"{row['eval_return_mean']:.0f}")
        rows.append(row)
        if it % checkpoint_every == 0 or it == cfg.iterations:
            # rows first: a kill before the checkpoint only repeats this iteration on resume, whose
            # _read_rows drops the row past the checkpoint (checkpoint first would lose the row)
            _write_rows(metrics_path, rows)
            atomic_torch_save(learner.state_dict(include_buffer=save_buffer), ckpt_path)
        bar.update(1)
        done_now += 1
        if stop_after_iterations is not None and done_now >= stop_after_iterations and it < cfg.iterations:
            bar.close()
            return None
    bar.close()
    _write_rows(metrics_path, rows)
    final = _evaluate(learner, task, expert, b.eval_episodes, diagnostics)
    atomic_torch_save(learner.reward.state_dict(), os.path.join(directory, "reward.pt"))
    atomic_torch_save(learner.sac.actor.state_dict(), os.path.join(directory, "policy.pt"))
    timing = {k: float(np.nansum([r.get(k, math.nan) for r in rows]))
              for k in ("time_prepare", "time_rollout", "time_sac", "time_reward", "time_eval")}
    summary = {"method": name, "dataset": dataset, "budget": b.name, "seed": seed, "iterations": learner.iteration,
               **{f"final_{k.removeprefix('eval_')}": v for k, v in final.items()},
               **{f"total_{k}": v for k, v in timing.items()}}
    atomic_write_json(summary, sum_path)
    return summary


def dynamics_job(method: str, dataset: str, budget: str, seed: int, out_dir: str = "results",
                 device: str = "cpu", replace_stale: bool = False) -> dict:
    """The ``fit_cached_dynamics`` job that fits the model ``run_experiment`` of ``method`` will load."""
    mc = method_config(method, dataset, budget)
    kind = mc.spec.model_kind
    return dict(kind=kind, dataset=dataset, budget=get_budget(budget).name, seed=int(seed),
                directory=dynamics_dir(out_dir, get_budget(budget).name, dataset, kind, seed), device=device,
                overrides=dict(mc.dynamics_overrides), replace_stale=replace_stale)


def _one_ray_session(backend: Optional[str]):
    """On the Ray backend, one Ray connection (or local instance) for both stages of a grid."""
    if resolve_backend(backend) != "ray":
        return nullcontext()
    from docirl.parallel_ray import ray_session

    return ray_session()


def _job_label(job: dict) -> str:
    return f"{job['method']} {job['dataset']} seed{job['seed']}"


def run_experiments(runs: Iterable[tuple[str, str, int]], budget: str, out_dir: str = "results",
                    device: str = "cpu", workers: Optional[int] = None, replace_stale: bool = False,
                    progress: bool = True, backend: Optional[str] = None) -> dict[tuple[str, str, int], dict]:
    """Every ``(method, dataset, seed)`` of ``runs`` at ``budget``, ``workers`` processes at a time.

    First the distinct dynamics models the runs need are fitted (in parallel, each once), then
    the runs themselves; complete runs are read back, not recomputed, and interrupted ones resume.
    Each job uses one torch thread (``docirl.parallel``), so results do not depend on ``workers``
    (default: one per CPU core; one on a GPU) nor on ``backend`` (``local`` or ``ray``; default
    ``docirl.parallel.resolve_backend``). A run listed twice (also under an alias, e.g. ``ours`` and
    its canonical name ``ours-stability``: one run directory) runs once. Returns ``{(canonical
    method, dataset, seed): summary}``.
    """
    runs = list(dict.fromkeys((canonical_method(m), d, int(s)) for m, d, s in runs))  # aliases: once
    workers = default_workers(device) if workers is None else workers
    common = dict(budget=budget, out_dir=out_dir, device=device, replace_stale=replace_stale)
    fits: dict[str, dict] = {}
    for m, d, s in runs:
        job = dynamics_job(m, d, seed=s, **common)
        fits.setdefault(job["directory"], job)
    grid = dict(progress=progress, backend=backend, results_dir=out_dir)
    jobs = [dict(method=m, dataset=d, seed=s, progress=False, **common) for m, d, s in runs]
    with _one_ray_session(backend):
        run_jobs(fit_cached_dynamics, list(fits.values()), workers, desc="dynamics models",
                 label=lambda j: j["directory"], **grid)
        summaries = run_jobs(run_experiment, jobs, workers, desc="IRL runs", label=_job_label, **grid)
    return dict(zip(runs, summaries))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--method", required=True)
    p.add_argument("--dataset", required=True)
    p.add_argument("--budget", default="cpu")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="results", help="results root")
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    a = p.parse_args(argv)
    torch.set_num_threads(a.threads)
    summary = run_experiment(a.method, a.dataset, a.budget, a.seed, a.out, device=a.device)
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
