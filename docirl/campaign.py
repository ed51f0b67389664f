"""The campaign: compute the ledger records a budget's plan still lacks, one job per core, resumably.

    python -m docirl.campaign --budget cpu --dry-run      # what is missing, and its cost
    python -m docirl.campaign --budget cpu --until 18:30  # compute; start nothing that ends later

The plan (``plan``) is every cell the budget's notebooks render: Table I (notebook 02: each dataset
x Table I model x seed of the budget's dynamics grid), Table II (notebook 05: each dataset x Table II
method x seed) and Table III (notebook 06: each ablation dataset x Table III row x ablation seed).
Cells run in two waves, each seed-major: first the tuning's datasets
(``docirl.tuning.plan.TUNING_DATASETS``: hopper- and halfcheetah-medium, Table III's dataset among them), seed k of every cell of every table before seed
k + 1, then the other datasets the same way. Five seeds on a dataset decide its comparisons; one or two
seeds on each of four datasets decide none, and a session can end anywhere in the plan. A cell is done when the ledger holds its record
(``docirl.ledger``); a dynamics cell records Table I's scores of its model
(``docirl.experiments.model_records``), an IRL cell its run (``docirl.experiments.run_records``).

Safe to kill at any moment: records are written atomically and last, IRL runs resume from their
checkpoints, and a second campaign on the same plan skips the cells whose run lock the first one
holds (``docirl.utils.directory_lock``), so no job runs twice. ``--until HH:MM`` (local time) starts
no job whose estimate (``remaining_seconds``: the median wall-clock of the ledger's records of the same
kind of cell, else ``GUESS_SECONDS``, plus the fit of a dynamics model the run needs and ``results/``
lacks, as on a new machine) would end after it. Jobs run in worker processes of the local
pool or as Ray tasks (``docirl.experiments.parallel``'s backends).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import statistics
import time
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass
from typing import Iterable, Optional

from tqdm.auto import tqdm

from docirl import ledger
from docirl.config import Budget, get_budget

TABLES = ("Tuning", "Learnability", "Table I", "Table II", "Table III")
REPORTED_IRL = ("Table II", "Table III")
"""Tables whose runs wait for the tuning protocol's frozen settings (``tuning_plan.frozen``)."""
GUESS_SECONDS = {"dynamics": 600.0, "irl": 2400.0}
"""Wall-clock guesses (seconds, one core) for a kind of cell of which the ledger holds no record yet:
a fit plus its scoring; one IRL run. Replaced by measured medians as soon as records exist."""


@dataclass(frozen=True)
class Cell:
    """One unit of the plan: a dynamics model's record or an IRL run's."""

    table: str
    """``Table I``, ``Table II`` or ``Table III``."""
    kind: str
    """``dynamics`` or ``irl`` (the ledger's record kind)."""
    dataset: str
    name: str
    """The Table I model (``TABLE1_MODELS``) or the method (canonical docirl name)."""
    seed: int
    variant: str = ""
    """A tuning run's ``<factor>=<candidate>`` (``docirl.tuning.plan``); empty otherwise."""

    def label(self) -> str:
        return f"{self.table}: {self.name}{f' [{self.variant}]' if self.variant else ''} {self.dataset} seed {self.seed}"


