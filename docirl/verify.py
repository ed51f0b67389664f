"""Verify ledger records by recomputing their beginning: what lets a reader trust a shipped number
without recomputing the whole plan.

    python -m docirl.pipeline verify --budget cpu --sample 3

``verify_sample`` draws records from the ledger (seeded) and, for each,

* an IRL record: reruns the first ``irl_iterations`` iterations of the run with the record's
  configuration (a method's defaults, or a tuning run's variant: ``irl_overrides``; in a scratch
  directory; the dynamics model from the results cache, fit there first when missing) and compares
  every metrics column but the timings with the record's first rows;
* a dynamics record: refits the model for its first ``dynamics_steps`` gradient steps of the full
  fit (same config, split, seed and learning-rate schedule) and compares the fit history's entries
  up to there with the record's.

A record whose key is not what today's code would compute (another config or data) is reported as
``stale``, not compared. The verdict per record is ``ok`` when the largest relative difference is at
most ``tolerance`` (a record made on this CPU: recomputation is bitwise equal), or, for a record made
on another CPU, at most ``CROSS_CPU_TOLERANCE`` of its kind; an IRL record from another CPU is
``not comparable`` (reported with its differences, not a failure) when beyond ``tolerance``. A CPU
is "the same" only when its model, family/model and dispatched ISA all match
(``docirl.provenance.same_cpu``); a record that names its model only is held to the cross-CPU rule.
"""

from __future__ import annotations

import math
import os
import random
import shutil
import tempfile
from typing import Iterable, Optional

from docirl import ledger
from docirl.config import Budget, get_budget
from docirl.provenance import cpu_label, same_cpu

DEFAULT_TOLERANCE = 1e-4
"""Largest relative difference accepted between a record and its recomputation on the CPU that made it
(verify's default; measured there: 0, bitwise equal)."""
CROSS_CPU_TOLERANCE: dict[str, Optional[float]] = {"dynamics": 0.05, "irl": None}
"""Largest relative difference accepted for a record made on another CPU, by kind (None: not comparable
by recomputation). Measured by recomputing records with another MKL code path on one CPU and on a
second CPU family (``bench/cross_isa.py``; docs/ledger.md#across-cpus): a dynamics fit's first 500
steps moved by up to about 1% (5% accepted), while an IRL run's first iteration can already differ
(its SAC losses, after 400 updates with other GEMM kernels; then the rollouts' termination decisions
and the reward gap): RL runs from two CPU families agree in distribution, not digit by digit."""


def largest_difference(recorded: Iterable[dict], recomputed: Iterable[dict], align: str,
                       skip_prefix: tuple[str, ...] = ("time_",)) -> dict:
    """``{"compared": n values, "abs": largest |a - b|, "rel": largest |a - b| / max(|a|, |b|), "column":
    where it is}`` over the rows of both whose ``align`` value matches, every column both have (but
    those starting with ``skip_prefix``); NaN against NaN counts as equal, NaN against a number as
    a relative difference of infinity."""
    index = {r[align]: r for r in recomputed if align in r}
    out = {"compared": 0, "abs": 0.0, "rel": 0.0, "column": None}
    for row in recorded:
        other = index.get(row.get(align))
        if other is None:
            continue
        for col, a in row.items():
            if col == align or col.startswith(skip_prefix) or col not in other:
                continue
            b = other[col]
            if not all(isinstance(v, (int, float)) for v in (a, b)):
                continue
            out["compared"] += 1
            if math.isnan(a) and math.isnan(b):
                continue
            diff = abs(a - b)
            rel = math.inf if math.isnan(diff) else diff / max(abs(a), abs(b), 1e-300) if diff else 0.0
            if rel > out["rel"]:
                out.update(abs=diff, rel=rel, column=col)
    return out


def _history_rows(history: dict) -> list[dict]:
    """A fit history ``{column: [values]}`` as rows."""
    n = len(history.get("step", []))
    return [{k: v[i] for k, v in history.items() if isinstance(v, list) and len(v) == n} for i in range(n)]


STALE_MODEL = "today's code or data gives this model another key"
STALE_RUN = "today's code or data gives this run another configuration"


