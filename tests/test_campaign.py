"""The campaign: its plan's order, the dry run's estimates, that it records what is missing and
nothing twice, that a held lock skips a cell, and that --until starts nothing that would end late."""

import datetime as dt
import os

import pytest

from docirl import ledger
from docirl.paper.store import dynamics_dir
from docirl import campaign
from docirl.utils import directory_lock
from docirl.config import get_budget


def test_the_plan_is_seed_major_within_two_waves_and_lists_each_cell_once():
    cells = campaign.plan(get_budget("cpu"))
    keys = [(c.kind, c.dataset, c.name, c.seed, c.variant) for c in cells]
    assert len(keys) == len(set(keys))
    first_seed1 = next(i for i, c in enumerate(cells) if c.seed in (1, 101))
    assert all(c.seed in (0, 100) for c in cells[:first_seed1])  # every grid's first seed first
    assert {c.table for c in cells[:first_seed1]} == set(campaign.TABLES)
    assert all(c.seed >= 100 and c.variant for c in cells if c.table == "Tuning")
    table3 = [c for c in cells if c.table == "Table III"]
    assert table3 and all(c.name not in ("mlirl", "mlirl+bc", "clare", "ours-stability") for c in table3)
    assert sum(c.table == "Table I" for c in cells) == 4 * 6 * 3
    # two waves: every cell of the first wave's datasets before any other dataset's cell of Tables II-III
    from docirl.tuning.plan import TUNING_DATASETS

    reported = [c for c in cells if c.table in ("Table II", "Table III")]
    waves = [c.dataset in TUNING_DATASETS for c in reported]  # the first wave: the tuning's datasets
    assert any(waves) and not all(waves) and waves == sorted(waves, reverse=True)
    first = [c for c in reported if c.dataset in TUNING_DATASETS]
    assert [c.seed for c in first] == sorted(c.seed for c in first)  # seed-major within a wave
    # the further seeds of a measured-only variant wait until every choosable cell of the last tuning seed
    from docirl.tuning import plan as tuning_plan

    tuning = [c for c in cells if c.table == "Tuning"]
    def never_chosen(variant):
        f, candidate = tuning_plan.parse_variant(variant)
        return not f.selectable or candidate in f.controls

    measured_only = [i for i, c in enumerate(tuning) if c.seed > 100 and not c.variant.startswith("reference=")
                     and never_chosen(c.variant)]
    choosable = [i for i, c in enumerate(tuning) if i not in measured_only]
    assert measured_only and min(measured_only) > max(choosable)
    assert any(tuning[i].variant == "penalty_share=0" for i in measured_only)  # a control waits too


def test_estimates_come_from_the_ledgers_records_else_a_stated_guess():
    cell = campaign.Cell("Table II", "irl", "hopper-medium-v2", "mlirl", 0)
    assert campaign.estimate_seconds(cell, {}) == (campaign.GUESS_SECONDS["irl"], "guess")
    measured = {("irl", "hopper-medium-v2", "mlirl"): [100.0, 300.0, 200.0], ("irl", "ant-medium-v2", "clare"): [9.0]}
    assert campaign.estimate_seconds(cell, measured) == (200.0, "measured")
    other = campaign.Cell("Table II", "irl", "ant-medium-v2", "mlirl", 0)
    assert campaign.estimate_seconds(other, measured) == (200.0, "measured, other datasets")
    assert campaign.estimate_seconds(campaign.Cell("Table II", "irl", "x", "ours", 0), measured)[1] == "measured, other cells"
    # a cell of other iterations is scaled from the others' seconds per iteration
    measured[("irl/iteration", "hopper-medium-v2", "mlirl")] = [2.0, 3.0, 2.0]
    assert campaign.estimate_seconds(other, measured, iterations=200) == (400.0, "measured, other datasets, per iteration x 200")
    assert campaign.estimate_seconds(cell, measured, iterations=200) == (200.0, "measured")  # its own records as they are


def test_a_cells_iterations_follow_its_dataset_and_tuning_overrides():
    cpu = get_budget("cpu")
    hopper = campaign.Cell("Table II", "irl", "hopper-medium-v2", "mlirl", 0)
    walker = campaign.Cell("Table II", "irl", "walker2d-medium-v2", "mlirl", 0)
    assert campaign.cell_iterations(walker, cpu) == 2 * campaign.cell_iterations(hopper, cpu) == 200
    assert campaign.cell_iterations(campaign.Cell("Table I", "dynamics", "hopper-medium-v2", "ddm", 0), cpu) is None


