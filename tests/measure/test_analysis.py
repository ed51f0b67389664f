import math

import numpy as np
import pytest
import torch

from docirl.measure.analysis import spearman, tsr_table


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
    from docirl.measure.analysis import OTHER_POLICY, policy_probe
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
    from docirl.measure.analysis import calibration_table, ood_table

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


class _NoisyModel:
    """s' = s + a + noise with per-row std |s_0|: aleatoric = std², epistemic = a constant 0.01."""

    device = "cpu"

    def uncertainty(self, obs, act):
        std = torch.as_tensor(obs[:, 0]).abs().float()
        return {"aleatoric": std ** 2, "epistemic": torch.full_like(std, 0.01)}

    def sample(self, obs, act, n=1, generator=None):
        obs, act = torch.as_tensor(obs).float(), torch.as_tensor(act).float()
        noise = torch.randn((n, *obs.shape), generator=generator)
        return obs + act + noise * obs[:, :1].abs()


def _probes(rows=400, seed=0):
    rng = np.random.default_rng(seed)
    out = {}
    for name, spread in (("data", 0.5), ("other_policy", 2.0)):
        obs = rng.normal(0, spread, (rows, 3)).astype(np.float32)
        act = rng.normal(0, 1, (rows, 3)).astype(np.float32)
        out[name] = (obs, act, obs + act)
    return out


def test_probe_uncertainties_expected_error_and_scaled_u():
    from docirl.measure.analysis import SCALED_U, probe_uncertainties

    probes = _probes()
    one = probe_uncertainties(_NoisyModel(), probes, seed=3)
    many = probe_uncertainties(_NoisyModel(), probes, seed=3, error_samples=16)
    for p in probes:  # the extra samples come after: the one-sample error and the terms are unchanged
        np.testing.assert_array_equal(one[p]["error"], many[p]["error"])
        assert "expected_error" not in one[p]
    # U' puts each term in units of its own data mean: mean 1 + 1 on the data
    assert np.mean(many["data"]["terms"][SCALED_U]) == pytest.approx(2.0, rel=1e-5)
    np.testing.assert_allclose(many["data"]["terms"]["U"], many["data"]["terms"]["aleatoric"] + 0.01, rtol=1e-6)
    # averaging removes sampling noise: the expected error tracks the true E[error] = std² / scale² far better
    truth = many["data"]["terms"]["aleatoric"]
    assert spearman(many["data"]["expected_error"], truth) > spearman(many["data"]["error"], truth) + 0.1
    with pytest.raises(ValueError, match="error_samples"):
        probe_uncertainties(_NoisyModel(), probes, error_samples=0)
    with pytest.raises(KeyError, match="'data'"):
        probe_uncertainties(_NoisyModel(), {"other_policy": probes["other_policy"]})


def test_common_target_and_noise_tables():
    from docirl.measure.analysis import common_target_table, error_noise_table, probe_uncertainties

    probes = _probes()
    measured = {"ddm": probe_uncertainties(_NoisyModel(), probes, seed=1, error_samples=16)}
    # a second "model" whose uncertainty is pure noise but whose error is the same as the first's
    rng = np.random.default_rng(5)
    measured["ensemble"] = {p: {"terms": {"ensemble_var": rng.random(len(v["error"]))}, **{k: v[k] for k in
                                ("error", "expected_error", "second_error")}} for p, v in measured["ddm"].items()}
    table = common_target_table(measured, "other_policy")
    assert set(table.columns) == {f"{t} error, {c}" for t in ("ddm", "ensemble") for c in ("pooled", "other_policy")}
    assert table.loc[("ddm", "aleatoric"), "ensemble error, pooled"] > 0.8   # the right term ranks either target
    assert abs(table.loc[("ensemble", "ensemble_var"), "ddm error, pooled"]) < 0.15  # noise ranks nothing
    assert math.isnan(table.loc[("ddm", "epistemic"), "ddm error, pooled"])  # a constant: undefined
    noise = error_noise_table(measured, "other_policy")
    assert list(noise.index) == ["ddm", "ensemble"]
    # the expected error predicts a one-sample error better than another single sample does
    assert noise.loc["ddm", "E[error] vs error, pooled"] > noise.loc["ddm", "error vs 2nd sample, pooled"]
    with pytest.raises(KeyError, match="probe"):
        common_target_table(measured, "nope")
    with pytest.raises(KeyError, match="error_samples"):
        error_noise_table({"ddm": probe_uncertainties(_NoisyModel(), probes)}, "other_policy")


def test_error_decomposition_splits_expected_error_into_bias_and_spread():
    from docirl.measure.analysis import error_decomposition_table, probe_uncertainties, spread_bias_ranking_table

    probes = _probes()
    measured = {"ddm": probe_uncertainties(_NoisyModel(), probes, seed=2, error_samples=8)}
    for per in measured["ddm"].values():  # exact: mean_i |s_i - s'|^2 = |mean - s'|^2 + mean_i |s_i - mean|^2
        np.testing.assert_allclose(per["bias_error"] + per["sample_spread"], per["expected_error"], rtol=1e-5)
    # a model whose samples agree on a wrong s': all of its error is bias, and its spread is zero
    biased = {p: {"terms": {"U": np.abs(obs[:, 0])}, "error": np.full(len(obs), 1.0),
                  "expected_error": np.abs(obs[:, 1]) + 1, "bias_error": np.abs(obs[:, 1]) + 1,
                  "sample_spread": np.zeros(len(obs))} for p, (obs, _, _) in probes.items()}
    measured["biased"] = biased
    table = error_decomposition_table(measured, "other_policy")
    assert list(table.index) == ["ddm", "biased"]
    assert table.loc["biased", "bias share, other_policy"] == pytest.approx(1.0)
    # the noisy model is unbiased: its error is the spread of its samples, bar the mean's own noise (~1/n)
    assert table.loc["ddm", "bias share, pooled"] < 0.25
    ranking = spread_bias_ranking_table(measured, "other_policy")
    assert ranking.loc[("ddm", "aleatoric"), "own spread, other_policy"] > 0.9  # the noise std ranks its spread
    assert abs(ranking.loc[("ddm", "aleatoric"), "own bias², other_policy"]) < 0.9
    assert ranking.loc[("biased", "U"), "ddm bias², other_policy"] == pytest.approx(
        spearman(biased["other_policy"]["terms"]["U"], measured["ddm"]["other_policy"]["bias_error"]))
    assert math.isnan(ranking.loc[("biased", "U"), "own spread, other_policy"])  # a constant spread ranks nothing
    with pytest.raises(KeyError, match="probe"):
        error_decomposition_table(measured, "nope")
    with pytest.raises(KeyError, match="target"):
        spread_bias_ranking_table({"biased": biased}, "other_policy")
    with pytest.raises(KeyError, match="error_samples"):
        error_decomposition_table({"ddm": probe_uncertainties(_NoisyModel(), probes)}, "other_policy")