def plan(budget: Budget) -> list[Cell]:
    """Every cell of ``budget``'s tuning protocol (``docirl.tuning.plan.cells``: budgets
    whose reported seeds are not tuning seeds), its learnability check (``docirl.tuning.learnability``)
    and Tables I-III in two waves (the cells of the tuning's datasets, ``TUNING_DATASETS``, then the others'), each seed-major
    (the k-th seed of every grid before any grid's (k+1)-th), a cell shared by two tables once (the first
    table that needs it).
    One exception settles the choices first: the further seeds of a measured-only tuning variant (a
    factor that is never chosen, e.g. ``clare_critic=published``, or a factor's control candidate, e.g.
    ``penalty_share=0``) come after every other cell of the last tuning seed, since no choice waits for
    them."""
    from docirl.measure.table1 import TABLE1_MODELS
    from docirl.tuning import plan as tuning_plan
    from docirl.tuning.choices import TUNING_SEEDS, check_tuning_seeds
    from docirl.irl.methods import TABLE2_METHODS, TABLE3_ROWS, canonical_method

    b = budget
    tuning: list = []
    try:
        check_tuning_seeds(TUNING_SEEDS, b)
        last = len(TUNING_SEEDS) - 1
        for v, method, ds, seed in tuning_plan.cells(budget=b):
            k, cell = TUNING_SEEDS.index(seed), Cell("Tuning", "irl", ds, method, seed, v)
            f, candidate = tuning_plan.parse_variant(v)
            later = k > 0 and (not f.selectable or candidate in f.controls) and not v.startswith("reference=")
            tuning.append(((0, last, 0, 1, k) if later else (0, k, 0, 0, 0), cell))
        from docirl.tuning.learnability import CELLS as LEARNABILITY, ROUND_ONE, ROUND_TWO

        tuning += [((0, TUNING_SEEDS.index(seed), 1, 0, 0), Cell("Learnability", "irl", ds, canonical_method(method), seed, v))
                   for ds, method, seed in LEARNABILITY for v in (ROUND_ONE, ROUND_TWO)]
    except ValueError:  # a budget that reports the tuning seeds has no tuning grid (nor a learnability check)
        pass
    grids = [("Table I", "dynamics", b.default_datasets("dynamics"), list(TABLE1_MODELS), b.default_seeds("dynamics")),
             ("Table II", "irl", b.default_datasets("comparison"), [canonical_method(m) for m in TABLE2_METHODS.values()],
              b.default_seeds("irl")),
             ("Table III", "irl", b.default_datasets("ablation"), [canonical_method(m) for m in TABLE3_ROWS.values()],
              b.default_seeds("ablation"))]
    cells, seen = [], set()
    for table, kind, datasets, names, seeds in grids:
        for rank, seed in enumerate(seeds):
            for ds in datasets:
                for name in names:
                    if (kind, ds, name, seed) not in seen:
                        seen.add((kind, ds, name, seed))
                        wave = 0 if ds in tuning_plan.TUNING_DATASETS else 1
                        cells.append(((wave, rank, TABLES.index(table), 0, 0), Cell(table, kind, ds, name, int(seed))))
    return [c for _, c in sorted(tuning + cells, key=lambda t: t[0])]


def identical_rows(budget: Budget) -> list[tuple[str, str, str, str]]:
    """Every pair of Table II or III methods that are one run under two names on one of the table's
    datasets with the adopted choices (``docirl.paper.methods.identical_methods``), as
    ``(table, dataset, a, b)``: a choice that turns a row into its own control (ρ = 0, a BC weight of 0)
    would spend the campaign on one configuration twice."""
    from docirl.irl.methods import TABLE2_METHODS, TABLE3_ROWS
    from docirl.paper.methods import identical_methods

    b, out = budget, []
    for table, names, which in (("Table II", TABLE2_METHODS.values(), "comparison"),
                                ("Table III", TABLE3_ROWS.values(), "ablation")):
        for ds in b.default_datasets(which):
            out += [(table, ds, x, y) for x, y in identical_methods(list(names), ds, b)]
    return out


def describe_identical(pairs: Iterable[tuple[str, str, str, str]]) -> str:
    """``identical_rows``' pairs as ``"<table>, <dataset>: <a> = <b>"``, joined by ``"; "``."""
    return "; ".join(f"{table}, {ds}: {x} = {y}" for table, ds, x, y in pairs)


def is_recorded(cell: Cell, budget: Budget, results: str = "results", ledger_path: Optional[str] = None) -> bool:
    """Whether the ledger holds ``cell``'s record with today's configuration (loads the cell's data:
    the key holds its fingerprint)."""
    from docirl.paper.data import load_dataset
    from docirl.experiments.model_records import model_key

    b, root = budget, ledger.ledger_root(ledger_path)
    if root is None:
        return False
    if cell.kind == "dynamics":
        key = model_key(cell.name, cell.dataset, b, cell.seed, load_dataset(cell.dataset, b, seed=0).fingerprint())
        return ledger.find(root, "dynamics", b.name, cell.dataset, cell.name, cell.seed, key) is not None
    if cell.variant:
        from docirl.tuning.plan import run_record

        return run_record(cell.variant, cell.name, cell.dataset, cell.seed, b, results, root) is not None
    from docirl.experiments.runs import run_state

    return run_state(cell.name, cell.dataset, b, cell.seed, results, ledger=root) == "recorded"


