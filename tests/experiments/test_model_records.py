"""Dynamics models' ledger records: Table I's scores, fit history, fit time and parameter count are
recorded once and read back on a machine without the fitted models; another model config is another
record."""

import dataclasses
import os

import pytest

import docirl.experiments.models as models_module
from docirl import ledger
from docirl.config import get_budget
from docirl.paper import store
from docirl.measure.table1 import TABLE1_MODELS
from docirl.experiments import model_records

DS = "hopper-medium-v2"
MODELS = ("ensemble", "ddm-plain")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = str(tmp_path_factory.mktemp("ledger"))
    results = str(tmp_path_factory.mktemp("results"))
    book = model_records.table1_book(results, get_budget("smoke"), [DS], [0], MODELS, ledger_path=root, workers=1)
    return root, results, book


def test_every_cell_is_computed_once_and_recorded(recorded):
    root, _, book = recorded
    assert book.from_ledger() == 0 and set(book.results) == {(DS, m, 0) for m in MODELS}
    paths = [p for p, _ in ledger.iter_records(root, "smoke", "dynamics")]
    assert len(paths) == 2 and all(os.path.getsize(p) < 200_000 for p in paths)
    r = book.results[DS, "ensemble", 0]
    assert set(r) == {"table1", "fit_history", "fit_time", "parameters"}
    assert r["table1"]["rmsd_sample"] > 0 and r["fit_time"]["seconds"] > 0 and r["parameters"]["total"] > 0


def test_a_machine_without_the_models_reads_the_records(recorded, tmp_path, monkeypatch):
    root, _, book = recorded
    monkeypatch.setattr(models_module, "run_jobs", lambda fn, jobs, *a, **k: [] if not jobs else pytest.fail("fit"))
    monkeypatch.setattr(store, "load_or_train_dynamics", lambda *a, **k: pytest.fail("no model may be loaded"))
    again = model_records.table1_book(str(tmp_path), get_budget("smoke"), [DS], [0], MODELS, ledger_path=root)
    assert again.results == book.results
    assert again.from_ledger() == 2 and "2 of 2 cells from the ledger" in again.source_summary()
    frame = model_records.fit_time_frame(again, [DS], {m: TABLE1_MODELS[m] for m in MODELS})
    assert list(frame["seeds without a time"]) == [0, 0]
    curves = model_records.fit_history_curves(again, [DS], MODELS, key="heldout_pearson_delta")
    assert set(curves) <= {(DS, m) for m in MODELS} and curves
    assert list(model_records.parameter_frame(again, [DS], 0).columns) == ["ensemble"]


def test_another_model_config_or_data_is_another_record(recorded):
    _, _, book = recorded
    b = get_budget("smoke")
    key = model_records.model_key("ensemble", DS, b, 0, "fingerprint-a")
    # the same inputs, the same key: equal budgets built apart (not the same object) give one record
    assert ledger.key_digest(model_records.model_key("ensemble", DS, dataclasses.replace(b), 0, "fingerprint-a")) \
        == ledger.key_digest(key)
    longer = dataclasses.replace(b, dynamics_train_steps=b.dynamics_train_steps + 1)
    assert ledger.key_digest(model_records.model_key("ensemble", DS, longer, 0, "fingerprint-a")) != ledger.key_digest(key)
    assert ledger.key_digest(model_records.model_key("ensemble", DS, b, 0, "fingerprint-b")) != ledger.key_digest(key)
    assert ledger.key_digest(model_records.model_key("ensemble", DS, b, 1, "fingerprint-a")) != ledger.key_digest(key)


def test_a_measurement_is_computed_once(tmp_path):
    calls = []

    def compute():
        calls.append(1)
        return {"x": [1.5, float("nan")]}

    args = (str(tmp_path), "measurement", "smoke", DS, "probe", 0, {"what": "probe"})
    first, record = ledger.recorded(*args, compute)
    second, again = ledger.recorded(*args, compute)
    assert calls == [1] and first["x"][0] == second["x"][0] == 1.5 and again["sha256"] == record["sha256"]
    off, none = ledger.recorded(None, *args[1:], compute)
    assert none is None and calls == [1, 1]


def test_a_measurement_says_whether_it_was_read_or_computed(tmp_path):
    """``(result, source)``: source None when computed here, the record's provenance when read back
    (what a table's "Ledger:" note counts)."""
    b = get_budget("smoke")
    key = model_records.measurement_key("nfe-sweep", [{"model": "x"}], rows=3)
    calls = []
    first = model_records._recorded_measurement(str(tmp_path), b, DS, "nfe-sweep", 0, key,
                                                lambda: calls.append(1) or {"rmsd": 0.5})
    again = model_records._recorded_measurement(str(tmp_path), b, DS, "nfe-sweep", 0, key,
                                                lambda: pytest.fail("a recorded measurement is read, not computed"))
    assert first == ({"rmsd": 0.5}, None) and calls == [1]
    assert again[0] == {"rmsd": 0.5} and again[1]["command"] == "make paper BUDGET=smoke"
    assert ledger.sources_phrase([first[1], again[1]]).startswith("1 of 2 cells from the ledger")
