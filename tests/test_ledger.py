"""The ledger's records: round trip, identity by key, integrity checks that name the file and the
field, and atomic writes."""

import json
import math
import os

import pytest

from docirl import ledger
from docirl.ledger import LedgerError
from docirl.config import get_budget

KEY = {"method": "mlirl", "budget": "cpu", "dataset": "hopper-medium-v2", "seed": 3, "lr": 1e-3}


def _write(root, key=KEY, result=None):
    path = ledger.record_path(str(root), "irl", "cpu", "hopper-medium-v2", "mlirl", 3, key)
    result = {"summary": {"final_return_mean": 123.25, "diag": float("nan")}} if result is None else result
    ledger.write_record(path, "irl", key, result, ledger.provenance(12.5, command="x"))
    return path


def test_a_record_reads_back_as_written_nan_included(tmp_path):
    path = _write(tmp_path)
    assert os.path.basename(path).startswith("seed3-") and path.endswith(".json")
    record = ledger.find(str(tmp_path), "irl", "cpu", "hopper-medium-v2", "mlirl", 3, KEY)
    assert record["key"] == KEY
    assert record["result"]["summary"]["final_return_mean"] == 123.25
    assert math.isnan(record["result"]["summary"]["diag"])
    prov = record["provenance"]
    assert prov["wall_seconds"] == 12.5 and prov["command"] == "x" and prov["machine"]["cpu"]
    assert ledger.source_note(record).startswith("ledger ")


def test_another_key_finds_nothing_and_the_ledger_can_be_off(tmp_path):
    _write(tmp_path)
    other = {**KEY, "lr": 3e-4}
    assert ledger.find(str(tmp_path), "irl", "cpu", "hopper-medium-v2", "mlirl", 3, other) is None
    assert ledger.find(None, "irl", "cpu", "hopper-medium-v2", "mlirl", 3, KEY) is None
    assert ledger.key_digest(KEY) == ledger.key_digest(dict(reversed(list(KEY.items()))))  # order-free
    assert ledger.ledger_root("") is None
    assert ledger.ledger_root(str(tmp_path)) == str(tmp_path)