def measured_seconds(root: Optional[str], budget: str) -> dict[tuple[str, str, str], list[float]]:
    """``{(kind, dataset, name): [wall-clock seconds of each record]}`` from the ledger (a dynamics
    record's fit plus its scoring; an IRL record's run), for each IRL record its seconds per
    iteration under ``("irl/iteration", dataset, name)`` and for each dynamics record its fit alone
    under ``("fit", dataset, model)`` (``model_fit_seconds``)."""
    out: dict = {}
    for _, record in ledger.iter_records(root, budget):
        key, prov = record["key"], record["provenance"]
        if record["kind"] == "dynamics":
            fit = (record["result"].get("fit_time") or {}).get("seconds") or 0.0
            out.setdefault(("dynamics", key["dataset"], key["model"]), []).append(fit + (prov.get("wall_seconds") or 0.0))
            if fit:
                out.setdefault(("fit", key["dataset"], key["model"]), []).append(fit)
        elif record["kind"] == "irl" and prov.get("wall_seconds"):
            out.setdefault(("irl", key["dataset"], key["method"]), []).append(prov["wall_seconds"])
            iterations = (record["result"].get("summary") or {}).get("iterations")
            if iterations:
                out.setdefault(("irl/iteration", key["dataset"], key["method"]), []).append(
                    prov["wall_seconds"] / iterations)
    return out


def estimate_seconds(cell: Cell, measured: dict, iterations: Optional[int] = None) -> tuple[float, str]:
    """``(seconds, basis)``: the median of the ledger's records of the same (kind, dataset, name),
    else of the same (kind, name), else of the same kind, else ``GUESS_SECONDS``. An IRL cell matched
    only on other cells, with its ``iterations`` given (``cell_iterations``), is the median seconds
    per iteration of those records times its own iterations (walker2d runs twice hopper's)."""
    for match, basis in ((lambda k: k == (cell.kind, cell.dataset, cell.name), "measured"),
                         (lambda k: k[0] == cell.kind and k[2] == cell.name, "measured, other datasets"),
                         (lambda k: k[0] == cell.kind, "measured, other cells")):
        if iterations and cell.kind == "irl" and basis != "measured":
            per = [v for k, vs in measured.items() if k[0] == "irl/iteration" and match(("irl",) + tuple(k[1:]))
                   for v in vs]
            if per:
                return float(statistics.median(per)) * iterations, f"{basis}, per iteration x {iterations}"
        values = [v for k, vs in measured.items() if match(k) for v in vs]
        if values:
            return float(statistics.median(values)), basis
    return GUESS_SECONDS[cell.kind], "guess"


def cell_iterations(cell: Cell, budget: Budget) -> Optional[int]:
    """The IRL iterations of ``cell``'s run at ``budget`` (its tuning overrides applied); None for a
    dynamics cell."""
    if cell.kind != "irl":
        return None
    from docirl.paper.methods import method_config

    iterations = method_config(cell.name, cell.dataset, budget).learner.iterations
    if cell.variant:
        from docirl.tuning.plan import run_overrides

        iterations = (run_overrides(cell.variant, cell.dataset, budget) or {}).get("iterations", iterations)
    return int(iterations)


