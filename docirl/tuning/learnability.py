"""Can a budget learn a task at all? A check on a tuning seed before a task's reported seeds are run.

Before Table II spends its seeds on walker2d- and ant-medium, the strongest row is run once on a
tuning seed at the budget (``CELLS``), and the rule below, stated before those runs, decides:

``RULE``: the budget learns a task when that run's final return reaches the mean trajectory return of
the task's medium data (``docirl.experiments.report_inputs.behaviour_return``). If it does not, the
task's IRL iterations at that budget are doubled once and the check is made again (the variant
``ROUND_TWO``, run only then: ``needed``); if it still does not, Table II says the budget cannot learn
the task instead of reporting seeds of it. Both rounds run the method at the tuning protocol's starting
point (``ROUND_ONE``), so an adopted tuning choice does not make the check run again.

The campaign computes the cells (table ``Learnability``, after the tuning grid); ``learnability_table``
reads the verdicts off the ledger and says what each means for Table II (``table2_action``). A task
that learns joins Table II by a committed change (the budget's ``comparison_datasets``; with doubled
iterations, those too), as a tuned value joins the defaults: the ledger never widens a plan by itself.
"""

from __future__ import annotations

from typing import Optional

from docirl.config import Budget

CELLS: tuple[tuple[str, str, int], ...] = (
    ("walker2d-medium-v2", "ours-seeds-epistemic", 100),
    ("ant-medium-v2", "ours-seeds-epistemic", 100),
)
"""(dataset, method, tuning seed): the strongest row on hopper- and halfcheetah-medium so far (Ours
with the seed ensemble's spread as U) on the two tasks Table II has not run yet."""

RULE = ("the budget learns a task when the strongest row's final return on a tuning seed reaches the mean "
        "trajectory return of the task's medium data; otherwise its IRL iterations are doubled once and the "
        "check repeated; if it still does not, Table II states that the budget cannot learn the task")


ROUND_ONE = "irl_iterations=x1"
"""The first round's variant (``docirl.tuning.plan.CHECKS``): the method at the tuning protocol's starting
point (``docirl.tuning.plan.BASELINE``), so that adopting a tuning choice leaves the check's key as it was."""
ROUND_TWO = "irl_iterations=x2"
"""The second round's variant: the same cell with twice the iterations."""


def verdict(final_return: Optional[float], behaviour_return: float) -> str:
    """``RULE`` on one run: ``learns``, ``does not learn`` or ``not run``."""
    if final_return is None:
        return "not run"
    return "learns" if final_return >= behaviour_return else "does not learn"


def table2_action(dataset: str, first: str, second: str, budget: Budget) -> str:
    """What ``RULE`` makes of a task's two rounds' verdicts for Table II at ``budget``."""
    b = budget
    if first == "learns":
        return ("in Table II" if dataset in b.default_datasets("comparison")
                else "learns: add it to the budget's comparison_datasets (a committed change) and Table II runs it")
    if first == "not run":
        return "waiting for the check"
    if second == "learns":
        return ("learns with its iterations doubled: adopt them for this task, then add it to the budget's "
                "comparison_datasets")
    if second == "not run":
        return "round two (iterations doubled) waits to run"
    return "the budget cannot learn it: Table II states so and reports no seeds of it"


def _final_return(dataset: str, method: str, seed: int, budget: Budget, results: str, ledger_path: Optional[str],
                  second: bool) -> Optional[float]:
    """The final return of one round's run from its ledger record (None: not recorded)."""
    from docirl.tuning.plan import run_record

    record = run_record(ROUND_TWO if second else ROUND_ONE, method, dataset, seed, budget, results, ledger_path)
    return None if record is None else record["result"]["summary"]["final_return_mean"]


def needed(dataset: str, method: str, seed: int, budget: Budget, results: str = "results",
           ledger_path: Optional[str] = None, references: Optional[dict] = None) -> bool:
    """Whether ``RULE`` asks for the second round of this check: its first round is recorded and did not
    learn."""
    first = _final_return(dataset, method, seed, budget, results, ledger_path, second=False)
    return verdict(first, _target(dataset, budget, references)) == "does not learn"


def _target(dataset: str, budget: Budget, references: Optional[dict] = None) -> float:
    """``RULE``'s bar on ``dataset``: the medium data's mean return (``references[dataset]["behaviour
    data"]`` when given, else ``docirl.experiments.report_inputs.behaviour_return``)."""
    given = (references or {}).get(dataset)
    if given:
        return given["behaviour data"]
    from docirl.experiments.report_inputs import behaviour_return

    return behaviour_return(dataset, budget)


def learnability_table(budget: Budget, results: str = "results", ledger_path: Optional[str] = None,
                       references: Optional[dict] = None):
    """One row per ``CELLS`` entry: each round's final return (from its ledger record) and verdict, the
    medium data's mean return, and what ``RULE`` makes of them for Table II (``table2_action``)."""
    import pandas as pd

    b = budget
    rows = []
    for dataset, method, seed in CELLS:
        target = _target(dataset, b, references)
        first = _final_return(dataset, method, seed, b, results, ledger_path, second=False)
        v1 = verdict(first, target)
        second = (_final_return(dataset, method, seed, b, results, ledger_path, second=True)
                  if v1 == "does not learn" else None)
        v2 = verdict(second, target) if v1 == "does not learn" else "not needed"
        rows.append({"dataset": dataset, "method": method, "seed": seed,
                     "medium data's mean return": target,
                     "final return": first, "verdict": v1,
                     "final return, iterations x2": second, "verdict, iterations x2": v2,
                     "Table II": table2_action(dataset, v1, v2, b)})
    return pd.DataFrame(rows)


def learnability_section(budget: Budget, results: str = "results", ledger_path: Optional[str] = None,
                         references: Optional[dict] = None) -> str:
    """Markdown: ``RULE`` and ``learnability_table`` (the tuning page's last section)."""
    from docirl.experiments.reporting import markdown_table
    from docirl.tuning.plan import dashed

    shown = dashed(learnability_table(budget, results, ledger_path, references).set_index("dataset"))
    return "\n".join(["## Learnability: can the budget learn the tasks Table II has not run yet?", "",
                      f"**Rule** (fixed before the runs): {RULE}. Each check is one run on tuning seed "
                      f"{sorted({s for *_, s in CELLS})} (never reported).", "", markdown_table(shown), ""])
