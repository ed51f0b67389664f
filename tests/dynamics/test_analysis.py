import math

import numpy as np
import pytest

from docirl.dynamics.analysis import tsr_table


def _measured(var_data, var_off, rng):
    return {"data": {"terms": {"tsr_var": np.full(50, var_data)}, "error": rng.random(50)},
            "random-action": {"terms": {"tsr_var": np.linspace(var_off / 2, var_off * 1.5, 50)},
                              "error": np.linspace(0, 1, 50)}}


def test_tsr_table_per_sampler_and_probe():
    rng = np.random.default_rng(0)
    table = tsr_table({"variance": _measured(0.1, 1.0, rng), "rollout": _measured(0.001, 0.01, rng)})
    assert list(table.index.names) == ["sampler", "probe"] and len(table) == 4
    v = table.loc[("variance", "data")]
    assert v["median Var[s']"] == pytest.approx(0.1)
    assert v["literal exp(-Var)"] == pytest.approx(math.exp(-0.1))
    assert v["stability 1-exp(-Var)"] == pytest.approx(1 - math.exp(-0.1))
    assert v["stability / on data"] == pytest.approx(1.0) and math.isnan(v["Spearman(Var, error)"])  # constant
    off = table.loc[("variance", "random-action")]
    expected = np.mean(1 - np.exp(-np.linspace(0.5, 1.5, 50))) / (1 - math.exp(-0.1))
    assert off["stability / on data"] == pytest.approx(expected) and off["Spearman(Var, error)"] == pytest.approx(1.0)
    # a shrunk spread makes the penalty almost zero everywhere
    assert table.loc[("rollout", "random-action"), "stability 1-exp(-Var)"] < 0.02


def test_policy_probe_is_real_transitions_of_another_policy():
    from docirl.dynamics.analysis import OTHER_POLICY, policy_probe
    from docirl.simulate import simulate_next_observations

    obs, act, nxt = policy_probe("hopper", "medium", rows=40, seed=0)
    assert obs.shape == (40, 11) and act.shape == (40, 3) and nxt.shape == (40, 11)
    assert np.abs(act).max() <= 1.0
    # the true next states: re-simulating (s, a) from the observation alone agrees up to the state
    # the observation leaves out (MuJoCo's warm start, contacts), far closer than s' is to s
    gap = np.abs(simulate_next_observations("hopper", obs, act) - nxt).mean()
    assert gap < 0.1 * np.abs(nxt - obs).mean()
    again = policy_probe("hopper", "medium", rows=40, seed=0)
    np.testing.assert_array_equal(again[0], obs)  # seeded
    assert OTHER_POLICY["medium"][0] == "expert" and OTHER_POLICY["medium-expert"][1] > 0
    with pytest.raises(KeyError, match="level"):
        policy_probe("hopper", "random", rows=5)


def test_ood_and_calibration_tables():
    from docirl.dynamics.analysis import calibration_table, ood_table

    rng = np.random.default_rng(1)
    err = {"data": rng.random(30), "other_policy": 4 + rng.random(30)}
    measured = {"ddm": {p: {"terms": {"U": e * 2, "flat": np.ones(30)}, "error": e} for p, e in err.items()}}
    ood = ood_table(measured)
    assert ood.loc[("ddm", "U"), "other_policy / data"] == pytest.approx(
        np.median(err["other_policy"]) / np.median(err["data"]))
    assert ood.loc[("ddm", "actual error"), "other_policy / data"] == pytest.approx(
        np.median(err["other_policy"]) / np.median(err["data"]))
    cal = calibration_table(measured)
    assert cal.loc[("ddm", "U"), "other_policy"] == pytest.approx(1.0) and cal.loc[("ddm", "U"), "pooled"] == pytest.approx(1.0)
    assert math.isnan(cal.loc[("ddm", "flat"), "pooled"])