def done_fraction(cell: Cell, budget: str, results: str = "results") -> float:
    """The share of an IRL cell's iterations its run directory already holds (``metrics.csv`` rows up
    to the last checkpointed iteration, over the ``iterations`` of its ``config.json``): what a
    resumed run no longer has to compute. 0 for a dynamics cell (a fit restarts) or a run not begun."""
    import json

    from docirl.experiments.run_records import read_metrics, run_dir

    if cell.kind != "irl":
        return 0.0
    from docirl.tuning.plan import tuning_dir

    root = tuning_dir(results, budget, cell.variant) if cell.variant else results
    directory = run_dir(root, budget, cell.dataset, cell.name, cell.seed)
    try:
        with open(os.path.join(directory, "config.json")) as f:
            total = int(json.load(f)["method_config"]["learner"]["iterations"])
        rows = read_metrics(os.path.join(directory, "metrics.csv"))
    except (OSError, ValueError, KeyError, TypeError):
        return 0.0
    done = max((int(r.get("iteration", 0)) for r in rows), default=0)
    return min(1.0, max(0.0, done / total)) if total > 0 else 0.0


def _fit_basis(kind: str, overrides: dict, budget: Budget) -> Optional[tuple[str, int]]:
    """(Table I cache name, how many of its fits) whose fit time stands for fitting an IRL run's model
    of ``kind`` with ``overrides``: the Table I row of the same kind and overrides once, and a seed
    ensemble (``ddm_seeds``) as its ``members`` plain DDMs. None when no Table I row matches."""
    from docirl.measure.table1 import TABLE1_MODELS

    if kind == "ddm_seeds":
        from docirl.paper.model_configs import ddm_seeds_config_for

        return "ddm-plain", ddm_seeds_config_for(budget, **overrides).members
    for name, model in TABLE1_MODELS.items():
        if model.kind == kind and model.overrides == overrides:
            return name, 1
    return None


def model_fit_seconds(cell: Cell, budget: Budget, measured: dict, results: str = "results",
                      counted: Optional[set] = None) -> tuple[float, str]:
    """``(seconds, basis)`` of fitting the dynamics model a Table II / III cell's run loads when
    ``results`` does not hold it yet (no ``model.json`` in its ``dynamics_dir``; an IRL record's
    wall-clock excludes that fit, ``run_records.write_record``): the median fit time of the ledger's
    Table I records of that model on the cell's dataset, else on any dataset, else
    ``GUESS_SECONDS["dynamics"]``. 0 for a dynamics or tuning cell, a run without a model, or a model
    on disk. ``counted``: model directories already charged to an earlier cell (a set this call
    extends), so a model several cells share is counted once."""
    if cell.kind != "irl" or cell.variant:
        return 0.0, ""
    from docirl.dynamics.base import MODEL_JSON
    from docirl.experiments.runs import dynamics_job

    job = dynamics_job(cell.name, cell.dataset, budget, cell.seed, results)
    if job is None or os.path.exists(os.path.join(job["directory"], MODEL_JSON)):
        return 0.0, ""
    if counted is not None:
        if job["directory"] in counted:
            return 0.0, ""
        counted.add(job["directory"])
    basis = _fit_basis(job["kind"], job["overrides"], budget)
    if basis is None:
        return GUESS_SECONDS["dynamics"], f"+ {job['kind']} fit (guess)"
    name, times = basis
    for values, how in ((measured.get(("fit", cell.dataset, name), []), "measured"),
                        ([v for k, vs in measured.items() if k[0] == "fit" and k[2] == name for v in vs],
                         "measured, other datasets")):
        if values:
            fits = f"{times} x {name}" if times > 1 else name
            return float(statistics.median(values)) * times, f"+ {fits} fit ({how})"
    return GUESS_SECONDS["dynamics"] * times, f"+ {name} fit (guess)"


def remaining_seconds(cell: Cell, measured: dict, budget: Budget, results: str = "results",
                      iterations: Optional[int] = None, fit: Optional[tuple[float, str]] = None) -> tuple[float, str]:
    """``estimate_seconds`` (with the cell's ``iterations``) scaled by the share of the cell still to
    compute (``done_fraction``), plus the fit of a model the run needs and ``results`` lacks
    (``fit``: that ``model_fit_seconds`` answer when the caller has it already, else computed here).
    ``budget``: the resolved ``Budget`` (its name is resolved at the entry points)."""
    seconds, basis = estimate_seconds(cell, measured, iterations)
    done = done_fraction(cell, budget.name, results)
    if done > 0:
        seconds, basis = seconds * (1.0 - done), f"{basis}; {done:.0%} done"
    fit_seconds, fit_basis = fit if fit is not None else model_fit_seconds(cell, budget, measured, results)
    return (seconds + fit_seconds, f"{basis} {fit_basis}") if fit_seconds else (seconds, basis)


