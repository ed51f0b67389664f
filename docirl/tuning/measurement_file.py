"""Resumable measurement files shared by the tuning measurements (``bayes_tuning``, ``noise_range``):
one JSON per measurement with its settings and one entry per case, each written atomically as soon
as the case is measured, so an interrupted run resumes where it stopped."""

from __future__ import annotations

import datetime
import json
import os
from typing import Any, Callable, Iterable


def read_measurement(path: str, module: str, keys: Iterable[str]) -> dict:
    """A JSON result file written by ``docirl.experiments.<module>``, checked to be a dict with
    ``keys``; a clear error naming the file when it is missing, not JSON or of another kind."""
    if not os.path.exists(path):
        raise FileNotFoundError(f"{path}: no {module} result; run python -m docirl.experiments.{module} "
                                "(see its docstring)")
    with open(path) as f:
        try:
            result = json.load(f)
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}: not a {module} result file ({e}); delete it to start over") from e
    keys = tuple(keys)
    if not isinstance(result, dict) or not set(keys) <= set(result):
        raise ValueError(f"{path}: not a {module} result file (expected the keys {', '.join(keys)}; got "
                         f"{sorted(result) if isinstance(result, dict) else type(result).__name__})")
    return result


def measure_missing_cases(result: dict, path: str, cases: Iterable[Any], measure: Callable[[Any], dict],
                          describe: Callable[[dict], str]) -> dict:
    """Measure each of ``cases`` (objects with a ``name``) not yet in ``result["cases"]`` with
    ``measure(case)``, stamp the entry with the cores busy at its start and the UTC date, write
    ``result`` to ``path`` atomically after each case and print ``describe(entry)``; returns ``result``."""
    from docirl.experiments.reporting import busy_cores
    from docirl.utils import atomic_write_json

    for case in cases:
        if case.name in result["cases"]:
            continue
        busy = busy_cores()
        entry = measure(case)
        entry["busy_cores_at_start"] = busy
        entry["date"] = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        result["cases"][case.name] = entry
        atomic_write_json(result, path)
        print(f"{case.name}: {describe(entry)}", flush=True)
    return result


def busy_cores_sentence(result: dict) -> str:
    """'other processes kept a, b, ... cores busy at the start of each fit (fit times are upper bounds).'"""
    return ("other processes kept " + ", ".join(f"{e['busy_cores_at_start']:.1f}" for e in result["cases"].values())
            + " cores busy at the start of each fit (fit times are upper bounds).")


def write_markdown(lines: Iterable[str], path: str) -> None:
    """``lines`` joined by newlines into ``path``, atomically."""
    from docirl.utils import atomic_path

    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write("\n".join(lines))
