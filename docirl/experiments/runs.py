"""Run one configured IRL experiment into its own directory, resumably.

    python -m docirl.experiments.runs --method ours --dataset hopper-medium-v2 --budget cpu --seed 0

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

``run_seed_batch`` runs several seeds of one method and dataset as one ``SeedBatchedIRL`` (their
SAC updates batched, ``docirl.irl.batched``) into the same per-seed directories;
``run_experiments`` does so by default for every (method, dataset) with several seeds.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import time
from contextlib import ExitStack, nullcontext
from dataclasses import dataclass, replace
from typing import Any, Iterable, Mapping, Optional, Sequence

import numpy as np
import torch
from tqdm.auto import tqdm

from docirl.config import Budget, get_budget
from docirl.data.transitions import Transitions
from docirl.evaluate import evaluate_in_env, reward_correlation
from docirl.measure.diagnostics import policy_diagnostics
from docirl.irl.batched import SeedBatchedIRL
from docirl.paper.store import (dynamics_dir, fit_cached_dynamics, fit_job, given_model_key, load_or_train_dynamics,
                                method_key, model_config_key, set_aside)
from docirl.irl.methods import MethodConfig, build_learner, canonical_method
from docirl.paper.methods import method_config
from docirl.experiments.parallel import default_workers, resolve_backend, run_jobs
from docirl.experiments import run_records
from docirl.experiments.run_records import read_metrics as _read_rows, run_dir, write_metrics as _write_rows
from docirl.ledger import COMPUTE_ENV, ledger_root, may_compute
from docirl.utils import (atomic_torch_save, atomic_write_json, directory_lock, json_normalised,
                          load_torch_state, read_json)

CONFIG, METRICS, SUMMARY, CHECKPOINT = "config.json", "metrics.csv", "summary.json", "checkpoint.pt"
RUN_COMMAND = "python -m docirl.experiments.runs --method {method} --dataset {dataset} --budget {budget} --seed {seed}"
"""The command that computes one run (recorded with its ledger record)."""
OVERRIDDEN_COMMAND = ("run_experiment({method!r}, {dataset!r}, {budget!r}, {seed}, overrides=...) with the overrides "
                      "the record's method_config holds (a tuning run: python -m docirl.campaign "
                      "--budget {budget} --tables Tuning)")
"""What a run with learner overrides records instead (no command line takes overrides)."""


def blind(data: Transitions) -> Transitions:
    """A copy of ``data`` whose ``rewards`` are NaN: what the IRL learner is given."""
    return Transitions(data.observations.copy(), data.actions.copy(), data.next_observations.copy(),
                       np.full(len(data), np.nan, np.float32), data.terminals.copy(), data.timeouts.copy(),
                       meta={**data.meta, "rewards": "removed (NaN): the IRL learner never sees them"})


def _evaluate(learner, task: str, expert_true: Transitions, episodes: int, diagnostics: bool = True,
              episodes_out: Optional[dict] = None) -> dict[str, float]:
    """Real-env return (deterministic actions), reward correlations and, with ``diagnostics``, the
    model's error and uncertainty on the policy's own states (``docirl.measure.diagnostics``); all
    evaluation only: nothing here reaches the learner. ``episodes_out`` (a dict) receives the
    per-episode ``returns`` and ``lengths``."""
    res = evaluate_in_env(learner, task, episodes=episodes, collect=True)
    if episodes_out is not None:
        episodes_out.update(returns=[float(r) for r in res.returns], lengths=[int(n) for n in res.lengths])
    out = {f"eval_{k}": v for k, v in res.summary().items()}
    if learner.reward is None:  # BC learns no reward and has no model
        return out
    r_fn = learner.reward.predict_numpy
    out.update(reward_corr_expert=reward_correlation(r_fn, expert_true),
               reward_corr_policy=reward_correlation(r_fn, res.transitions))
    if diagnostics:
        out.update(policy_diagnostics(learner, res.transitions, seed=learner.seed + learner.iteration))
    return out


def load_run_data(dataset: str, budget: Budget, data: Optional[Transitions], expert: Optional[Transitions]):
    """(offline data, expert demonstrations) of ``dataset`` at ``budget`` as a run uses them, each loaded
    unless given, both with their true rewards (a run's key holds their fingerprints; evaluation reads
    the rewards, the learner gets blinded copies)."""
    if data is None or expert is None:
        from docirl.paper.data import expert_demonstrations, load_dataset

        data = load_dataset(dataset, budget, seed=0) if data is None else data
        expert = expert_demonstrations(dataset, budget, seed=0) if expert is None else expert
    for name, d in (("data", data), ("expert", expert)):
        if not np.isfinite(d.rewards).all():
            raise ValueError(f"run_experiment: {name}.rewards must hold the true rewards (evaluation needs "
                             f"them; the learner gets a blinded copy)")
    return data, expert


def _resolved_and_locked(run: Any) -> Any:
    """``run_experiment`` with its budget resolved once (``get_budget``: a name or a ``Budget``; the
    wrapped function, ``run_experiment.__wrapped__``, takes the ``Budget``) and under the lock of its run
    directory (``docirl.utils.directory_lock``): a second process on the same run gets
    ``AlreadyRunningError`` instead of both writing into it."""
    @functools.wraps(run)
    def locked(method: str, dataset: str, budget: "str | Budget", seed: int, out_dir: str = "results", *args,
               **kwargs):
        b = get_budget(budget)
        with directory_lock(run_dir(out_dir, b.name, dataset, method, seed), "IRL run"):
            return run(method, dataset, b, seed, out_dir, *args, **kwargs)
    return locked


@dataclass
class _Run:
    """One seed's run directory and what ``run_experiment`` derived from its arguments."""

    name: str
    """The canonical method name."""
    dataset: str
    budget: Budget
    seed: int
    mc: MethodConfig
    """The method's config, ``overrides`` applied."""
    task: str
    expert: Transitions
    """The expert demonstrations with TRUE rewards (evaluation only)."""
    directory: str
    config: dict
    """What ``config.json`` holds: everything that determines the run."""
    every: int
    """Evaluate every ``every`` iterations (and at the last)."""
    ledger: Optional[str] = None
    """The ledger's root (``docirl.ledger.ledger_root``; None: no ledger)."""

    def path(self, file: str) -> str:
        return os.path.join(self.directory, file)