def missing_cells(budget: Budget, results: str = "results", ledger_path: Optional[str] = None,
                  tables: Iterable[str] = TABLES, names: Optional[Iterable[str]] = None) -> list[Cell]:
    """The cells of ``plan(budget)`` (of ``tables``; of the methods or models ``names``, all when None)
    whose record the ledger lacks and that are needed now (``is_needed``), in plan order."""
    tables, names = list(tables), None if names is None else set(names)
    return [c for c in plan(budget) if c.table in tables and (names is None or c.name in names)
            and not is_recorded(c, budget, results, ledger_path) and is_needed(c, budget, results, ledger_path)]


def is_conditional(cell: Cell) -> bool:
    """Whether ``cell`` runs only when the ledger asks for it: a learnability check's second round."""
    from docirl.tuning.learnability import ROUND_TWO

    return cell.table == "Learnability" and cell.variant == ROUND_TWO


def is_needed(cell: Cell, budget: Budget, results: str = "results", ledger_path: Optional[str] = None) -> bool:
    """False only for a conditional cell (``is_conditional``) while the first round of its check has not
    shown that the task is not learnt (``docirl.tuning.learnability.needed``); every other cell is needed."""
    if not is_conditional(cell):
        return True
    from docirl.tuning.learnability import needed

    return needed(cell.dataset, cell.name, cell.seed, budget, results, ledger.ledger_root(ledger_path))


def dry_run(budget: Budget, results: str = "results", ledger_path: Optional[str] = None,
            tables: Iterable[str] = TABLES, workers: int = 1, names: Optional[Iterable[str]] = None) -> str:
    """The missing cells of the plan with their estimates, per table, and the totals (Markdown)."""
    b = budget
    root = ledger.ledger_root(ledger_path)
    measured = measured_seconds(root, b.name)
    cells = plan(b)
    tables = list(tables)
    missing = missing_cells(b, results, ledger_path, tables, names)
    cells = [c for c in cells if names is None or c.name in set(names)]
    counted: set = set()  # a model several missing cells load is fit (and counted) once
    fits = {c: model_fit_seconds(c, b, measured, results, counted) for c in missing}
    estimates = {c: remaining_seconds(c, measured, b, results, cell_iterations(c, b), fits[c]) for c in missing}
    conditional = [c for c in cells if c.table in tables and is_conditional(c) and c not in missing
                   and not is_recorded(c, b, results, ledger_path)]
    cells = [c for c in cells if c not in conditional]
    lines = [f"# Campaign plan, budget `{b.name}` (ledger: {ledger.display(root) if root else 'off'})", "",
             "| table | cells | recorded | missing | estimated core-hours |", "|---|---|---|---|---|"]
    total = 0.0
    for table in tables:
        in_table = [c for c in cells if c.table == table]
        todo = [c for c in missing if c.table == table]
        hours = sum(estimates[c][0] for c in todo) / 3600
        total += hours
        lines.append(f"| {table} | {len(in_table)} | {len(in_table) - len(todo)} | {len(todo)} | {hours:.1f} |")
    fit_hours = sum(seconds for seconds, _ in fits.values()) / 3600
    lines += ["", f"Missing: {len(missing)} cells, about {total:.1f} core-hours "
                  f"({total / max(1, workers):.1f} h on {workers} worker(s))"
                  + (f", {fit_hours:.1f} of them fitting {len(counted)} dynamics models that `{results}/` "
                     "lacks (a new machine fits them again; an IRL record's time excludes the fit)" if fit_hours
                     else "") + "."]
    if conditional:
        lines.append(f"Not counted: {len(conditional)} second round(s) of the learnability check (iterations "
                     "doubled), run only for a task whose first round does not learn (`docirl.tuning.learnability`).")
    if any(c.table == "Tuning" for c in cells) and any(c.table in REPORTED_IRL for c in missing):
        from docirl.tuning.plan import frozen

        ok, why = frozen(b, results, root)
        lines.append("Tables II and III: the tuning has frozen today's settings." if ok else
                     f"Tables II and III wait for the tuning ({why}); `--force` runs them with today's settings.")
    same = identical_rows(b) if any(c.table in REPORTED_IRL for c in missing) else []
    if same:
        lines.append("**The campaign holds back these rows' cells**: with the adopted choices they are one run "
                     "under two names (" + describe_identical(same) + "); drop the redundant row or change the choice.")
    lines += ["",
              "| # | cell | estimate (min) | basis |", "|---|---|---|---|"]
    for i, c in enumerate(missing, 1):
        sec, basis = estimates[c]
        lines.append(f"| {i} | {c.label()} | {sec / 60:.0f} | {basis} |")
    return "\n".join(lines)