def test_a_campaign_records_the_missing_cells_once_and_its_dry_run_says_so(tmp_path):
    root, results = str(tmp_path / "ledger"), str(tmp_path / "results")
    text = campaign.dry_run(get_budget("smoke"), results, root, ["Table I"])
    assert "| Table I | 6 | 0 | 6 |" in text and "guess" in text
    outcome = campaign.run_campaign(get_budget("smoke"), results, workers=2, ledger_path=root, tables=["Table I"], progress=False)
    assert len(outcome["recorded"]) == 6 and not outcome["running elsewhere"] and not outcome["not started"]
    assert len(list(ledger.iter_records(root, "smoke", "dynamics"))) == 6
    assert campaign.missing_cells(get_budget("smoke"), str(tmp_path / "elsewhere"), root, ["Table I"]) == []  # a new machine
    again = campaign.run_campaign(get_budget("smoke"), results, workers=2, ledger_path=root, tables=["Table I"], progress=False)
    assert again == {"recorded": [], "running elsewhere": [], "not started": [], "waiting for tuning": [],
                     "one run under two names": []}
    text = campaign.dry_run(get_budget("smoke"), results, root, ["Table I"])
    assert "| Table I | 6 | 6 | 0 |" in text


def test_a_cell_locked_by_another_campaign_is_skipped(tmp_path):
    root, results = str(tmp_path / "ledger"), str(tmp_path / "results")
    with directory_lock(dynamics_dir(results, "smoke", "hopper-medium-v2", "ensemble", 0), "another campaign"):
        out = campaign.compute_cell("Table I", "dynamics", "hopper-medium-v2", "ensemble", 0, "smoke", results,
                                    ledger_path=root)
    assert out == "running elsewhere"
    assert list(ledger.iter_records(root)) == [] and not os.path.exists(os.path.join(results, "smoke", "dynamics",
                                                                                     "hopper-medium-v2", "ensemble", "seed0"))


def test_until_starts_nothing_that_would_end_later(tmp_path):
    root = str(tmp_path / "ledger")
    soon = dt.datetime.now() + dt.timedelta(seconds=30)  # less than any estimate
    outcome = campaign.run_campaign(get_budget("smoke"), str(tmp_path / "r"), workers=1, until=soon, ledger_path=root,
                                    tables=["Table I"], progress=False)
    assert len(outcome["not started"]) == 6 and not outcome["recorded"]
    assert list(ledger.iter_records(root)) == []


def test_until_parses_hh_mm_as_the_next_such_moment():
    now = dt.datetime(2026, 12, 20, 17, 0)
    assert campaign.parse_until("18:30", now) == dt.datetime(2026, 12, 20, 18, 30)
    assert campaign.parse_until("16:00", now) == dt.datetime(2026, 12, 21, 16, 0)
    assert campaign.parse_until(None) is None
    with pytest.raises(ValueError, match="--until: expected HH:MM"):
        campaign.parse_until("6pm", now)


@pytest.mark.parametrize("argv, message", [(["--budget", "nope"], "unknown budget"),
                                           (["--until", "25:99"], "--until"),
                                           (["--workers", "0"], "--workers"),
                                           (["--device", "tpu"], "--device")])
def test_bad_arguments_are_refused_before_any_work(tmp_path, argv, message):
    with pytest.raises(SystemExit, match=message):
        campaign.main(argv + ["--results", str(tmp_path / "r"), "--ledger", str(tmp_path / "l")])
    assert not os.path.exists(tmp_path / "r") and not os.path.exists(tmp_path / "l")


def test_a_campaign_refuses_to_run_without_a_ledger(tmp_path):
    with pytest.raises(ValueError, match="the ledger is off"):
        campaign.run_campaign(get_budget("smoke"), str(tmp_path), ledger_path="", progress=False)


def test_reported_irl_tables_wait_for_the_tuning(tmp_path, monkeypatch):
    """Tables II and III start nothing while the tuning protocol has not frozen today's settings."""
    from docirl.tuning import plan as tuning_plan

    monkeypatch.setattr(tuning_plan, "frozen", lambda *a, **k: (False, "tuning factors without a choice yet"))
    out = campaign.run_campaign(get_budget("smoke"), str(tmp_path / "r"), workers=1, ledger_path=str(tmp_path / "l"),
                                tables=["Table II"], until=dt.datetime.now() + dt.timedelta(seconds=1), progress=False)
    from docirl.irl.methods import TABLE2_METHODS

    assert len(out["waiting for tuning"]) == len(TABLE2_METHODS) and not out["recorded"] and not out["not started"]


