"""Rendering from the ledger alone (``DOCIRL_COMPUTE=none``): nothing the ledger lacks is computed;
a missing measurement is refused by name, missing IRL runs are left out, a bad value is named."""

import os

import pytest

import docirl.experiments.models as models_module
import docirl.experiments.runs as runs_module
from docirl import campaign, ledger, pipeline
from docirl.config import get_budget
from docirl.experiments import model_records

KEY = {"what": "a measurement", "rows": 10}


def _find_or_compute(root, compute):
    return ledger.recorded(str(root), "measurement", "smoke", "hopper-medium-v2", "probe", 0, KEY, compute)


def test_compute_mode_defaults_to_all_and_refuses_an_unknown_value(monkeypatch):
    monkeypatch.delenv(ledger.COMPUTE_ENV, raising=False)
    assert ledger.compute_mode() == "all" and ledger.may_compute()
    monkeypatch.setenv(ledger.COMPUTE_ENV, "")
    assert ledger.compute_mode() == "all"
    monkeypatch.setenv(ledger.COMPUTE_ENV, "none")
    assert ledger.compute_mode() == "none" and not ledger.may_compute()
    monkeypatch.setenv(ledger.COMPUTE_ENV, "sometimes")
    with pytest.raises(ValueError, match=r"DOCIRL_COMPUTE='sometimes'.*\('all', 'none'\)"):
        ledger.compute_mode()
    assert "make's COMPUTE" in pipeline.argument_error("smoke")


def test_none_reads_a_record_and_refuses_to_compute_a_missing_one(tmp_path, monkeypatch):
    first, _ = _find_or_compute(tmp_path, lambda: {"value": 1.5})  # recorded while computing is allowed
    monkeypatch.setenv(ledger.COMPUTE_ENV, "none")
    again, record = _find_or_compute(tmp_path, lambda: pytest.fail("a recorded result must not be computed"))
    assert again == first == {"value": 1.5} and record is not None
    other = str(tmp_path / "empty")
    with pytest.raises(ledger.NotRecorded, match=r"measurement probe of hopper-medium-v2 seed 0.*make paper BUDGET=smoke"):
        _find_or_compute(other, lambda: pytest.fail("nothing may be computed"))
    assert not os.path.exists(other)  # and nothing written


def test_table1_book_refuses_a_missing_record_before_fitting(tmp_path, monkeypatch):
    monkeypatch.setenv(ledger.COMPUTE_ENV, "none")
    monkeypatch.setattr(models_module, "run_jobs", lambda *a, **k: pytest.fail("no model may be fitted"))
    with pytest.raises(ledger.NotRecorded, match=r"2 result\(s\).*dynamics ensemble of hopper-medium-v2 seed 0"):
        model_records.table1_book(str(tmp_path / "r"), get_budget("smoke"), ["hopper-medium-v2"], [0],
                                  ("ensemble", "ddm-plain"), ledger_path=str(tmp_path / "l"))


def test_run_experiments_leaves_out_the_runs_nothing_holds(tmp_path, monkeypatch, capsys):
    states = {("mlirl", 0): "recorded", ("mlirl", 1): "missing", ("ours-stability", 0): "complete"}
    monkeypatch.setattr(runs_module, "load_run_data", lambda *a, **k: (None, None))
    monkeypatch.setattr(runs_module, "run_state", lambda m, d, b, s, *a, **k: states[m, s])
    dispatched = []

    def fake_run_jobs(fn, jobs, *a, **k):
        dispatched.append((fn.__name__, [(j.get("method"), j.get("seed")) for j in jobs]))
        return [{"seed": j["seed"]} for j in jobs]

    monkeypatch.setattr(runs_module, "run_jobs", fake_run_jobs)
    runs = [("mlirl", "hopper-medium-v2", 0), ("mlirl", "hopper-medium-v2", 1), ("ours-stability", "hopper-medium-v2", 0)]
    monkeypatch.setenv(ledger.COMPUTE_ENV, "none")
    out = runs_module.run_experiments(runs, "smoke", str(tmp_path), workers=1, batch_seeds=False)
    assert set(out) == {runs[0], runs[2]}
    assert dispatched == [("fit_cached_dynamics", []), ("run_experiment", [("mlirl", 0), ("ours-stability", 0)])]
    assert "1 of 3 runs are not recorded and are left out (not run): mlirl hopper-medium-v2 seed1" in capsys.readouterr().out
    monkeypatch.setenv(ledger.COMPUTE_ENV, "all")  # the same grid computing: the missing run is run, its model fitted
    dispatched.clear()
    assert set(runs_module.run_experiments(runs, "smoke", str(tmp_path), workers=1, batch_seeds=False)) == set(runs)
    assert [len(jobs) for _, jobs in dispatched] == [1, 3]


def test_an_output_rendered_from_the_ledger_alone_is_left_out_of_date(tmp_path):
    out = tmp_path / "05.ipynb"
    out.write_text("{}")
    pipeline.mark_out_of_date(str(out))
    assert os.path.getmtime(out) == 0 and out.read_text() == "{}"


def test_the_campaign_refuses_to_run_when_nothing_may_be_computed(tmp_path, monkeypatch):
    monkeypatch.setenv(ledger.COMPUTE_ENV, "none")
    monkeypatch.setattr(campaign, "run_campaign", lambda *a, **k: pytest.fail("must not start"))
    with pytest.raises(SystemExit, match="DOCIRL_COMPUTE=none forbids computing"):
        campaign.main(["--budget", "smoke", "--results", str(tmp_path / "r"), "--ledger", str(tmp_path / "l")])