def compute_cell(table: str, kind: str, dataset: str, name: str, seed: int, budget: "str | Budget", results: str,
                 device: str = "cpu", ledger_path: Optional[str] = None, variant: str = "") -> str:
    """Compute one cell's record (the job a worker runs, an entry point: ``budget`` the ``Budget`` the job
    carries, or a name, resolved here): ``"recorded"``, or ``"running elsewhere"`` when another process
    holds the cell's lock."""
    from docirl.utils import AlreadyRunningError, directory_lock

    b = get_budget(budget)
    root = ledger.ledger_root(ledger_path)
    if root is None:
        raise ValueError("campaign: the ledger is off (DOCIRL_LEDGER is empty): a campaign only fills a ledger")
    try:
        if kind == "dynamics":
            from docirl.paper.store import dynamics_dir
            from docirl.experiments.model_records import table1_book

            with directory_lock(dynamics_dir(results, b.name, dataset, name, seed), "dynamics record"):
                table1_book(results, b, [dataset], [seed], [name], device, root, workers=1)
        elif variant:
            from docirl.tuning import plan as tuning_plan
            from docirl.experiments.runs import run_experiment

            run_experiment(name, dataset, b, seed, tuning_plan.tuning_root(results, b.name, variant), device=device,
                           progress=False, replace_stale=True, ledger=root,
                           overrides=tuning_plan.run_overrides(variant, dataset, b))
        else:
            from docirl.experiments.runs import run_experiment

            run_experiment(name, dataset, b, seed, results, device=device, progress=False, replace_stale=True,
                           ledger=root)
    except AlreadyRunningError:
        return "running elsewhere"
    return "recorded"


def _job(cell: Cell, budget: Budget, results: str, device: str, root: str) -> dict:
    return dict(table=cell.table, kind=cell.kind, dataset=cell.dataset, name=cell.name, seed=cell.seed, budget=budget,
                results=results, device=device, ledger_path=root, variant=cell.variant)


def _commit_records(root: str, on_branch: str) -> None:
    """Commit the ledger's new records; a failed commit is reported, not raised: the record is written
    and the cells still running must not be lost for it."""
    from docirl.ledger_commit import commit_new_records

    try:
        commit, bad = commit_new_records(root, on_branch=on_branch)
    except Exception as exc:  # noqa: BLE001 - whatever went wrong, the cells still running go on
        print(f"campaign --git-commit: {type(exc).__name__}: {exc}; the record stays on disk, uncommitted")
        return
    for line in bad:
        print(f"campaign --git-commit: left out a record that does not read back: {line}")
    if commit:
        print(f"campaign --git-commit: ledger records committed as {commit}")


