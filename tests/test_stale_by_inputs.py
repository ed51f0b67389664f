"""Stale by inputs: a render logs every ledger record it looks up or writes; an output is stale when a
record it read changed or one it looked for in vain exists now, not because code changed."""

import json
import os

import pytest

from docirl import ledger, pipeline, provenance

KEY = {"method": "mlirl", "seed": 3}


def _path(root, key=KEY):
    return ledger.record_path(str(root), "irl", "cpu", "hopper-medium-v2", "mlirl", 3, key)


def _write(root, key=KEY, value=1.0):
    return ledger.write_record(_path(root, key), "irl", key, {"value": value}, ledger.provenance(1.0))


def test_lookups_and_writes_are_logged_last_entry_winning(tmp_path, monkeypatch):
    log = tmp_path / "render.inputs.partial.jsonl"
    monkeypatch.setenv(ledger.INPUTS_ENV, str(log))
    root = tmp_path / "ledger"
    assert ledger.find(str(root), "irl", "cpu", "hopper-medium-v2", "mlirl", 3, KEY) is None  # looked for in vain
    record = _write(root)  # then computed and written
    other = {"method": "mlirl", "seed": 4}
    ledger.find(str(root), "irl", "cpu", "hopper-medium-v2", "mlirl", 3, other)
    with open(log, "a") as f:
        f.write('{"path": "torn')  # a killed writer's last line
    entries = ledger.read_input_log(str(log))
    assert entries == {_path(root): record["sha256"], _path(root, other): None}
    monkeypatch.delenv(ledger.INPUTS_ENV)
    ledger.find(str(root), "irl", "cpu", "hopper-medium-v2", "mlirl", 3, KEY)  # not rendering: not logged
    assert ledger.read_input_log(str(log)) == entries


def _render(tmp_path, monkeypatch, root):
    """A render that read one record and looked for another in vain; returns the meta of its output."""
    log = tmp_path / "reports" / "nb.inputs.partial.jsonl"
    log.parent.mkdir(parents=True, exist_ok=True)
    monkeypatch.setenv(ledger.INPUTS_ENV, str(log))
    _write(root)
    ledger.find(str(root), "irl", "cpu", "hopper-medium-v2", "mlirl", 3, {"method": "mlirl", "seed": 4})
    monkeypatch.delenv(ledger.INPUTS_ENV)
    pipeline.write_inputs(str(log), str(tmp_path / "reports" / "nb.inputs.json"))
    assert not log.exists()
    return {"notebook": "reports/nb.ipynb", "commit": provenance.NOT_RECORDED}


def test_an_output_is_stale_when_a_record_it_read_changes_or_a_missing_one_appears(tmp_path, monkeypatch):
    root = tmp_path / "ledger"
    meta = _render(tmp_path, monkeypatch, root)
    inputs = provenance.recorded_inputs("reports/nb.ipynb", str(tmp_path))
    assert list(inputs["read"]) == [_path(root)] and inputs["missing"] == [_path(root, {"method": "mlirl", "seed": 4})]
    assert provenance.input_changes(inputs, str(tmp_path)) == {"changed": [], "new": []}
    assert provenance.up_to_date(meta, None, str(tmp_path)).startswith("yes: its 1 ledger input(s) are unchanged")
    _write(root, {"method": "mlirl", "seed": 4})  # the campaign records the missing cell
    assert provenance.up_to_date(meta, None, str(tmp_path)).startswith("stale: 0 record(s) it read changed, 1 new")
    os.remove(_path(root, {"method": "mlirl", "seed": 4}))
    _write(root, value=2.0)  # the record it read now holds another result
    assert provenance.up_to_date(meta, None, str(tmp_path)).startswith("stale: 1 record(s) it read changed, 0 new")


def test_make_rules_list_the_records_of_the_last_render(tmp_path):
    out = tmp_path / "05.ipynb"
    assert pipeline._record_prerequisites(str(out)) == ""  # never rendered with inputs: no records
    (tmp_path / "05.inputs.json").write_text(json.dumps({"read": {"ledger/cpu/irl/a.json": "x"},
                                                        "missing": ["ledger/cpu/irl/b.json"]}))
    assert pipeline._record_prerequisites(str(out)) == " $(wildcard ledger/cpu/irl/a.json ledger/cpu/irl/b.json)"


def test_a_malformed_inputs_file_is_named(tmp_path):
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / "nb.inputs.json").write_text(json.dumps({"read": {}}))
    with pytest.raises(ValueError, match=r"nb\.inputs\.json: expected the keys 'read' and 'missing'"):
        provenance.recorded_inputs("reports/nb.ipynb", str(tmp_path))
