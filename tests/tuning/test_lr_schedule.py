"""The learning-rate-schedule measurement (docirl.tuning.lr_schedule)."""

import pytest

from docirl.tuning.lr_schedule import SCHEDULES, measure
from docirl.config import get_budget


def test_measures_each_schedule_on_a_tuning_seed_and_refuses_a_reported_one():
    rows = measure("hopper-medium-v2", get_budget("smoke"), 100, steps=5, rows=200)
    assert [r["lr_schedule"] for r in rows] == list(SCHEDULES)
    assert all(r["steps"] == 5 and r["rmsd_sample"] > 0 and r["fit_s"] > 0 for r in rows)
    assert rows[0]["rmsd_sample"] != rows[1]["rmsd_sample"]  # the schedules trained differently
    with pytest.raises(ValueError, match="reported seeds"):
        measure("hopper-medium-v2", get_budget("smoke"), 0, steps=5, rows=200)
