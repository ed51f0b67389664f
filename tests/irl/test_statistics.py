import math

import numpy as np
import pytest

from docirl.irl.statistics import (aggregate_comparison, iqm_interval, per_seed_frame, probability_of_improvement,
                                   seed_statistics, statistics_frame)


def test_iqm_is_the_mean_of_the_middle_half_and_its_interval_covers_it():
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0])  # the outlier is trimmed
    iqm, lo, hi = iqm_interval(x)
    assert iqm == pytest.approx(np.mean([2.0, 3.0, 4.0, 5.0]))
    assert lo <= iqm <= hi
    first = iqm_interval(x, seed=3)
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    assert iqm_interval(x, seed=3) == first  # seeded bootstrap, whatever numpy's global state ...
    assert (np.random.get_state()[1] == before).all()  # ... which it leaves as it was
    one = iqm_interval([7.0])
    assert one[0] == 7.0 and math.isnan(one[1]) and math.isnan(one[2])
    four = iqm_interval([1.0, 2.0, 3.0, 4.0])  # below MIN_SEEDS_FOR_INTERVAL: no interval
    assert four[0] == pytest.approx(2.5) and math.isnan(four[1]) and math.isnan(four[2])
    with pytest.raises(ValueError, match="finite"):
        iqm_interval([1.0, float("nan")])


def test_seed_statistics_use_the_sample_std():
    s = seed_statistics([1.0, 3.0, None])
    assert s["n"] == 2 and s["mean"] == 2.0 and s["std"] == pytest.approx(math.sqrt(2.0))  # ddof = 1
    assert math.isnan(seed_statistics([5.0])["std"]) and seed_statistics([])["n"] == 0
    assert (s["min"], s["max"], s["interval"]) == (1.0, 3.0, "range of 2 seeds") and math.isnan(s["iqm_low"])
    five = seed_statistics([1.0, 2.0, 3.0, 4.0, 5.0])
    assert five["interval"] == "95% CI" and five["iqm_low"] <= five["iqm"] <= five["iqm_high"]


def test_probability_of_improvement():
    rng = np.random.default_rng(0)
    better, worse = rng.normal(10, 1, (6, 3)), rng.normal(0, 1, (5, 3))
    p, lo, hi = probability_of_improvement(better, worse)
    assert p == 1.0 and lo == 1.0 and hi == 1.0
    same = rng.normal(0, 1, (8, 2))
    assert probability_of_improvement(same, same)[0] == pytest.approx(0.5)  # ties count half
    with pytest.raises(ValueError, match="same tasks"):
        probability_of_improvement(better, worse[:, :2])


def test_frames_keep_every_seed_and_compare_methods():
    values = {("hopper-medium-v2", "mlirl"): {0: 10.0, 1: 14.0, 2: None},
              ("hopper-medium-v2", "ours"): {0: 20.0, 1: 22.0, 2: 24.0}}
    per_seed = per_seed_frame(values)
    assert len(per_seed) == 6 and per_seed["value"].isna().sum() == 1
    table = statistics_frame(per_seed).set_index("method")
    assert table.loc["mlirl", "n"] == 2 and table.loc["ours", "seed2"] == 24.0
    assert math.isnan(table.loc["mlirl", "seed2"])
    agg = aggregate_comparison({"ours": np.array([[20.0], [22.0], [24.0]]), "mlirl": np.array([[10.0], [14.0]])},
                               target="ours")
    assert agg.loc["mlirl", "P(ours > method)"] == 1.0 and math.isnan(agg.loc["ours", "P(ours > method)"])
    assert math.isnan(agg.loc["mlirl", "P_low"]) and math.isnan(agg.loc["ours", "iqm_low"])  # 2 and 3 seeds
    with pytest.raises(KeyError, match="target"):
        aggregate_comparison({"a": np.ones((2, 1))}, target="b")


def test_a_method_without_runs_keeps_its_row_with_no_statistics():
    """A cell nothing has recorded yet (COMPUTE=none, or a campaign under way) is a row of NaNs,
    not an error; the others keep their numbers."""
    agg = aggregate_comparison({"ours": np.array([[20.0], [22.0], [24.0]]), "bc": np.zeros((0, 1))}, target="ours")
    assert agg.loc["bc", "runs"] == 0 and np.isnan(agg.loc["bc", "iqm"]) and np.isnan(agg.loc["bc", "P(ours > method)"])
    assert agg.loc["ours", "runs"] == 3 and agg.loc["ours", "iqm"] == pytest.approx(22.0)
    none = aggregate_comparison({"ours": np.zeros((0, 2)), "bc": np.array([[1.0, 2.0]])}, target="ours")
    assert none.loc["ours", "tasks"] == 2 and np.isnan(none.loc["bc", "P(ours > method)"])
    assert none.loc["bc", "iqm"] == pytest.approx(1.5)
