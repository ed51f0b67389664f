"""Tables II and III with the paper's number beside ours, built from the committed result tables.

``make paper``'s index step (``docirl.pipeline.write_index``) writes them from
``tables/table2-irl.csv`` / ``tables/table3-ablation.csv`` and the paper's numbers
(``docirl.experiments.report.PAPER_TABLE2`` / ``PAPER_TABLE3``), so they exist for every rendered budget
without recomputing anything. The ``*-paper`` tables stay as extras.
"""

from __future__ import annotations

import os
from typing import Optional

from docirl.data.registry import parse_dataset_name
from docirl.experiments.report import PAPER_TABLE2, PAPER_TABLE3, TABLE2_METHODS, TABLE3_ROWS

NOT_IN_PAPER = "—"
"""A cell of the paper's column where the paper has no such row or dataset."""

LEGACY_LABELS = {
    "Ours": "ours-stability", "Ours (TSR stability)": "ours-stability", "Ours (TSR literal)": "ours-literal",
    "Off. ML-IRL+DDM": "mlirl+ddm",
}
"""Labels of docirl's methods in tables rendered before the "+BC" labels (the committed cpu
reports), mapped to docirl method names."""

PAPER_TABLE2_METHODS = {"mlirl": "Off. ML-IRL", "clare": "CLARE", "ours-stability": "Ours"}
"""docirl method -> the paper's Table II column (``PAPER_TABLE2`` keys: mlirl, clare, ours)."""
_PAPER2_KEYS = {"mlirl": "mlirl", "clare": "clare", "ours-stability": "ours"}

PAPER_TABLE3_ROWS = {"Ours": "ours-stability", "Off. ML-IRL original": "mlirl", "Off. ML-IRL+DDM": "mlirl+ddm",
                     "CLARE original": "clare", "CLARE+DDM": "clare+ddm", "CLARE+DDM+TSR": "clare+ddm+tsr-stability"}
"""The paper's Table III rows -> docirl method names (TSR in docirl's stability orientation)."""

PAPER_TABLE3_LEVEL = "medium-expert"
"""The dataset level of the paper's Table III."""


def method_of(label: str) -> Optional[str]:
    """The docirl method behind a Table II column or Table III row label (current or legacy)."""
    known = {**{l: m for l, m in TABLE2_METHODS.items()}, **TABLE3_ROWS, **LEGACY_LABELS}
    return known.get(label)


def table2_side_by_side(ours):
    """Table II, one row per dataset, each method's value (ours) next to the paper's (D4RL).

    ``ours``: ``table2-irl`` (index: dataset, columns: method labels, 'mean±std (n seeds)' cells).
    A column of docirl's own (the ``mlirl+bc`` control) gets ``NOT_IN_PAPER`` beside it."""
    import pandas as pd

    rows = {}
    for ds in ours.index:
        task, level = parse_dataset_name(ds)
        row = {}
        for label in ours.columns:
            method = method_of(label)
            row[f"{label} (ours)"] = ours.loc[ds, label]
            key = _PAPER2_KEYS.get(method)
            row[f"{label} (paper, D4RL)"] = PAPER_TABLE2[(level, task)][key] if key else NOT_IN_PAPER
        rows[ds] = row
    df = pd.DataFrame(rows).T
    df.index.name = "dataset"
    return df


def table3_side_by_side(ours):
    """Table III, one row per ablation row, our value on each dataset we ran next to the paper's on
    the same task's medium-expert dataset (the paper's level), then the paper's tasks we did not run.

    ``ours``: ``table3-ablation`` (index: row labels, columns: datasets)."""
    import pandas as pd

    paper_row = {m: r for r, m in PAPER_TABLE3_ROWS.items()}
    ran_tasks = {parse_dataset_name(ds)[0] for ds in ours.columns}
    labels = list(ours.index) + [r for r, m in PAPER_TABLE3_ROWS.items()
                                 if m not in {method_of(l) for l in ours.index}]
    rows = {}
    for label in labels:
        method = method_of(label) or PAPER_TABLE3_ROWS.get(label)
        published = PAPER_TABLE3.get(paper_row.get(method, ""), {})
        row = {}
        for ds in ours.columns:
            task, _ = parse_dataset_name(ds)
            row[f"{ds} (ours)"] = ours.loc[label, ds] if label in ours.index else "not run"
            row[f"{task}-{PAPER_TABLE3_LEVEL}-v2 (paper, D4RL)"] = published.get(task, NOT_IN_PAPER)
        for task in sorted(t for t in {t for r in PAPER_TABLE3.values() for t in r} if t not in ran_tasks):
            row[f"{task}-{PAPER_TABLE3_LEVEL}-v2 (ours)"] = "not run"
            row[f"{task}-{PAPER_TABLE3_LEVEL}-v2 (paper, D4RL)"] = published.get(task, NOT_IN_PAPER)
        rows[label] = row
    df = pd.DataFrame(rows).T
    df.index.name = "ablation"
    return df


def derived_meta(source: dict, budget: str, paper_table: str) -> dict:
    """Metadata of a side-by-side table: our numbers' provenance (commit, seeds, notebook: those of
    the table it was built from, ``not recorded`` where that table did not record them)."""
    from docirl.provenance import NOT_RECORDED

    return {**{k: v for k, v in source.items() if k not in ("files", "kind", "caption")},
            "commit": source.get("commit", NOT_RECORDED), "notebook": source.get("notebook", NOT_RECORDED),
            "wall_clock_s": source.get("wall_clock_s", NOT_RECORDED),
            "command": f"python -m docirl.pipeline index --budget {budget} (from the committed tables; "
                       f"they regenerate with: {source.get('command', f'make paper BUDGET={budget}')})",
            "paper_numbers": f"{paper_table} as published (D4RL)"}


def write_side_by_side(report_root: str, budget: str) -> list[str]:
    """Write ``table2-vs-paper`` and ``table3-vs-paper`` under ``report_root/tables`` from the
    tables there; a table that was not rendered is skipped. Returns the names written."""
    import pandas as pd

    from docirl.experiments import reporting

    written = []
    specs = (("table2-irl", "table2-vs-paper", table2_side_by_side, "Table II",
              "Table II, ours (raw return, stand-in unless the data source says D4RL) beside the paper's (D4RL)"),
             ("table3-ablation", "table3-vs-paper", table3_side_by_side, "Table III",
              "Table III, ours beside the paper's (D4RL medium-expert; ours on the datasets we ran)"))
    for source, name, build, paper_table, caption in specs:
        csv = os.path.join(report_root, "tables", f"{source}.csv")
        if not os.path.exists(csv):
            continue
        ours = pd.read_csv(csv, index_col=0, dtype=str).fillna("")
        meta = reporting.read_meta(os.path.join(report_root, "tables", f"{source}.meta.json"))
        reporting.save_table(build(ours), name, report_root, derived_meta(meta, budget, paper_table),
                             caption=caption)
        written.append(name)
    return written