def is_current(record: dict, budget: "Budget") -> bool:
    """Whether today's code and data give ``record`` (an IRL or dynamics record of ``budget``, the
    resolved ``key["budget"]``) its key: only such a record can be recomputed and compared (the check
    ``verify_irl`` / ``verify_dynamics`` make first)."""
    key, b = record["key"], budget
    if record["kind"] == "dynamics":
        from docirl.experiments.model_records import model_key
        from docirl.paper.data import load_dataset

        data = load_dataset(key["dataset"], b, seed=0)
        return ledger.key_digest(model_key(key["model"], key["dataset"], b, key["seed"], data.fingerprint())) \
            == record["key_sha256"]
    if record["kind"] == "irl":
        return irl_overrides(record, b)[0]
    raise ValueError(f"is_current: a {record['kind']!r} record is not recomputed by verify (irl or dynamics only)")


def irl_overrides(record: dict, budget: "Budget") -> tuple[bool, Optional[dict]]:
    """``(current, overrides)`` of an IRL record: whether today's code gives it its key, and the
    ``run_experiment`` overrides that do: None for the method's defaults, else those of the tuning or
    check variant (``docirl.tuning.plan.variants_of``) whose run it is."""
    from docirl.experiments.runs import _describe_run, load_run_data

    key, b = record["key"], budget
    data, expert = load_run_data(key["dataset"], b, None, None)
    for overrides in [None] + _variant_overrides(key["method"], key["dataset"], b):
        today = _describe_run(key["method"], key["dataset"], b, key["seed"], "results", None, data, expert,
                              overrides, None, None, "")
        if ledger.key_digest(today.config) == record["key_sha256"]:
            return True, overrides
    return False, None


def _variant_overrides(method: str, dataset: str, budget: "Budget") -> list[dict]:
    """The overrides of every tuning or check variant of ``method`` on ``dataset`` (each once)."""
    from docirl.tuning.plan import run_overrides, variants_of

    out: list[dict] = []
    for v in variants_of(method):
        ov = run_overrides(v, dataset, budget)
        if ov and ov not in out:
            out.append(ov)
    return out


def verify_dynamics(record: dict, steps: int, device: str = "cpu") -> dict:
    """Refit the model of a dynamics record for ``steps`` gradient steps and compare fit histories."""
    from docirl.paper.data import load_dataset, train_heldout_split
    from docirl.paper.store import dynamics_factory
    from docirl.measure.table1 import TABLE1_MODELS

    key = record["key"]
    b = get_budget(key["budget"])
    if not is_current(record, b):
        return {"verdict": "stale", "why": STALE_MODEL}
    data = load_dataset(key["dataset"], b, seed=0)
    spec = TABLE1_MODELS[key["model"]]
    cls, config_for = dynamics_factory(spec.kind)
    model = cls(data.obs_dim, data.act_dim, config_for(b, **{"seed": int(key["seed"]), **spec.overrides}), device)
    train, heldout = train_heldout_split(data, b, key["seed"])
    if spec.kind == "ensemble":  # no schedule over the fit's length: its first steps are a shorter fit's
        history = model.fit(train, heldout, steps=int(steps), progress=False)
    else:  # the learning-rate schedule spans the whole fit: run it, stopping early
        history = model.fit(train, heldout, progress=False, stop_after=int(steps))
    recorded = [r for r in _history_rows(record["result"]["fit_history"] or {}) if r["step"] <= steps]
    return largest_difference(recorded, _history_rows(history), "step")


