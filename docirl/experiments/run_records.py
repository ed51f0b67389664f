"""An IRL run's ledger record (``docirl.ledger``): written when the run completes, restored into a run
directory when a run with the same configuration is asked for again.

The record's key is the run's ``config.json`` (method config, budget, seed, data and expert
fingerprints, the dynamics model's config). Its result holds what every report reads from a run:
``summary`` (``summary.json``), ``metrics`` (every row of ``metrics.csv``, column-wise),
``final_episodes`` (the final evaluation's per-episode returns and lengths) and ``reward_sample``
(the learned reward on the first ``REWARD_SAMPLE_ROWS`` expert tuples, for the learned-vs-true
scatter). Restoring writes exactly those files (``config.json``, ``metrics.csv``, ``summary.json``,
``reward_sample.json``) plus ``ledger.json`` saying which record they came from; no weights, so a
restored run cannot be resumed or re-evaluated, only read.
"""

from __future__ import annotations

import csv
import os
from typing import Any, Optional

import numpy as np

from docirl import ledger
from docirl.utils import FileFormatError, atomic_write_json, checked_atomic_path, read_json, verify_checksum

CONFIG, METRICS, SUMMARY = "config.json", "metrics.csv", "summary.json"
REWARD_SAMPLE = "reward_sample.json"
"""The learned reward on the first expert tuples (``reward_sample``)."""
LEDGER_SOURCE = "ledger.json"
"""In a restored run directory: the record its files came from."""
REWARD_SAMPLE_ROWS = 2000
"""Expert tuples of the reward sample (``learned_vs_true_reward`` plots these)."""
REWARD_SAMPLE_DIGITS = 6
"""Significant digits kept of each learned reward in the sample."""


def run_dir(out_dir: str, budget: str, dataset: str, method: str, seed: int) -> str:
    """``<out_dir>/<budget>/irl/<dataset>/<canonical method>/seed<k>``: an IRL run's directory."""
    from docirl.irl.methods import canonical_method

    return os.path.join(out_dir, budget, "irl", dataset, canonical_method(method), f"seed{seed}")


def read_metrics(path: str, up_to: Optional[int] = None) -> list[dict[str, float]]:
    """The rows of ``metrics.csv`` (iteration <= ``up_to`` when given); [] when the file is missing.
    A value that is not a number, or a file without an ``iteration`` column, raises
    ``FileFormatError`` naming the file, the row and the column."""
    if not os.path.exists(path):
        return []
    verify_checksum(path, "an IRL run's metrics.csv")
    out = []
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames is not None and "iteration" not in reader.fieldnames:
            raise FileFormatError(f"{path}: no 'iteration' column (columns {reader.fieldnames}); expected an IRL "
                                  f"run's metrics.csv (docirl.experiments.runs)")
        for line, r in enumerate(reader, start=2):
            row = {}
            for k, v in r.items():
                if v in ("", None):
                    continue
                try:
                    row[k] = float(v)
                except (TypeError, ValueError):
                    raise FileFormatError(f"{path}: line {line}, column {k!r}: {v!r} is not a number; expected an "
                                          f"IRL run's metrics.csv") from None
            out.append(row)
    return [r for r in out if up_to is None or r["iteration"] <= up_to]


def write_metrics(path: str, rows: list[dict[str, float]]) -> None:
    """``rows`` as ``metrics.csv`` (columns in first-seen order, a missing value left empty), atomically."""
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    with checked_atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, restval="")
        writer.writeheader()
        writer.writerows(rows)


def reward_sample(reward_fn: Any, expert: Any, rows: int = REWARD_SAMPLE_ROWS) -> dict:
    """``{"rows": n, "learned": [r_θ(s, a) of the first n expert tuples]}`` (``REWARD_SAMPLE_DIGITS``
    significant digits); ``reward_fn(obs [n, ds], act [n, da]) -> [n]``."""
    n = min(int(rows), len(expert))
    learned = np.asarray(reward_fn(expert.observations[:n], expert.actions[:n]), dtype=np.float64)
    return {"rows": n, "learned": [float(f"{x:.{REWARD_SAMPLE_DIGITS}g}") for x in learned]}


def read_reward_sample(directory: str) -> Optional[dict]:
    """The run's ``reward_sample.json`` (None when it has none: a run finished before samples existed)."""
    path = os.path.join(directory, REWARD_SAMPLE)
    if not os.path.exists(path):
        return None
    sample = read_json(path, "an IRL run's learned-reward sample", keys=("rows", "learned"))
    if len(sample["learned"]) != sample["rows"]:
        raise FileFormatError(f"{path}: 'learned' has {len(sample['learned'])} values, 'rows' says {sample['rows']}")
    return sample


def record_path(root: str, config: dict) -> str:
    """Where the record of the run with ``config`` (its ``config.json``) lives in the ledger ``root``."""
    return ledger.record_path(root, "irl", config["budget"], config["dataset"], config["method"], config["seed"],
                              config)


def find_record(root: Optional[str], config: dict) -> Optional[dict]:
    """The verified ledger record of the run with ``config`` (None: none, or no ledger)."""
    if root is None:
        return None
    return ledger.lookup(record_path(root, config), "irl", config)


def write_record(root: str, config: dict, summary: dict, rows: list[dict], final_episodes: Optional[dict],
                 sample: Optional[dict], command: str = "") -> str:
    """Record a complete run in the ledger ``root``; returns the record's path. The wall-clock is the
    run's own (``summary``'s ``total_time_*``: iterations and evaluations, not the dynamics fit)."""
    wall = sum(float(v) for k, v in summary.items() if k.startswith("total_time_") and np.isfinite(v))
    result = {"summary": summary, "metrics": ledger.columns(rows), "final_episodes": final_episodes,
              "reward_sample": sample}
    path = record_path(root, config)
    ledger.write_record(path, "irl", config, result, ledger.provenance(wall, command=command))
    return path


def restore(directory: str, record: dict, path: str) -> dict:
    """Write the run files of ``record`` (read from ``path``) into ``directory``; returns the summary.
    ``summary.json`` is written last, so a kill midway leaves a run that is restored again."""
    result = record["result"]
    os.makedirs(directory, exist_ok=True)
    atomic_write_json(record["key"], os.path.join(directory, CONFIG))
    write_metrics(os.path.join(directory, METRICS), ledger.rows(result["metrics"], path))
    if result.get("reward_sample") is not None:
        atomic_write_json(result["reward_sample"], os.path.join(directory, REWARD_SAMPLE))
    atomic_write_json({"record": ledger.display(path), "sha256": record["sha256"], **record["provenance"]},
                      os.path.join(directory, LEDGER_SOURCE))
    atomic_write_json(result["summary"], os.path.join(directory, SUMMARY), checksum=True)
    return result["summary"]


def ledger_source(directory: str) -> Optional[dict]:
    """What a restored run directory's ``ledger.json`` says (None: computed here, not restored)."""
    path = os.path.join(directory, LEDGER_SOURCE)
    return read_json(path, "the ledger source of a restored run", keys=("record",)) if os.path.exists(path) else None


def sources_phrase(results: str, budget: str, datasets, methods, seeds) -> str:
    """``docirl.ledger.sources_phrase`` of the runs of every (dataset, method, seed): a restored run
    counts as from the ledger (its ``ledger.json``), a run computed here, or missing, as computed."""
    return ledger.sources_phrase([(ledger_source(run_dir(results, budget, ds, m, s)) or None)
                                  for ds in datasets for m in methods for s in seeds])
