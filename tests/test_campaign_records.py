"""The records-so-far section of campaign.md: per-seed values read from the ledger, in the table's order."""

import pytest

from docirl import campaign
from docirl.campaign_records import (RECORDS_HEADING, records_anchor, recorded_runs, records_section, seed_value,
                                     table_labels)
from docirl.config import get_budget


def _record(value, episodes=10, commit="abc1234", length=None):
    return {"key": {"data": {"description": "a stand-in, not D4RL data"}},
            "provenance": {"commit": commit, "date": "2026-01-02 03:04 UTC", "machine": {"cpu": "Test CPU", "cores": 2}},
            "result": {"summary": {"final_return_mean": value, "final_episodes": episodes,
                                   **({} if length is None else {"final_length_mean": length})}}}


def test_the_section_lists_each_recorded_seed_in_the_table_s_order_and_names_datasets_without_records():
    runs = [{"table": "Table II", "dataset": ds, "method": m, "seed": s, "record": None}
            for ds in ("hopper-medium-v2", "ant-medium-v2") for s in (0, 1) for m in ("clare", "bc", "mlirl")]
    for r in runs:  # hopper: BC seeds 1 and 0, CLARE seed 0; ant: nothing
        if r["dataset"] == "hopper-medium-v2" and (r["method"], r["seed"]) in (("bc", 1), ("bc", 0), ("clare", 0)):
            r["record"] = (_record({0: 900.04, 1: 950.0}[r["seed"]], length=301.6) if r["method"] == "bc"
                           else _record(12.5))
    text = records_section(runs, "cpu")
    rows = [line for line in text.splitlines() if line.startswith("| hopper")]
    labels = table_labels("Table II")
    assert rows == [f"| hopper-medium-v2 | {labels['bc']} | 2 of 2 | 0: 900.0 (10 ep., length 302) · "
                    "1: 950.0 (10 ep., length 302) |",
                    f"| hopper-medium-v2 | {labels['mlirl']} | 0 of 2 | — |",
                    f"| hopper-medium-v2 | {labels['clare']} | 1 of 2 | 0: 12.5 (10 ep.) |"]
    assert "| ant-medium-v2" not in text and "No record yet on ant-medium-v2." in text
    assert "3 of 12 planned cells recorded (commit abc1234; " in text and "a stand-in, not D4RL data" in text
    assert "Table III" not in text  # no planned cell of it in these runs
    assert "No mean over seeds" in text


def test_the_section_s_heading_is_the_one_the_front_page_links():
    text = records_section([], "cpu")
    assert text.startswith(f"## {RECORDS_HEADING}\n")
    assert records_anchor() == "recorded-so-far-tables-ii-and-iii-the-frozen-settings"


def test_a_table_without_records_says_so_and_prints_no_grid():
    runs = [{"table": "Table III", "dataset": "halfcheetah-medium-v2", "method": "mlirl+ddm", "seed": 0, "record": None}]
    text = records_section(runs, "cpu")
    assert "0 of 1 planned cells recorded." in text and "| dataset |" not in text


def test_a_record_without_its_final_evaluation_is_refused_by_name():
    with pytest.raises(KeyError, match="final_return_mean"):
        seed_value({"key_sha256": "f" * 64, "result": {"summary": {}}})
    with pytest.raises(ValueError, match="Table IV"):
        table_labels("Table IV")


def test_the_runs_are_read_with_the_key_the_plan_makes_today(tmp_path):
    """A cell computed by the campaign is found by ``recorded_runs``; the plan's other cells are not."""
    b, root, results = get_budget("smoke"), str(tmp_path / "ledger"), str(tmp_path / "results")
    campaign.run_campaign(b, results, workers=1, ledger_path=root, tables=["Table II"], names=["bc"],
                          force=True, progress=False)
    runs = recorded_runs(b, ["Table II"], results, root)
    found = [(r["dataset"], r["method"], r["seed"]) for r in runs if r["record"] is not None]
    planned_bc = [(c.dataset, c.name, c.seed) for c in campaign.plan(b) if c.table == "Table II" and c.name == "bc"]
    assert found == planned_bc and len(runs) > len(found)
    assert seed_value(next(r["record"] for r in runs if r["record"] is not None))[1] >= 1