def test_reported_rows_that_are_one_run_under_two_names_are_held_back(tmp_path, monkeypatch):
    """A choice that makes a Table II row its own control (a BC weight of 0: ``mlirl+bc`` is ``mlirl``)
    holds back both rows' cells, naming the pair, and lets every other cell go on; the dry run says so."""
    from docirl.irl import methods
    from docirl.irl.methods import TABLE2_METHODS
    from docirl.tuning import plan as tuning_plan

    monkeypatch.setattr(tuning_plan, "frozen", lambda *a, **k: (True, ""))
    monkeypatch.setattr(campaign, "is_recorded", lambda *a, **k: False)  # an empty ledger, without loading data
    b, kw = get_budget("smoke"), dict(ledger_path=str(tmp_path / "l"), tables=["Table II"], progress=False)
    monkeypatch.setattr(methods, "CHOICES", methods.Choices(ddm_bc_weight=0.0))
    assert campaign.identical_rows(b) == [("Table II", "hopper-medium-v2", "mlirl", "mlirl+bc"),
                                          ("Table III", "hopper-medium-v2", "mlirl", "mlirl+bc")]
    out = campaign.run_campaign(b, str(tmp_path / "r"), workers=1, until=dt.datetime.now() + dt.timedelta(seconds=1),
                                **kw)
    held = out["one run under two names"]
    assert sorted(held) == sorted(f"Table II: {m} hopper-medium-v2 seed {s}" for m in ("mlirl", "mlirl+bc")
                                  for s in b.default_seeds("irl"))
    assert len(out["not started"]) == (len(TABLE2_METHODS) - 2) * len(b.default_seeds("irl")) and not out["recorded"]
    page = campaign.dry_run(b, str(tmp_path / "r"), str(tmp_path / "l"), tables=["Table II"])
    assert "holds back these rows' cells" in page and "Table II, hopper-medium-v2: mlirl = mlirl+bc" in page
    monkeypatch.setattr(methods, "CHOICES", methods.Choices())
    assert campaign.identical_rows(b) == []
    assert "holds back" not in campaign.dry_run(b, str(tmp_path / "r"), str(tmp_path / "l"), tables=["Table II"])


def test_the_estimate_of_a_begun_run_counts_only_what_is_left(tmp_path):
    import json
    import os

    from docirl import campaign
    from docirl.experiments.run_records import run_dir, write_metrics

    cell = campaign.Cell("Tuning", "irl", "hopper-medium-v2", "mlirl", 100, "reward_steps=5")
    assert campaign.done_fraction(cell, "cpu", str(tmp_path)) == 0.0  # not begun
    directory = run_dir(os.path.join(str(tmp_path), "cpu", "tuning", "reward_steps=5"), "cpu", "hopper-medium-v2",
                        "mlirl", 100)
    os.makedirs(directory)
    with open(os.path.join(directory, "config.json"), "w") as f:
        json.dump({"method_config": {"learner": {"iterations": 100}}}, f)
    write_metrics(os.path.join(directory, "metrics.csv"), [{"iteration": i, "x": 0.0} for i in range(1, 41)])
    assert campaign.done_fraction(cell, "cpu", str(tmp_path)) == 0.4
    measured = {("irl", "hopper-medium-v2", "mlirl"): [1000.0]}
    seconds, basis = campaign.remaining_seconds(cell, measured, get_budget("cpu"), str(tmp_path))
    assert seconds == 600.0 and basis == "measured; 40% done"
    dyn = campaign.Cell("Table I", "dynamics", "hopper-medium-v2", "ddm", 0)
    assert campaign.done_fraction(dyn, "cpu", str(tmp_path)) == 0.0  # a fit restarts from scratch


def test_the_learnability_check_runs_on_a_tuning_seed_before_the_tables_and_its_rule_decides():
    from docirl import campaign
    from docirl.tuning import learnability
    from docirl.tuning.choices import TUNING_SEEDS

    cells = campaign.plan(get_budget("cpu"))
    checks = [c for c in cells if c.table == "Learnability"]
    assert {(c.dataset, c.name, c.seed) for c in checks} == set(learnability.CELLS)
    assert all(c.seed in TUNING_SEEDS for c in checks)  # never a reported seed
    first_table_cell = next(i for i, c in enumerate(cells) if c.table.startswith("Table"))
    assert all(cells.index(c) < first_table_cell for c in checks)
    assert learnability.verdict(1600.0, 1540.0) == "learns"
    assert learnability.verdict(303.0, 1540.0) == "does not learn"
    assert learnability.verdict(None, 1540.0) == "not run"


