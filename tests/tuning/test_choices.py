"""Tuning runs never use a reported seed, and the tuning table says what each variant did."""

import json
import os
from dataclasses import replace

import pandas as pd
import pytest

from docirl.config import get_budget
from docirl.paper.methods import method_config
from docirl.tuning.choices import (TUNED_VALUES, TUNING_SEEDS, TunedValue, check_tuning_seeds, penalty_variant,
                                       run_penalty_tuning, tuning_record)


def test_tuning_seeds_are_disjoint_from_every_budgets_reported_seeds():
    for name in ("smoke", "cpu", "paper"):
        b = get_budget(name)
        assert not set(TUNING_SEEDS) & (set(b.seeds) | set(b.ablation_seeds))
        assert check_tuning_seeds(TUNING_SEEDS, b) == TUNING_SEEDS
    with pytest.raises(ValueError, match=r"\[0\].*reported seeds of budget 'cpu'"):
        check_tuning_seeds([100, 0], get_budget("cpu"))


def test_penalty_variants_change_only_what_they_say():
    base = method_config("ours", "hopper-medium-v2", get_budget("cpu")).learner.penalty
    before = penalty_variant("before", base)
    assert (before.coef, before.tsr_coef, before.z_scale, before.reward_floor) == (1.0, 1.0, "none", None)
    assert penalty_variant("before+floor", base).reward_floor == 0.0
    assert penalty_variant("rule", base) == base
    plain = method_config("mlirl+ddm", "hopper-medium-v2", get_budget("cpu")).learner.penalty
    assert penalty_variant("before", plain).tsr_coef == 0.0  # no TSR stays no TSR
    tripled = penalty_variant("rule-rho0.3", base)  # ρ 0.1 -> 0.3 scales δ and η, nothing else
    assert (tripled.coef, tripled.tsr_coef) == pytest.approx((3 * base.coef, 3 * base.tsr_coef))
    assert replace(tripled, coef=base.coef, tsr_coef=base.tsr_coef) == base
    off = penalty_variant("rule-rho0", base)
    assert (off.coef, off.tsr_coef, off.reward_floor) == (0.0, 0.0, base.reward_floor)
    with pytest.raises(KeyError, match="unknown penalty variant 'bogus'"):
        penalty_variant("bogus", base)


def test_run_penalty_tuning_writes_one_row_per_variant_and_seed(tmp_path, monkeypatch):
    monkeypatch.setenv("DOCIRL_DATA", str(tmp_path / "data"))
    table = run_penalty_tuning("ours", "hopper-medium-v2", get_budget("smoke"), [100], ("before", "rule"),
                               out_dir=str(tmp_path / "results"), progress=False, iterations=1,
                               report_dir=str(tmp_path / "reports"))
    assert list(table["variant"]) == ["before", "rule"] and set(table["seed"]) == {100}
    # published with its provenance: tuning seed, stand-in data (never called D4RL), the command
    meta = json.loads((tmp_path / "reports" / "tables" / "tuning-penalty-ours-hopper-medium-v2.meta.json").read_text())
    assert meta["seeds"] == [100] and meta["budget"] == "smoke" and meta["data_source"].startswith("docirl stand-in")
    assert "--seeds 100 --variants before rule" in meta["command"]
    published = pd.read_csv(tmp_path / "reports" / "tables" / "tuning-penalty-ours-hopper-medium-v2.csv")
    assert list(published["variant"]) == ["before", "rule"]
    written = pd.read_csv(tmp_path / "results" / "smoke" / "tuning" / "penalty-ours-hopper-medium-v2.csv")
    pd.testing.assert_frame_equal(written, table, check_dtype=False)
    # the variants ran with their own penalties: different mean penalties, same learned-reward scale
    assert table["penalty_mean_run_mean"].nunique() == 2
    assert (table["penalized_negative_fraction_run_mean"].between(0, 1)).all()
    for v in ("before", "rule"):  # one results root per variant, the dynamics model shared
        assert os.path.isdir(tmp_path / "results" / "smoke" / "tuning" / v)
    assert len(os.listdir(tmp_path / "results" / "smoke" / "dynamics" / "hopper-medium-v2" / "ddm")) == 1
    with pytest.raises(ValueError, match="reported seeds"):
        run_penalty_tuning("ours", "hopper-medium-v2", get_budget("smoke"), [0], out_dir=str(tmp_path / "r2"))


def test_tuning_record_flags_values_chosen_on_reported_seeds():
    table = tuning_record(get_budget("cpu"))
    assert len(table) == len(TUNED_VALUES)
    assert set(table["follows_protocol"]) <= {"yes", "no: chosen on reported seeds"}
    assert TunedValue("x", "1", "d", (100,), "t").follows_protocol(get_budget("cpu"))
    assert not TunedValue("x", "1", "d", (100, 1), "t").follows_protocol(get_budget("cpu"))
    assert not TunedValue("x", "1", "d", (), "t").follows_protocol(get_budget("cpu"))  # unknown seeds: not ok
