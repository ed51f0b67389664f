"""Can a budget learn a task at all? A check on a tuning seed before a task's reported seeds are run.

Before Table II spends its seeds on walker2d- and ant-medium, the strongest row is run once on a
tuning seed at the budget (``CELLS``), and the rule below, stated before those runs, decides:

``RULE``: the budget learns a task when that run's final return reaches the mean trajectory return of
the task's medium data (the behaviour data, ``reference_returns``' ``behaviour data``). If it does
not, the task's IRL iterations at that budget are doubled once and the check is made again; if it
still does not, Table II says the budget cannot learn the task instead of reporting seeds of it.

The campaign computes the cells (table ``Learnability``, after the tuning grid); ``learnability_table``
reads the verdict off the ledger.
"""

from __future__ import annotations

from docirl.config import Budget

from typing import Optional

CELLS: tuple[tuple[str, str, int], ...] = (
    ("walker2d-medium-v2", "ours-seeds-epistemic", 100),
    ("ant-medium-v2", "ours-seeds-epistemic", 100),
)
"""(dataset, method, tuning seed): the strongest row on hopper- and halfcheetah-medium so far (Ours
with the seed ensemble's spread as U) on the two tasks Table II has not run yet."""

RULE = ("the budget learns a task when the strongest row's final return on a tuning seed reaches the mean "
        "trajectory return of the task's medium data; otherwise its IRL iterations are doubled once and the "
        "check repeated; if it still does not, Table II states that the budget cannot learn the task")


def verdict(final_return: Optional[float], behaviour_return: float) -> str:
    """``RULE`` on one run: ``learns``, ``does not learn`` or ``not run``."""
    if final_return is None:
        return "not run"
    return "learns" if final_return >= behaviour_return else "does not learn"


def learnability_table(budget: Budget, results: str = "results", ledger_path: Optional[str] = None,
                       references: Optional[dict] = None):
    """One row per ``CELLS`` entry: the run's final return (from its ledger record), the medium data's
    mean return, and the verdict by ``RULE``."""
    import pandas as pd

    from docirl.experiments.report_inputs import reference_returns
    from docirl.experiments.runs import find_run_record

    b = budget
    rows = []
    for dataset, method, seed in CELLS:
        refs = (references or {}).get(dataset) or reference_returns(dataset, b)
        record = find_run_record(method, dataset, b, seed, results, ledger_path)
        final = None if record is None else record["result"]["summary"]["final_return_mean"]
        rows.append({"dataset": dataset, "method": method, "seed": seed, "final return": final,
                     "medium data's mean return": refs["behaviour data"],
                     "verdict": verdict(final, refs["behaviour data"])})
    return pd.DataFrame(rows)