def find_run_record(method: str, dataset: str, budget: Budget, seed: int, results: str = "results",
                    ledger_path: Optional[str] = None, overrides: Optional[dict] = None, data: Any = None
                    ) -> Optional[dict]:
    """The ledger record of the run ``run_experiment`` would make for these arguments (``data``: the
    ``(data, expert)`` pair when already loaded); None when not recorded or the ledger is off."""
    from docirl.experiments import run_records

    b = budget
    data, expert = data if data is not None else load_run_data(dataset, b, None, None)
    run = _describe_run(method, dataset, b, seed, results, None, data, expert, overrides, None, None, ledger_path)
    return run_records.find_record(run.ledger, run.config)


def _describe_run(method: str, dataset: str, b: Budget, seed: int, out_dir: str, dynamics: Any, data: Transitions,
                  expert: Transitions, overrides: Optional[dict], eval_every: Optional[int],
                  eval_episodes: Optional[int], ledger: Optional[str] = None) -> _Run:
    """The run of ``seed`` as ``config.json`` describes it (nothing read or written)."""
    name = canonical_method(method)
    mc = method_config(name, dataset, b)
    if overrides:
        mc = replace(mc, learner=replace(mc.learner, **overrides))
    cfg = mc.learner
    task = data.meta.get("task") or dataset.split("-")[0]
    directory = run_dir(out_dir, b.name, dataset, name, seed)
    every = eval_every or max(1, cfg.iterations // 10)
    config = json_normalised({
        "method": name, "dataset": dataset, "task": task, "budget": b.name,
        "seed": seed, "method_config": method_key(mc), "eval_every": every,
        "eval_episodes": eval_episodes or min(5, b.eval_episodes), "final_eval_episodes": b.eval_episodes,
        "data": {"description": data.meta.get("description", ""), "n": len(data),
                 "fingerprint": data.fingerprint()},
        "expert": {"description": expert.meta.get("description", ""), "n": len(expert),
                   "fingerprint": expert.fingerprint()},
        # the model's resolved config, not only its kind and overrides: a change of the model's
        # defaults (e.g. DDMConfig's noise range) makes the run stale, as it makes the model stale
        "dynamics": (given_model_key(dynamics) if dynamics is not None
                     else {"kind": "none"} if mc.spec.model_kind == "none"  # BC: no model
                     else {"kind": mc.spec.model_kind, "overrides": mc.dynamics_overrides,
                           "config": model_config_key(mc.spec.model_kind, b, seed, mc.dynamics_overrides)}),
    })
    return _Run(name, dataset, b, seed, mc, task, expert, directory, config, every, ledger_root(ledger))


def run_state(method: str, dataset: str, budget: Budget, seed: int, out_dir: str = "results", *,
              data: Optional[Transitions] = None, expert: Optional[Transitions] = None,
              ledger: Optional[str] = None) -> str:
    """Whether the run with the default configuration needs computing: ``"recorded"`` (the ledger
    holds its record: restoring it computes nothing), ``"complete"`` (not in the ledger, but its
    directory holds its summary with this config: reading it records it) or ``"missing"``. Loads the
    data (the config holds its fingerprint)."""
    b = budget
    data, expert = load_run_data(dataset, b, data, expert)
    run = _describe_run(method, dataset, b, seed, out_dir, None, data, expert, None, None, None, ledger)
    if run_records.find_record(run.ledger, run.config) is not None:
        return "recorded"
    cfg_path = run.path(CONFIG)
    if (os.path.exists(run.path(SUMMARY)) and os.path.exists(cfg_path)
            and read_json(cfg_path, "the run's config.json") == run.config):
        return "complete"
    return "missing"


def _open_run(method: str, dataset: str, b: Budget, seed: int, out_dir: str, dynamics: Any, data: Transitions,
              expert: Transitions, overrides: Optional[dict], eval_every: Optional[int],
              eval_episodes: Optional[int], replace_stale: bool,
              ledger: Optional[str] = None) -> tuple[_Run, Optional[dict]]:
    """The run of ``seed`` and, when it is complete with this configuration, its summary: from its
    directory (recorded in the ledger ``ledger`` first, when the ledger lacks it) or, when the ledger
    holds its record, restored from there (``run_records.restore``: nothing is recomputed).
    Otherwise its directory holds this ``config.json`` afterwards (a run with a different one
    raises, or is set aside with ``replace_stale``)."""
    run = _describe_run(method, dataset, b, seed, out_dir, dynamics, data, expert, overrides, eval_every,
                        eval_episodes, ledger)
    directory, config = run.directory, run.config
    cfg_path, sum_path = run.path(CONFIG), run.path(SUMMARY)
    record = run_records.find_record(run.ledger, config)
    if os.path.exists(cfg_path):
        old = read_json(cfg_path, "the run's config.json")
        if old != config:
            changed = sorted(k for k in set(old) | set(config) if old.get(k) != config.get(k))
            if not replace_stale:
                raise ValueError(f"{cfg_path} holds a different configuration (differs in {changed}); use "
                                 f"another out_dir, delete {directory}, or pass replace_stale=True to rerun")
            set_aside(directory, f"its configuration differs in {changed}")
        elif os.path.exists(sum_path):
            summary = read_json(sum_path, "the run's summary.json", keys=("method", "iterations", "final_return_mean"))
            if record is None and run.ledger is not None:
                _record(run, summary, _read_rows(run.path(METRICS)), None, run_records.read_reward_sample(directory))
            return run, summary
    if record is not None:
        return run, run_records.restore(directory, record, run_records.record_path(run.ledger, config))
    os.makedirs(directory, exist_ok=True)
    atomic_write_json(config, cfg_path)
    return run, None


def _run_dynamics(run: _Run, learner_data: Transitions, out_dir: str, device: str, progress: bool,
                  replace_stale: bool) -> Any:
    """The run's cached dynamics model of its method's kind (trained first if not cached); None for a
    method without a model (BC)."""
    kind = run.mc.spec.model_kind
    if kind == "none":
        return None
    return load_or_train_dynamics(kind, learner_data, run.budget, run.seed,
                                  dynamics_dir(out_dir, run.budget.name, run.dataset, kind, run.seed),
                                  device, run.mc.dynamics_overrides, progress, replace_stale=replace_stale)


def _read_checkpoint(run: _Run) -> Optional[dict]:
    """The run's checkpoint, None when it has none (loaded on the CPU: generator states must be CPU
    tensors; the learner moves the rest)."""
    path = run.path(CHECKPOINT)
    if not os.path.exists(path):
        return None
    return load_torch_state(path, "an IRL learner checkpoint (docirl.experiments.runs)", keys=("name", "iteration"))


def _load_checkpoint(run: _Run, load: Any, which: Optional[str] = None) -> None:
    """``load()`` (a learner's ``load_state_dict`` of the run's checkpoint); a checkpoint of another
    learner or of other shapes fails naming the file instead of with the learner's KeyError."""
    try:
        load()
    except (KeyError, ValueError, RuntimeError, TypeError, IndexError) as exc:
        first = (str(exc).splitlines() or [""])[0]
        raise run_records.FileFormatError(
            f"{which or run.path(CHECKPOINT)}: not a checkpoint of this run's learner ({run.name}; "
            f"{type(exc).__name__}: {first}); delete it to rerun from the start") from None


def _resumed_rows(run: _Run, iteration: int) -> list[dict]:
    """The metrics rows 1..``iteration`` of a run resumed at ``iteration`` (its checkpoint's). A
    ``metrics.csv`` that lacks any of them (deleted, truncated, or rows missing) is refused naming the
    file: resuming would record and summarise a run whose learning curve has holes."""
    rows = _read_rows(run.path(METRICS), iteration)
    found = [int(r["iteration"]) for r in rows]
    if found != list(range(1, iteration + 1)):
        missing = sorted(set(range(1, iteration + 1)) - set(found))
        raise run_records.FileFormatError(
            f"{run.path(METRICS)}: the checkpoint is at iteration {iteration} but the file holds rows for "
            f"iterations {found[:3]}{'...' if len(found) > 3 else ''} ({len(missing)} missing, e.g. {missing[:3]}); "
            f"restore the file, or delete {run.directory} to rerun")
    return rows


def _record_iteration(run: _Run, learner, row: dict, rows: list, diagnostics: bool, checkpoint: Optional[Any]) -> None:
    """Iteration ``learner.iteration``'s row, with the evaluation on evaluation iterations, appended
    to ``rows``; with ``checkpoint`` (a callable giving the learner state), metrics.csv and then the
    checkpoint written: a kill before the checkpoint only repeats this iteration on resume, whose
    ``_read_rows`` drops the row past the checkpoint (checkpoint first would lose the row)."""
    it = learner.iteration
    if it % run.every == 0 or it == run.mc.learner.iterations:
        t0 = time.perf_counter()
        row.update(_evaluate(learner, run.task, run.expert, run.config["eval_episodes"], diagnostics))
        row["time_eval"] = time.perf_counter() - t0
    rows.append(row)
    if checkpoint is not None:
        _write_rows(run.path(METRICS), rows)
        atomic_torch_save(checkpoint(), run.path(CHECKPOINT))


def _finish_run(run: _Run, learner, rows: list, diagnostics: bool) -> dict:
    """The final evaluation (the budget's ``eval_episodes``), reward.pt, policy.pt and, last,
    summary.json of a run whose iterations are done."""
    _write_rows(run.path(METRICS), rows)
    episodes: dict = {}
    final = _evaluate(learner, run.task, run.expert, run.budget.eval_episodes, diagnostics, episodes)
    sample = None
    if learner.reward is not None:
        atomic_torch_save(learner.reward.state_dict(), run.path("reward.pt"))
        sample = run_records.reward_sample(learner.reward.predict_numpy, run.expert)
        atomic_write_json(sample, run.path(run_records.REWARD_SAMPLE))
    atomic_torch_save(learner.policy.state_dict(), run.path("policy.pt"))
    timing = {k: float(np.nansum([r.get(k, math.nan) for r in rows]))
              for k in ("time_prepare", "time_rollout", "time_sac", "time_reward", "time_eval")}
    summary = {"method": run.name, "dataset": run.dataset, "budget": run.budget.name, "seed": run.seed,
               "iterations": learner.iteration,
               **{f"final_{k.removeprefix('eval_')}": v for k, v in final.items()},
               **{f"total_{k}": v for k, v in timing.items()}}
    atomic_write_json(summary, run.path(SUMMARY), checksum=True)
    if run.ledger is not None:
        _record(run, summary, rows, episodes, sample)
    return summary


def _record(run: _Run, summary: dict, rows: list, episodes: Optional[dict], sample: Optional[dict]) -> str:
    """The ledger record of the complete ``run`` (``run_records.write_record``)."""
    default = method_key(method_config(run.name, run.dataset, run.budget))
    command = (RUN_COMMAND if run.config["method_config"] == json_normalised(default) else OVERRIDDEN_COMMAND).format(
        method=run.name, dataset=run.dataset, budget=run.budget.name, seed=run.seed)
    return run_records.write_record(run.ledger, run.config, summary, rows, episodes, sample, command)


@_resolved_and_locked
def run_experiment(method: str, dataset: str, budget: Budget, seed: int, out_dir: str = "results",
                   dynamics: Any = None, device: str = "cpu", progress: bool = True, *,
                   data: Optional[Transitions] = None, expert: Optional[Transitions] = None,
                   overrides: Optional[dict] = None, eval_every: Optional[int] = None,
                   eval_episodes: Optional[int] = None, checkpoint_every: int = 1, save_buffer: bool = True,
                   stop_after_iterations: Optional[int] = None, replace_stale: bool = False,
                   diagnostics: bool = True, ledger: Optional[str] = None) -> Optional[dict]:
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
    (``docirl.measure.diagnostics``; evaluation only). ``ledger``: the ledger's root
    (``docirl.ledger.ledger_root``; "" for none): a run it holds is restored from its record, a
    completed run is recorded there. Returns the summary dict.
    A second process running the same run directory meanwhile gets ``AlreadyRunningError``.
    Several seeds of one method and dataset: ``run_seed_batch`` (same files, batched updates).
    """
    b = budget  # resolved by the decorator
    data, expert = load_run_data(dataset, b, data, expert)
    run, summary = _open_run(method, dataset, b, seed, out_dir, dynamics, data, expert, overrides, eval_every,
                             eval_episodes, replace_stale, ledger)
    if summary is not None:
        return summary
    cfg = run.mc.learner
    learner_data, learner_expert = blind(data), blind(expert)
    if dynamics is None:
        dynamics = _run_dynamics(run, learner_data, out_dir, device, progress, replace_stale)
    learner = build_learner(run.mc, learner_data, learner_expert, dynamics, run.task, seed, device)
    state = _read_checkpoint(run)
    if state is not None:
        _load_checkpoint(run, lambda: learner.load_state_dict(state))
    rows = _resumed_rows(run, learner.iteration)
    done_now = 0
    bar = tqdm(total=cfg.iterations, initial=learner.iteration, disable=not progress, desc=f"{run.name} {dataset}")
    while learner.iteration < cfg.iterations:
        row = learner.step()
        it = learner.iteration
        save = it % checkpoint_every == 0 or it == cfg.iterations
        _record_iteration(run, learner, row, rows, diagnostics,
                          (lambda: learner.state_dict(include_buffer=save_buffer)) if save else None)
        if "eval_return_mean" in row:
            bar.set_postfix(ret=f"{row['eval_return_mean']:.0f}")
        bar.update(1)
        done_now += 1
        if stop_after_iterations is not None and done_now >= stop_after_iterations and it < cfg.iterations:
            bar.close()
            return None
    bar.close()
    return _finish_run(run, learner, rows, diagnostics)


def run_seed_batch(method: str, dataset: str, budget: "str | Budget", seeds: Sequence[int], out_dir: str = "results",
                   dynamics: Any = None, device: str = "cpu", progress: bool = True, *,
                   data: Optional[Transitions] = None, expert: Optional[Transitions] = None,
                   overrides: Optional[dict] = None, eval_every: Optional[int] = None,
                   eval_episodes: Optional[int] = None, checkpoint_every: int = 1, save_buffer: bool = True,
                   stop_after_iterations: Optional[int] = None, replace_stale: bool = False,
                   diagnostics: bool = True, ledger: Optional[str] = None) -> list[Optional[dict]]:
    """``run_experiment`` of each of ``seeds`` (same arguments), the seeds trained as one
    ``SeedBatchedIRL`` (their SAC updates batched); the summaries in the order of ``seeds`` (a seed
    listed twice runs, and is returned, once).

    Each seed gets exactly the files ``run_experiment`` writes for it (run directory, config.json,
    metrics.csv, checkpoint.pt, reward.pt, policy.pt, summary.json; the same stale-config rules),
    so batched and single-seed runs resume each other; its numbers equal its single-seed run's up
    to float rounding (``tests/experiments/test_batched_runs.py``). Every seed's run directory is locked for
    the whole call. Complete seeds are read back; one seed left runs as ``run_experiment``. Seeds
    whose checkpoints are at different iterations are lined up first: each lagging seed runs alone
    (``run_experiment``) up to the most advanced one's iteration, then all go on batched.
    ``dynamics``: one model for every seed, or ``{seed: model}``; default: each seed's own cached
    model (``dynamics_dir``). ``stop_after_iterations`` counts batched iterations (None for every
    seed not complete then).
    """
    seeds = list(dict.fromkeys(int(s) for s in seeds))
    if not seeds:
        raise ValueError("run_seed_batch: seeds is empty")
    b = get_budget(budget)
    if method_config(method, dataset, b).spec.learner == "bc":  # nothing to batch: BC's steps are cheap
        return [run_experiment(method, dataset, b, s, out_dir, dynamics=None, device=device, progress=progress,
                               data=data, expert=expert, overrides=overrides, eval_every=eval_every,
                               eval_episodes=eval_episodes, checkpoint_every=checkpoint_every, save_buffer=save_buffer,
                               stop_after_iterations=stop_after_iterations, replace_stale=replace_stale,
                               diagnostics=diagnostics, ledger=ledger) for s in seeds]
    data, expert = load_run_data(dataset, b, data, expert)
    models = dynamics if isinstance(dynamics, Mapping) else {s: dynamics for s in seeds}
    missing = [s for s in seeds if s not in models] if isinstance(dynamics, Mapping) else []
    if missing:
        raise ValueError(f"run_seed_batch: dynamics has no model for seeds {missing} (keys: {sorted(models)})")
    single = dict(budget=b, out_dir=out_dir, device=device, progress=progress, data=data, expert=expert,
                  overrides=overrides, eval_every=eval_every, eval_episodes=eval_episodes,
                  checkpoint_every=checkpoint_every, save_buffer=save_buffer, replace_stale=replace_stale,
                  diagnostics=diagnostics, ledger=ledger)
    if len(seeds) == 1:
        return [run_experiment(method, dataset, seed=seeds[0], dynamics=models[seeds[0]],
                               stop_after_iterations=stop_after_iterations, **single)]
    summaries: dict[int, Optional[dict]] = {}
    with ExitStack() as locks:
        for s in seeds:
            locks.enter_context(directory_lock(run_dir(out_dir, b.name, dataset, method, s), "IRL run"))
        runs: dict[int, _Run] = {}
        for s in seeds:
            run, summary = _open_run(method, dataset, b, s, out_dir, models[s], data, expert, overrides, eval_every,
                                     eval_episodes, replace_stale, ledger)
            if summary is None:
                runs[s] = run
            else:
                summaries[s] = summary
        states = {s: _read_checkpoint(run) for s, run in runs.items()}
        at = {s: 0 if st is None else int(st["iteration"]) for s, st in states.items()}
        if len(set(at.values())) > 1:  # line the lagging seeds up with the most advanced one, alone
            target = max(at.values())
            for s in [s for s in runs if at[s] < target]:
                alone = {**single, "checkpoint_every": 1, "replace_stale": False, "progress": False}
                summary = run_experiment.__wrapped__(method, dataset, seed=s, dynamics=models[s],
                                                     stop_after_iterations=target - at[s], **alone)
                if summary is None:
                    states[s] = _read_checkpoint(runs[s])
                else:  # the most advanced seed had done every iteration: this one is complete now
                    summaries[s] = summary
                    del runs[s]
        if len(runs) == 1:
            (s,) = runs
            summaries[s] = run_experiment.__wrapped__(method, dataset, seed=s, dynamics=models[s],
                                                      stop_after_iterations=stop_after_iterations, **single)
        elif runs:
            _train_batched(list(runs.values()), models, {s: states[s] for s in runs}, data, expert, summaries,
                           out_dir, device, progress, checkpoint_every, save_buffer, stop_after_iterations,
                           replace_stale, diagnostics)
    return [summaries.get(s) for s in seeds]


def _train_batched(runs: list[_Run], models: Mapping[int, Any], states: Mapping[int, Optional[dict]],
                   data: Transitions, expert: Transitions, summaries: dict, out_dir: str, device: str,
                   progress: bool, checkpoint_every: int, save_buffer: bool, stop_after_iterations: Optional[int],
                   replace_stale: bool, diagnostics: bool) -> None:
    """``run_seed_batch``'s training of ``runs`` (seeds at one iteration) as one ``SeedBatchedIRL``:
    per iteration one batched step (paper Sec. III-C's IRL iteration for every seed,
    ``SeedBatchedIRL.step``), then per seed its evaluation, metrics row and checkpoint as in
    ``run_experiment``; the complete seeds' summaries go into ``summaries``."""
    learner_data, learner_expert = blind(data), blind(expert)  # one blinded copy, read by every seed
    dyn = {run.seed: models[run.seed] if models[run.seed] is not None
           else _run_dynamics(run, learner_data, out_dir, device, progress, replace_stale) for run in runs}
    first = runs[0]
    batched = SeedBatchedIRL.build(
        lambda seed: build_learner(first.mc, learner_data, learner_expert, dyn[seed], first.task, seed, device),
        [run.seed for run in runs])
    if all(states[run.seed] is not None for run in runs):
        _load_checkpoint(runs[0], lambda: batched.load_state_dicts([states[run.seed] for run in runs]),
                         f"one of {[run.path(CHECKPOINT) for run in runs]}")
    rows = [_resumed_rows(run, batched.iteration) for run in runs]
    iterations = first.mc.learner.iterations
    done_now = 0
    bar = tqdm(total=iterations, initial=batched.iteration, disable=not progress,
               desc=f"{first.name} {first.dataset} seeds {[run.seed for run in runs]}")
    while batched.iteration < iterations:
        new_rows = batched.step()
        batched._sync_actors()
        it = batched.iteration
        save = it % checkpoint_every == 0 or it == iterations
        for s, (run, learner, row) in enumerate(zip(runs, batched.learners, new_rows)):
            _record_iteration(run, learner, row, rows[s], diagnostics, None)
        if save:
            seed_states = batched.state_dicts(include_buffer=save_buffer)
            for run, seed_rows, state in zip(runs, rows, seed_states):
                _write_rows(run.path(METRICS), seed_rows)  # rows first, as in run_experiment
                atomic_torch_save(state, run.path(CHECKPOINT))
        bar.update(1)
        done_now += 1
        if stop_after_iterations is not None and done_now >= stop_after_iterations and it < iterations:
            bar.close()
            return
    bar.close()
    batched._sync_actors()
    for run, learner, seed_rows in zip(runs, batched.learners, rows):
        summaries[run.seed] = _finish_run(run, learner, seed_rows, diagnostics)


def dynamics_job(method: str, dataset: str, budget: Budget, seed: int, out_dir: str = "results",
                 device: str = "cpu", replace_stale: bool = False) -> Optional[dict]:
    """The ``fit_cached_dynamics`` job that fits the model ``run_experiment`` of ``method`` will load
    (None for a method without a model)."""
    mc = method_config(method, dataset, budget)
    if mc.spec.model_kind == "none":
        return None
    return fit_job(mc.spec.model_kind, dataset, budget, seed, out_dir, device, mc.dynamics_overrides, replace_stale)


def _one_ray_session(backend: Optional[str]):
    """On the Ray backend, one Ray connection (or local instance) for both stages of a grid."""
    if resolve_backend(backend) != "ray":
        return nullcontext()
    from docirl.experiments.parallel_ray import ray_session

    return ray_session()


def _job_label(job: dict) -> str:
    return f"{job['method']} {job['dataset']} seed{job['seed']}"


def _batch_label(job: dict) -> str:
    return f"{job['method']} {job['dataset']} seeds {list(job['seeds'])}"


def run_experiments(runs: Iterable[tuple[str, str, int]], budget: "str | Budget", out_dir: str = "results",
                    device: str = "cpu", workers: Optional[int] = None, replace_stale: bool = False,
                    progress: bool = True, backend: Optional[str] = None,
                    batch_seeds: bool = True, ledger: Optional[str] = None) -> dict[tuple[str, str, int], dict]:
    """Every ``(method, dataset, seed)`` of ``runs`` at ``budget``, ``workers`` processes at a time.

    First the distinct dynamics models the runs still to compute need are fitted (in parallel, each
    once), then the runs themselves; complete runs are read back and runs the ledger ``ledger``
    holds are restored from their records (``run_state``), neither recomputed nor fitted for, and
    interrupted ones resume.
    Each job uses one torch thread (``docirl.experiments.parallel``), so results do not depend on ``workers``
    (default: one per CPU core; one on a GPU) nor on ``backend`` (``local`` or ``ray``; default
    ``docirl.experiments.parallel.resolve_backend``). ``batch_seeds``: the seeds of one (method, dataset) run as
    one job, ``run_seed_batch`` (their SAC updates batched; each seed's files and numbers, up to
    float rounding, those of its ``run_experiment``); ``False``, or a cell with one seed: one
    ``run_experiment`` job per seed. A run listed twice (also under an alias, e.g. ``ours`` and
    its canonical name ``ours-stability``: one run directory) runs once. Returns ``{(canonical
    method, dataset, seed): summary}``. With ``DOCIRL_COMPUTE=none`` (``docirl.ledger.compute_mode``)
    the runs that are neither recorded nor finished in ``out_dir`` are left out (printed, absent from
    the result) and nothing is fitted or trained.
    """
    b = get_budget(budget)
    runs = list(dict.fromkeys((canonical_method(m), d, int(s)) for m, d, s in runs))  # aliases: once
    workers = default_workers(device) if workers is None else workers
    common = dict(budget=b, out_dir=out_dir, device=device, replace_stale=replace_stale)
    fits: dict[str, dict] = {}
    data, states = {}, {}
    for m, d, s in runs:
        if d not in data:
            data[d] = load_run_data(d, b, None, None)
        states[m, d, s] = run_state(m, d, b, s, out_dir, data=data[d][0], expert=data[d][1], ledger=ledger)
    if not may_compute():  # DOCIRL_COMPUTE=none: only what the ledger (or a finished run) holds
        left_out = [r for r in runs if states[r] == "missing"]
        if left_out:
            print(f"run_experiments: {COMPUTE_ENV}=none: {len(left_out)} of {len(runs)} runs are not "
                  f"recorded and are left out (not run): " + ", ".join(f"{m} {d} seed{s}" for m, d, s in left_out))
        runs = [r for r in runs if states[r] != "missing"]
        if not runs:
            return {}
    for m, d, s in runs:
        if states[m, d, s] != "missing":
            continue
        job = dynamics_job(m, d, seed=s, **common)
        if job is not None:
            fits.setdefault(job["directory"], job)
    common["ledger"] = ledger  # the jobs carry the resolved Budget (it pickles): no worker resolves a name
    grid = dict(progress=progress, backend=backend, results_dir=out_dir)
    cells: dict[tuple[str, str], list[int]] = {}
    for m, d, s in runs:
        cells.setdefault((m, d), []).append(s)
    batched = batch_seeds and any(len(seeds) > 1 for seeds in cells.values())
    with _one_ray_session(backend):
        run_jobs(fit_cached_dynamics, list(fits.values()), workers, desc="dynamics models",
                 label=lambda j: j["directory"], **grid)
        if not batched:
            jobs = [dict(method=m, dataset=d, seed=s, progress=False, **common) for m, d, s in runs]
            return dict(zip(runs, run_jobs(run_experiment, jobs, workers, desc="IRL runs", label=_job_label, **grid)))
        jobs = [dict(method=m, dataset=d, seeds=seeds, progress=False, **common) for (m, d), seeds in cells.items()]
        per_cell = run_jobs(run_seed_batch, jobs, workers, desc="IRL runs (seed batches)", label=_batch_label, **grid)
    out = {(job["method"], job["dataset"], s): summary
           for job, summaries in zip(jobs, per_cell) for s, summary in zip(job["seeds"], summaries)}
    return {r: out[r] for r in runs}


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
    from docirl.experiments.arguments import run_argument_error

    problem = run_argument_error(a.method, a.dataset, a.budget, a.seed, a.device, a.threads)
    if problem:  # before anything is written or locked
        raise SystemExit(f"docirl.experiments.runs: {problem}")
    torch.set_num_threads(a.threads)
    summary = run_experiment(a.method, a.dataset, a.budget, a.seed, a.out, device=a.device)
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