def run_campaign(budget: Budget, results: str = "results", device: str = "cpu", workers: Optional[int] = None,
                 until: Optional[_dt.datetime] = None, ledger_path: Optional[str] = None,
                 tables: Iterable[str] = TABLES, backend: Optional[str] = None, progress: bool = True,
                 force: bool = False, names: Optional[Iterable[str]] = None,
                 git_commit: bool = False) -> dict[str, list[str]]:
    """Compute the missing cells (``missing_cells``) in plan order, ``workers`` at a time (default: one
    per core), starting none whose estimate would end after ``until``. Tables II and III wait until
    the tuning protocol has frozen today's settings (``tuning_plan.frozen``; ``force`` runs them
    anyway). The cells of two Table II / III rows that the adopted choices make one run under two names
    (``identical_rows``) are held back, every other cell runs. ``git_commit``: commit the ledger's new
    records to git after each recorded cell (``docirl.ledger_commit``). Returns the cells by outcome
    (``recorded``, ``running elsewhere``, ``not started`` for lack of time, ``waiting for tuning``,
    ``one run under two names``)."""
    from docirl.experiments.parallel import _call, default_workers, resolve_backend, worker_pool

    b = budget
    root = ledger.ledger_root(ledger_path)
    if root is None:
        raise ValueError("campaign: the ledger is off (DOCIRL_LEDGER is empty): a campaign only fills a ledger")
    on_branch = None
    if git_commit:
        from docirl.ledger_commit import branch

        on_branch = branch(root)  # refuse at once, not after a cell, a ledger outside git or a detached HEAD
    measured = measured_seconds(root, b.name)
    todo = missing_cells(b, results, root, tables, names)
    outcome: dict[str, list[str]] = {"recorded": [], "running elsewhere": [], "not started": [],
                                     "waiting for tuning": [], "one run under two names": []}
    if not force and any(c.table in REPORTED_IRL for c in todo):
        from docirl.tuning.plan import frozen

        ok, why = (True, "") if not any(c.table == "Tuning" for c in plan(b)) else frozen(b, results, root)
        if not ok:
            outcome["waiting for tuning"] = [c.label() for c in todo if c.table in REPORTED_IRL]
            todo = [c for c in todo if c.table not in REPORTED_IRL]
            print(f"campaign: Tables II and III wait ({why}); --force runs them with today's settings")
    same = identical_rows(b) if any(c.table in REPORTED_IRL for c in todo) else []
    if same:  # hold back both rows of each pair (a cell shared by two tables is listed under the first)
        pair_cells = {(ds, n) for _, ds, x, y in same for n in (x, y)}
        held = [c for c in todo if c.table in REPORTED_IRL and (c.dataset, c.name) in pair_cells]
        if held:
            outcome["one run under two names"] = [c.label() for c in held]
            todo = [c for c in todo if c not in held]
            print("campaign: with the adopted choices (docirl.irl.methods.CHOICES) these rows are one run under two "
                  f"names, so their {len(held)} cells wait until the redundant row leaves its table or the choice "
                  f"changes: {describe_identical(same)}")
    workers = default_workers(device, len(todo) or 1) if workers is None else int(workers)

    def fits(cell: Cell) -> bool:
        end = time.time() + remaining_seconds(cell, measured, b, results, cell_iterations(cell, b))[0]
        return until is None or end <= until.timestamp()

    bar = tqdm(total=len(todo), desc=f"campaign {b.name}", disable=not progress)
    if resolve_backend(backend) == "ray":  # waves of ``workers`` cells: --until is checked per wave
        from docirl.experiments.parallel_ray import run_jobs_ray

        queue = list(todo)
        while queue:
            wave = [c for c in queue[:workers] if fits(c)]
            if not wave:
                break
            queue = queue[workers:]
            for c, out in zip(wave, run_jobs_ray(compute_cell, [_job(c, b, results, device, root) for c in wave],
                                                 threads=1, desc="campaign", progress=False, label=str,
                                                 results_dir=results)):
                outcome[out].append(c.label())
                if git_commit and out == "recorded":
                    _commit_records(root, on_branch)
                bar.update(1)
        outcome["not started"] += [c.label() for c in todo if c.label() not in outcome["recorded"]
                                    and c.label() not in outcome["running elsewhere"]]
        bar.close()
        return outcome
    queue, running = list(todo), {}
    with worker_pool(max(1, workers)) as pool:
        while queue or running:
            while queue and len(running) < workers:
                cell = queue.pop(0)
                if not fits(cell):
                    outcome["not started"].append(cell.label())
                    bar.update(1)
                    continue
                running[pool.submit(_call, compute_cell, _job(cell, b, results, device, root), 1)] = cell
            if not running:
                break
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                cell = running.pop(fut)
                try:
                    out = fut.result()
                except Exception as exc:
                    for other in running:
                        other.cancel()
                    raise RuntimeError(f"campaign: {cell.label()} failed: {exc}") from exc
                outcome[out].append(cell.label())
                if git_commit and out == "recorded":
                    _commit_records(root, on_branch)
                bar.update(1)
                bar.set_postfix(recorded=len(outcome["recorded"]))
    bar.close()
    return outcome