def test_a_truncated_record_is_named(tmp_path):
    path = _write(tmp_path)
    with open(path) as f:
        text = f.read()
    with open(path, "w") as f:
        f.write(text[: len(text) // 2])
    with pytest.raises(LedgerError, match=os.path.basename(path) + ".*not valid JSON"):
        ledger.read_record(path)


def test_an_edited_number_fails_the_checksum(tmp_path):
    path = _write(tmp_path)
    with open(path) as f:
        text = f.read()
    assert "123.25" in text
    with open(path, "w") as f:
        f.write(text.replace("123.25", "923.25"))
    with pytest.raises(LedgerError, match="field 'sha256' does not match"):
        ledger.read_record(path)


@pytest.mark.parametrize("field", ["result", "sha256", "key"])
def test_a_missing_field_is_named(tmp_path, field):
    path = _write(tmp_path)
    with open(path) as f:
        record = json.load(f)
    del record[field]
    with open(path, "w") as f:
        json.dump(record, f)
    with pytest.raises(LedgerError, match=f"missing field.*'{field}'"):
        ledger.read_record(path)


def test_another_schema_or_kind_is_refused(tmp_path):
    path = _write(tmp_path)
    with open(path) as f:
        record = json.load(f)
    record["schema"] = 99
    record["sha256"] = ledger.body_digest(record)
    with open(path, "w") as f:
        json.dump(record, f)
    with pytest.raises(LedgerError, match="field 'schema' is 99"):
        ledger.read_record(path)
    path = _write(tmp_path)
    with pytest.raises(LedgerError, match="field 'kind'"):
        ledger.read_record(path, kind="dynamics")


def test_a_record_whose_key_was_swapped_is_refused(tmp_path):
    """A record copied over another's name (same file name, other key) is never used for it."""
    path = _write(tmp_path)
    other = _write(tmp_path / "other", key={**KEY, "lr": 0.5})
    os.replace(other, path)
    with pytest.raises(LedgerError, match="another configuration"):
        ledger.find(str(tmp_path), "irl", "cpu", "hopper-medium-v2", "mlirl", 3, KEY)


def test_a_kill_during_a_write_leaves_no_record(tmp_path, monkeypatch):
    path = ledger.record_path(str(tmp_path), "irl", "cpu", "hopper-medium-v2", "mlirl", 3, KEY)
    real = ledger._canonical
    calls = []

    def dying(obj):  # the last call (the file's text) is interrupted
        calls.append(1)
        if len(calls) == 4:
            raise KeyboardInterrupt
        return real(obj)

    monkeypatch.setattr(ledger, "_canonical", dying)
    with pytest.raises(KeyboardInterrupt):
        ledger.write_record(path, "irl", KEY, {"x": 1}, {})
    assert not os.path.exists(path)
    assert os.listdir(os.path.dirname(path)) == []  # no temporary left either


@pytest.mark.parametrize("bad", ["", "..", "a/b"])
def test_a_name_that_would_leave_the_ledger_is_refused(tmp_path, bad):
    with pytest.raises(ValueError, match="cannot name a record's folder"):
        ledger.record_path(str(tmp_path), "irl", "cpu", bad, "mlirl", 0, KEY)


def test_iter_records_verifies_each(tmp_path):
    a = _write(tmp_path)
    b = _write(tmp_path, key={**KEY, "lr": 0.1})
    assert [p for p, _ in ledger.iter_records(str(tmp_path), "cpu", "irl")] == sorted([a, b])
    with open(b, "a") as f:
        f.write("junk")
    with pytest.raises(LedgerError, match=os.path.basename(b)):
        list(ledger.iter_records(str(tmp_path)))


def test_columns_round_trip_missing_values():
    rows = [{"iteration": 1.0, "loss": 0.5}, {"iteration": 2.0, "eval_return_mean": 10.0}]
    cols = ledger.columns(rows)
    assert cols == {"iteration": [1.0, 2.0], "loss": [0.5, None], "eval_return_mean": [None, 10.0]}
    assert ledger.rows(cols) == rows
    with pytest.raises(LedgerError, match="different lengths"):
        ledger.rows({"a": [1], "b": [1, 2]})


def test_sources_phrase_counts_and_names_the_records():
    p = {"commit": "abc1234", "machine": {"cpu": "AMD EPYC"}, "date": "2026-12-20 15:55 UTC"}
    q = {**p, "commit": "def5678", "date": "2026-12-22 10:00 UTC"}
    assert ledger.sources_phrase([p, None]) == \
        "1 of 2 cells from the ledger (commit abc1234; AMD EPYC; 2026-12-20), 1 computed here"
    assert "commits abc1234, def5678" in ledger.sources_phrase([p, q]) and "2026-12-20 to 2026-12-22" in \
        ledger.sources_phrase([q, p])
    assert ledger.sources_phrase([None]) == "0 of 1 cells from the ledger, 1 computed here"


def test_a_changed_method_config_makes_its_record_stale_and_a_changed_docstring_does_not(tmp_path, monkeypatch):
    """Records are keyed on the resolved config: a changed default (here Ours' BC weight) gives another
    key, so the old record is not found; a docstring is not part of any key."""
    from docirl.paper import methods
    from docirl.paper.store import method_key

    def key():
        return method_key(methods.method_config("ours-stability", "hopper-medium-v2", get_budget("smoke")))

    _write(tmp_path, key=key())
    assert ledger.find(str(tmp_path), "irl", "cpu", "hopper-medium-v2", "mlirl", 3, key()) is not None
    monkeypatch.setattr(methods.method_config, "__doc__", "another docstring")
    assert ledger.find(str(tmp_path), "irl", "cpu", "hopper-medium-v2", "mlirl", 3, key()) is not None
    from docirl.irl import methods as irl_methods

    monkeypatch.setattr(irl_methods, "CHOICES", irl_methods.Choices(ddm_bc_weight=irl_methods.DDM_BC_WEIGHT + 0.5))
    assert ledger.find(str(tmp_path), "irl", "cpu", "hopper-medium-v2", "mlirl", 3, key()) is None