def verify_irl(record: dict, iterations: int, results: str = "results", device: str = "cpu") -> dict:
    """Rerun the first ``iterations`` iterations of an IRL record's run and compare metrics rows
    (``largest_difference``), also over the first iteration alone and over its SAC columns alone (where
    the runs of two CPUs part: ``CROSS_CPU_TOLERANCE``)."""
    from docirl.experiments.run_records import read_metrics
    from docirl.experiments.runs import METRICS, load_run_data, run_dir, run_experiment

    key = record["key"]
    b = get_budget(key["budget"])
    current, overrides = irl_overrides(record, b)
    if not current:
        return {"verdict": "stale", "why": STALE_RUN}
    data, expert = load_run_data(key["dataset"], b, None, None)
    scratch = tempfile.mkdtemp(prefix="docirl-verify-")
    try:
        models = os.path.join(os.path.abspath(results), b.name, "dynamics")
        os.makedirs(models, exist_ok=True)  # fits made for the check stay cached for the next one
        os.makedirs(os.path.join(scratch, b.name))
        os.symlink(models, os.path.join(scratch, b.name, "dynamics"))
        run_experiment(key["method"], key["dataset"], b, key["seed"], scratch, device=device, progress=False,
                       data=data, expert=expert, stop_after_iterations=int(iterations), ledger="",
                       overrides=overrides)
        rows = read_metrics(os.path.join(run_dir(scratch, b.name, key["dataset"], key["method"], key["seed"]), METRICS))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    recorded = [r for r in ledger.rows(record["result"]["metrics"]) if r["iteration"] <= iterations]
    out = largest_difference(recorded, rows, "iteration")
    first = [r for r in recorded if r["iteration"] == 1]
    out["first iteration"] = largest_difference(first, rows, "iteration")
    out["first iteration, SAC"] = largest_difference(
        [{k: v for k, v in r.items() if k == "iteration" or k.startswith("sac_")} for r in first], rows, "iteration")
    return out


def verify_sample(budget: str, sample: int, results: str = "results", ledger_path: Optional[str] = None,
                  seed: int = 0, irl_iterations: int = 2, dynamics_steps: int = 500,
                  tolerance: float = DEFAULT_TOLERANCE, device: str = "cpu") -> list[dict]:
    """Verify ``sample`` records of ``budget`` drawn with ``seed`` from the ledger; one row per record
    (its path, kind, what was compared, the largest differences, the CPU that made it, the verdict)."""
    here = ledger.machine()
    root = ledger.ledger_root(ledger_path)
    if root is None:
        raise ValueError("verify: the ledger is off (DOCIRL_LEDGER is empty)")
    records = [(p, r) for p, r in ledger.iter_records(root, budget) if r["kind"] in ("irl", "dynamics")]
    if not records:
        raise ValueError(f"verify: the ledger {ledger.display(root)} holds no record of budget {budget!r}")
    from docirl.experiments.job_grid import torch_threads

    drawn = random.Random(seed).sample(records, min(int(sample), len(records)))
    out = []
    for path, record in drawn:
        with torch_threads(1):  # as every job of the campaign and the job grid: the thread count is part of the numbers
            if record["kind"] == "irl":
                res = verify_irl(record, irl_iterations, results, device)
            else:
                res = verify_dynamics(record, dynamics_steps, device)
        made_on = record["provenance"].get("machine", {})
        same = same_cpu(made_on, here)
        if "verdict" not in res:
            res["verdict"] = verdict(res, record["kind"], same, tolerance)
        out.append({"record": ledger.display(path), "kind": record["kind"], **res, "made on": cpu_label(made_on),
                    "same cpu": same})
    return out


def cpu_relation(same_cpu: Optional[bool]) -> str:
    """How a record's CPU stands to this one, as ``verify`` labels it: ``""`` (this CPU), ``another CPU``
    or ``CPU not identified`` (``docirl.provenance.same_cpu``'s True, False, None)."""
    return "" if same_cpu else "another CPU" if same_cpu is False else "CPU not identified"


def verdict(res: dict, kind: str, same_cpu: Optional[bool], tolerance: float = DEFAULT_TOLERANCE) -> str:
    """``ok``, ``differs (> t)`` (a failure), ``not comparable (another CPU)`` or ``nothing compared`` for
    a comparison ``res`` (``largest_difference``'s) of a ``kind`` record made on this CPU (``same_cpu``
    True) or another (False). None (``docirl.provenance.same_cpu``: the record names its CPU model only,
    and this CPU has that name) is held to the cross-CPU tolerance, labelled "CPU not identified": a
    record is failed for a difference only where it was made on a CPU known to be this one."""
    if not res.get("compared"):
        return "nothing compared"
    if res["rel"] <= tolerance:
        return "ok"
    if same_cpu:
        return f"differs (> {tolerance:g})"
    where = cpu_relation(same_cpu)
    limit = CROSS_CPU_TOLERANCE.get(kind)
    if limit is None:
        return f"not comparable ({where})"
    return f"ok ({where})" if res["rel"] <= limit else f"differs (> {limit:g}, {where})"
