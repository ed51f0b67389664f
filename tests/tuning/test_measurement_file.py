"""Resumable measurement files (docirl.tuning.measurement_file)."""

import json
from types import SimpleNamespace

import pytest

from docirl.tuning.measurement_file import measure_missing_cases, read_measurement


def test_measures_only_missing_cases_and_writes_after_each(tmp_path):
    path = str(tmp_path / "m.json")
    result = {"settings": {}, "cases": {"a": {"value": 1}}}
    calls = []

    def measure(case):
        calls.append(case.name)
        if case.name == "c":  # the file already holds b when c is measured
            assert set(json.load(open(path))["cases"]) == {"a", "b"}
        return {"value": len(calls)}

    cases = [SimpleNamespace(name=n) for n in ("a", "b", "c")]
    out = measure_missing_cases(result, path, cases, measure, lambda e: str(e["value"]))
    assert calls == ["b", "c"] and out["cases"]["a"] == {"value": 1}
    saved = read_measurement(path, "demo", ("settings", "cases"))
    assert set(saved["cases"]) == {"a", "b", "c"}
    assert {"busy_cores_at_start", "date"} <= set(saved["cases"]["c"])


def test_read_measurement_names_the_file_and_the_missing_keys(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.json: no demo result"):
        read_measurement(str(tmp_path / "nope.json"), "demo", ("cases",))
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    with pytest.raises(ValueError, match="bad.json: not a demo result file .*expected the keys cases"):
        read_measurement(str(bad), "demo", ("cases",))
