"""What the ledger holds so far of the reported IRL tables: one line per (dataset, method), each seed's
final return, read from the record the plan's current key finds.

The campaign runs Tables II and III seed by seed over several sessions (``docirl.campaign``), and their
notebooks (05, 06) are rendered once, when a wave of seeds is in. Until then this section of
``reports/<budget>/campaign.md`` shows the records as they land: per-seed values only, no mean over
seeds, interval or verdict (those belong to the notebooks and the claims page, under their stated rule).
Each value is the mean return of the seed's final evaluation (true reward, read by the evaluation alone),
with the number of episodes behind it.
"""

from __future__ import annotations

from typing import Iterable, Optional

from docirl import ledger
from docirl.campaign import REPORTED_IRL, plan
from docirl.config import Budget
from docirl.utils import heading_anchor

REPORTED_TABLES = REPORTED_IRL
"""The tables whose cells are IRL runs reported with the frozen settings (``docirl.campaign.REPORTED_IRL``)."""


def table_labels(table: str) -> dict[str, str]:
    """docirl method -> its label in ``table`` (``TABLE2_METHODS`` / ``TABLE3_ROWS``), in the table's order."""
    from docirl.irl.methods import TABLE2_METHODS, TABLE3_ROWS, canonical_method

    rows = {"Table II": TABLE2_METHODS, "Table III": TABLE3_ROWS}.get(table)
    if rows is None:
        raise ValueError(f"table_labels: table must be one of {REPORTED_TABLES}, got {table!r}")
    return {canonical_method(m): label for label, m in rows.items()}


def seed_value(record: dict) -> tuple[float, int, Optional[float]]:
    """(final return, episodes, mean episode length or None) of an IRL ledger record: its final evaluation."""
    s = record.get("result", {}).get("summary", {})
    if "final_return_mean" not in s or "final_episodes" not in s:
        raise KeyError(f"IRL record {record.get('key_sha256', '?')[:12]}: result.summary lacks "
                       "'final_return_mean' or 'final_episodes'")
    length = s.get("final_length_mean")
    return float(s["final_return_mean"]), int(s["final_episodes"]), None if length is None else float(length)


def _value_text(seed: int, value: float, episodes: int, length: Optional[float]) -> str:
    return f"{seed}: {value:.1f} ({episodes} ep." + ("" if length is None else f", length {length:.0f}") + ")"


RECORDS_HEADING = "Recorded so far (Tables II and III, the frozen settings)"
"""The heading of ``records_section`` on ``campaign.md`` (the front page links it: ``records_anchor``)."""


def records_anchor() -> str:
    """GitHub's anchor of ``RECORDS_HEADING`` (``docirl.utils.heading_anchor``)."""
    return heading_anchor(RECORDS_HEADING)


def recorded_runs(budget: Budget, tables: Iterable[str] = REPORTED_TABLES, results: str = "results",
                  ledger_path: Optional[str] = None) -> list[dict]:
    """One dict per planned cell of ``tables``: ``table, dataset, method, seed`` and ``record`` (the
    ledger record of the cell's current configuration, or None). Loads each dataset once (the key holds
    its fingerprint)."""
    from docirl.experiments.runs import load_run_data, find_run_record

    tables = list(tables)
    cells = [c for c in plan(budget) if c.table in tables and c.kind == "irl" and not c.variant]
    data: dict[str, tuple] = {}
    out = []
    for c in cells:
        if c.dataset not in data:
            data[c.dataset] = load_run_data(c.dataset, budget, None, None)
        rec = find_run_record(c.name, c.dataset, budget, c.seed, results, ledger_path, data=data[c.dataset])
        out.append({"table": c.table, "dataset": c.dataset, "method": c.name, "seed": c.seed, "record": rec})
    return out


def provenance_phrase(records: list[dict], planned: int) -> str:
    """'k of n planned cells recorded (commits …; machines …; dates …; data …)' for ``records``."""
    text = f"{len(records)} of {planned} planned cells recorded"
    if not records:
        return text
    data = sorted({str(r.get("key", {}).get("data", {}).get("description", "?")) for r in records})
    return f"{text} ({ledger.provenance_summary([r.get('provenance', {}) for r in records])}; data: {'; '.join(data)})"


def records_section(runs: list[dict], budget: str) -> str:
    """The Markdown section of ``recorded_runs``: per table, one row per (dataset, method) in the table's
    order, the recorded seeds' values (``seed_value``) and how many of the planned seeds they are."""
    lines = [f"## {RECORDS_HEADING}", "",
             "Each value is one seed's final return: the mean true return of its final evaluation "
             "(in brackets: its episodes and their mean length, which shows a policy that falls early on the tasks that "
             "terminate), read from the ledger record of the cell's current configuration. "
             "No mean over seeds, interval or verdict here: notebooks 05 and 06 render those once a wave of "
             "seeds is in, and the claims page reads them.", ""]
    for table in REPORTED_TABLES:
        rows = [r for r in runs if r["table"] == table]
        if not rows:
            continue
        labels = table_labels(table)
        found = [r["record"] for r in rows if r["record"] is not None]
        lines += [f"### {table}", "", f"Budget `{budget}`: {provenance_phrase(found, len(rows))}.", ""]
        if not found:
            continue
        lines += ["| dataset | method | seeds recorded | final return per seed |", "|---|---|---|---|"]
        planned: dict[tuple[str, str], list[dict]] = {}  # (dataset, method) -> its cells
        for r in rows:
            planned.setdefault((r["dataset"], r["method"]), []).append(r)
        datasets = list(dict.fromkeys(r["dataset"] for r in rows))  # the plan's order
        recorded = {r["dataset"] for r in rows if r["record"] is not None}
        empty = [ds for ds in datasets if ds not in recorded]
        for ds in (ds for ds in datasets if ds in recorded):
            for m in (m for m in labels if (ds, m) in planned):  # the table's order
                cell = sorted(planned[ds, m], key=lambda r: r["seed"])
                done = [(r["seed"], *seed_value(r["record"])) for r in cell if r["record"] is not None]
                values = " · ".join(_value_text(*d) for d in done)
                lines.append(f"| {ds} | {labels[m]} | {len(done)} of {len(cell)} | {values or '—'} |")
        if empty:
            lines += ["", f"No record yet on {', '.join(empty)}."]
        lines.append("")
    return "\n".join(lines)