def test_the_learnability_table_reads_each_check_s_record_and_applies_the_rule(monkeypatch):
    from docirl.tuning import learnability

    finals = {"walker2d-medium-v2": 1600.0, "ant-medium-v2": None}
    monkeypatch.setattr("docirl.experiments.runs.find_run_record", lambda method, dataset, *a, **k: (
        None if finals[dataset] is None else {"result": {"summary": {"final_return_mean": finals[dataset]}}}))
    refs = {ds: {"behaviour data": 1540.0} for ds in finals}
    table = learnability.learnability_table(get_budget("cpu"), references=refs).set_index("dataset")
    assert table.loc["walker2d-medium-v2", "verdict"] == "learns"
    assert table.loc["ant-medium-v2", "verdict"] == "not run"


def test_the_learnability_check_s_second_round_runs_only_after_a_first_round_that_does_not_learn(monkeypatch):
    """Round two (iterations doubled) is in the plan, but missing_cells offers it only once round one is
    recorded below the medium data's return; its run has twice the iterations."""
    from docirl import campaign
    from docirl.tuning import learnability

    b = get_budget("cpu")
    second = [c for c in campaign.plan(b) if c.table == "Learnability" and c.variant == learnability.ROUND_TWO]
    assert {(c.dataset, c.name, c.seed, c.variant) for c in second} == {
        (ds, m, s, learnability.ROUND_TWO) for ds, m, s in learnability.CELLS}
    first = next(c for c in campaign.plan(b) if c.table == "Learnability" and c.variant == learnability.ROUND_ONE)
    assert campaign.cell_iterations(second[0], b) == 2 * campaign.cell_iterations(first, b)
    finals = {}
    monkeypatch.setattr(learnability, "_final_return", lambda ds, m, s, b, r, l, second: None if second else finals.get(ds))
    monkeypatch.setattr("docirl.experiments.report_inputs.behaviour_return", lambda ds, b: 1540.0)
    monkeypatch.setattr(campaign, "is_recorded", lambda c, *a, **k: False)
    offered = lambda: {c.dataset for c in campaign.missing_cells(b, tables=["Learnability"])
                       if c.variant == learnability.ROUND_TWO}
    assert offered() == set()  # round one not run yet
    finals.update({"walker2d-medium-v2": 303.0, "ant-medium-v2": 1600.0})
    assert offered() == {"walker2d-medium-v2"}  # walker2d did not learn, ant did


def test_the_learnability_table_says_what_each_outcome_means_for_table_ii(monkeypatch):
    from dataclasses import replace

    from docirl.tuning import learnability

    b = replace(get_budget("cpu"), comparison_datasets=())  # Table II on the budget's datasets only
    act = learnability.table2_action
    assert act("walker2d-medium-v2", "learns", "not needed", b).startswith("learns: add it")
    assert act("hopper-medium-v2", "learns", "not needed", b) == "in Table II"
    assert act("walker2d-medium-v2", "learns", "not needed", get_budget("cpu")) == "in Table II"  # adopted
    assert act("walker2d-medium-v2", "not run", "not needed", b) == "waiting for the check"
    assert act("walker2d-medium-v2", "does not learn", "not run", b).startswith("round two")
    assert act("walker2d-medium-v2", "does not learn", "learns", b).startswith("learns with its iterations doubled")
    assert act("walker2d-medium-v2", "does not learn", "does not learn", b).startswith("the budget cannot learn it")
    finals = {("walker2d-medium-v2", False): 303.0, ("walker2d-medium-v2", True): 1700.0, ("ant-medium-v2", False): 2000.0}
    monkeypatch.setattr(learnability, "_final_return", lambda ds, m, s, b, r, l, second: finals.get((ds, second)))
    refs = {ds: {"behaviour data": 1540.0} for ds, _, _ in learnability.CELLS}
    table = learnability.learnability_table(b, references=refs).set_index("dataset")
    assert table.loc["walker2d-medium-v2", "verdict, iterations x2"] == "learns"
    assert table.loc["ant-medium-v2", "verdict, iterations x2"] == "not needed"
    assert table.loc["ant-medium-v2", "Table II"].startswith("learns: add it")
    assert "Rule" in learnability.learnability_section(b, references=refs)