def parse_until(text: Optional[str], now: Optional[_dt.datetime] = None) -> Optional[_dt.datetime]:
    """``HH:MM`` (local time) as the next such moment after ``now``; None for None."""
    if text is None:
        return None
    try:
        hour, minute = (int(x) for x in text.split(":"))
        now = now or _dt.datetime.now()
        moment = now.replace(hour=hour, minute=minute, second=0, microsecond=0)
    except (ValueError, TypeError):
        raise ValueError(f"campaign --until: expected HH:MM (e.g. 18:30), got {text!r}") from None
    return moment if moment > now else moment + _dt.timedelta(days=1)


def main(argv: Optional[list[str]] = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--budget", default="cpu")
    p.add_argument("--results", default="results", help="results root (weights, caches)")
    p.add_argument("--ledger", default=None, help="the ledger's root (default $DOCIRL_LEDGER, else <repo>/ledger)")
    p.add_argument("--tables", nargs="+", default=list(TABLES), choices=TABLES, metavar="TABLE",
                   help=f"restrict to these tables ({', '.join(TABLES)})")
    p.add_argument("--names", nargs="+", default=None, metavar="NAME",
                   help="restrict to these methods or Table I models (e.g. mlirl ddm)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--workers", type=int, default=None, help="jobs at once (default: one per core)")
    p.add_argument("--until", default=None, help="HH:MM: start no job that would end later")
    p.add_argument("--dry-run", action="store_true", help="list the missing cells and their estimated cost")
    p.add_argument("--force", action="store_true", help="run Tables II and III before the tuning has frozen the settings")
    p.add_argument("--git-commit", action="store_true",
                   help="commit each new ledger record to git as it lands (docirl.ledger_commit)")
    a = p.parse_args(argv)
    try:
        b = get_budget(a.budget)
        until = parse_until(a.until)
        if a.workers is not None and a.workers < 1:
            raise ValueError(f"campaign --workers: expected >= 1, got {a.workers}")
        from docirl.experiments.arguments import device_error

        if device_error(a.device):
            raise ValueError(f"campaign {device_error(a.device)}")
        known = sorted({c.name for c in plan(b)})
        unknown = sorted(set(a.names or ()) - set(known))
        if unknown:
            raise ValueError(f"campaign --names: {unknown} name no cell of the plan; expected some of {known}")
    except (KeyError, ValueError) as exc:
        raise SystemExit(f"docirl.campaign: {exc}") from None
    if a.dry_run:
        from docirl.experiments.parallel import default_workers

        print(dry_run(b, a.results, a.ledger, a.tables, a.workers or default_workers(a.device), a.names))
        return
    from docirl.ledger import COMPUTE_ENV, may_compute
    from docirl.ledger_commit import LedgerCommitError

    try:
        allowed = may_compute()
    except ValueError as exc:
        raise SystemExit(f"docirl.campaign: {exc}") from None
    if not allowed:
        raise SystemExit(f"docirl.campaign: ${COMPUTE_ENV}=none forbids computing, and computing the ledger's "
                         "missing records is all the campaign does; unset it (or use --dry-run)")
    try:
        outcome = run_campaign(b, a.results, a.device, a.workers, until, a.ledger, a.tables, force=a.force,
                               names=a.names, git_commit=a.git_commit)
    except LedgerCommitError as exc:
        raise SystemExit(f"docirl.campaign --git-commit: {exc}") from None
    for what, cells in outcome.items():
        print(f"{what}: {len(cells)}" + "".join(f"\n  {c}" for c in cells))


if __name__ == "__main__":
    main()