def test_git_commit_commits_each_recorded_cell_and_refuses_a_ledger_outside_git(tmp_path, monkeypatch):
    import subprocess

    from docirl.ledger_commit import LedgerCommitError, new_records

    with pytest.raises(LedgerCommitError, match="not inside a git repository"):
        campaign.run_campaign(get_budget("smoke"), str(tmp_path / "r"), workers=1, ledger_path=str(tmp_path / "l"),
                              tables=["Table I"], progress=False, git_commit=True)
    assert list(ledger.iter_records(str(tmp_path / "l"))) == []  # refused before any cell ran
    for k in ("GIT_AUTHOR_NAME", "GIT_COMMITTER_NAME"):
        monkeypatch.setenv(k, "t")
    for k in ("GIT_AUTHOR_EMAIL", "GIT_COMMITTER_EMAIL"):
        monkeypatch.setenv(k, "t@example.org")
    repo = tmp_path / "repo"
    git = lambda *a: subprocess.run(["git", "-C", str(repo), *a], capture_output=True, text=True, check=True).stdout  # noqa: E731
    repo.mkdir()
    git("init", "-q")
    git("commit", "-q", "--allow-empty", "-m", "start")
    root = str(repo / "ledger")
    outcome = campaign.run_campaign(get_budget("smoke"), str(tmp_path / "results"), workers=1, ledger_path=root,
                                    tables=["Table I"], names=["ensemble"], progress=False, git_commit=True)
    assert outcome["recorded"] and new_records(root) == []
    subjects = git("log", "--format=%s").splitlines()
    assert subjects[-1] == "start" and len(subjects) == 1 + len(outcome["recorded"])
    assert all(s == "ledger: 1 record(s)" for s in subjects[:-1])


def test_the_estimate_adds_the_fit_of_a_model_the_run_needs_and_results_lack_once(tmp_path):
    from docirl.dynamics.base import MODEL_JSON
    from docirl.experiments.runs import dynamics_job

    b, results = get_budget("cpu"), str(tmp_path)
    measured = {("irl", "hopper-medium-v2", "ours-stability"): [1000.0],
                ("irl", "hopper-medium-v2", "mlirl+ddm-nopenalty"): [500.0],
                ("irl", "hopper-medium-v2", "ours-seeds-epistemic"): [900.0],
                ("fit", "hopper-medium-v2", "ddm"): [600.0, 620.0, 700.0],
                ("fit", "walker2d-medium-v2", "ddm-plain"): [200.0]}
    ours = campaign.Cell("Table II", "irl", "hopper-medium-v2", "ours-stability", 1)
    seconds, basis = campaign.remaining_seconds(ours, measured, b, results)
    assert seconds == 1000.0 + 620.0 and basis == "measured + ddm fit (measured)"
    seeds = campaign.Cell("Table II", "irl", "hopper-medium-v2", "ours-seeds-epistemic", 1)
    seconds, basis = campaign.remaining_seconds(seeds, measured, b, results)  # three plain DDMs, another dataset's
    assert seconds == 900.0 + 3 * 200.0 and basis == "measured + 3 x ddm-plain fit (measured, other datasets)"
    bc = campaign.Cell("Table II", "irl", "hopper-medium-v2", "bc", 1)
    assert campaign.model_fit_seconds(bc, b, measured, results) == (0.0, "")  # BC has no model
    counted: set = set()  # a model two cells share is charged to the first only
    nopenalty = campaign.Cell("Table II", "irl", "hopper-medium-v2", "mlirl+ddm-nopenalty", 1)
    assert campaign.model_fit_seconds(ours, b, measured, results, counted)[0] == 620.0
    assert campaign.model_fit_seconds(nopenalty, b, measured, results, counted) == (0.0, "")
    assert campaign.remaining_seconds(nopenalty, measured, b, results, fit=(0.0, "")) == (500.0, "measured")
    directory = dynamics_job("ours-stability", "hopper-medium-v2", b, 1, results)["directory"]
    os.makedirs(directory)
    open(os.path.join(directory, MODEL_JSON), "w").close()  # the model is on disk: nothing to fit
    assert campaign.remaining_seconds(ours, measured, b, results) == (1000.0, "measured")


def test_the_dry_run_says_how_much_of_its_total_is_fitting_models_results_lack(tmp_path, monkeypatch):
    from docirl.experiments.runs import dynamics_job

    monkeypatch.setattr(campaign, "is_recorded", lambda *a, **k: False)  # an empty ledger, without loading data
    b, results = get_budget("smoke"), str(tmp_path / "r")
    cells = campaign.missing_cells(b, results, str(tmp_path / "l"), ["Table II"])
    jobs = [dynamics_job(c.name, c.dataset, b, c.seed, results) for c in cells]
    models = {job["directory"] for job in jobs if job is not None}
    assert len(models) >= 3  # the ensemble, the DDM and the seed ensemble of each seed at least
    page = campaign.dry_run(b, results, str(tmp_path / "l"), tables=["Table II"])
    assert f"of them fitting {len(models)} dynamics models that `{results}/` lacks" in page
