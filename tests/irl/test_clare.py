import math

import pytest
import torch

from docirl.irl.clare import CLARE, CLAREConfig, clare_reward_loss, clare_weights
from docirl.irl.penalty import PenaltyConfig
from docirl.irl.reward import RewardConfig, RewardNet
from docirl.rl.sac import SACConfig


def test_weights_follow_references_section_2_and_sum_to_zero():
    g = torch.Generator().manual_seed(0)
    n_e, n_b = 40, 160
    u = torch.rand(n_e + n_b, generator=g)
    is_expert = torch.zeros(n_e + n_b, dtype=torch.bool)
    is_expert[:n_e] = True
    w, info = clare_weights(u, is_expert, u0=0.5)
    ut = u / u.max()
    n_d, n_low = n_e + n_b, int((ut < 0.5).sum())
    n_high_e = int((is_expert & (ut > 0.5)).sum())
    w_plus, w_minus = (n_d / n_e) * n_high_e / n_low, -n_d / n_e
    torch.testing.assert_close(w[ut < 0.5], torch.full((n_low,), w_plus))
    torch.testing.assert_close(w[is_expert & (ut > 0.5)], torch.full((n_high_e,), w_minus))
    assert torch.all(w[~is_expert & (ut >= 0.5)] == 0)
    # n_low w+ = (N_D/N_E) n_highE = -n_highE w-: the weights sum to zero, so z = 1 + mean(w) = 1
    assert math.isclose(float(w[w > 0].sum()), (n_d / n_e) * n_high_e, rel_tol=1e-5)
    assert math.isclose(float(w[w < 0].sum()), -(n_d / n_e) * n_high_e, rel_tol=1e-5)
    assert abs(float(w.sum())) < 1e-3
    assert math.isclose(info["z"], 1.0 + float(w.mean()), rel_tol=1e-6) and abs(info["z"] - 1) < 1e-5


def test_weights_reject_bad_inputs():
    with pytest.raises(ValueError, match="no expert"):
        clare_weights(torch.rand(5), torch.zeros(5, dtype=torch.bool), 0.5)
    with pytest.raises(ValueError, match="finite"):
        clare_weights(torch.tensor([1.0, float("nan")]), torch.ones(2, dtype=torch.bool), 0.5)
    with pytest.raises(ValueError, match="u0"):
        CLAREConfig(u0=1.5)


def test_reward_loss_matches_the_formula():
    torch.manual_seed(0)
    net = RewardNet(2, 1, RewardConfig(hidden=(8,)))
    xs = [torch.randn(n, 2) for n in (6, 5, 4)]
    acts = [torch.randn(n, 1) for n in (6, 5, 4)]
    w = torch.randn(5)
    loss, _ = clare_reward_loss(net, xs[0], acts[0], xs[1], acts[1], w, xs[2], acts[2], z=1.2, l2_coef=0.7)
    r_m, r_d, r_e = (net(x, a) for x, a in zip(xs, acts))
    expect = (1.2 * r_m.mean() - (w * r_d).mean() - r_e.mean()
              + 0.7 * 1.2 * (r_m.pow(2).sum() + r_d.pow(2).sum()) / 11)
    torch.testing.assert_close(loss, expect)


def _cfg(**kw):
    return CLAREConfig(iterations=2, rollout_batch=16, sac_updates_per_iteration=3,
                       sac=SACConfig(hidden=(16, 16), batch_size=16, bc_weight=0.25),
                       reward=RewardConfig(hidden=(16, 16), activation="silu", l2_coef=1.0),
                       reward_batch_size=32, **kw)


def test_clare_weights_once_per_run_and_survive_resume(hopper_data, hopper_expert, drift_model):
    learner = CLARE(hopper_data, hopper_expert, drift_model, "hopper", _cfg(), seed=0)
    m = learner.step()
    assert m["clare_z"] == pytest.approx(1.0, abs=1e-5) and m["sac_bc_loss"] != 0.0
    w = learner.weights.clone()
    assert drift_model.unc_calls == 1  # CLARE has no Bellman penalty: only the weights ask
    learner.step()
    torch.testing.assert_close(learner.weights, w)
    assert drift_model.unc_calls == 1
    fresh = CLARE(hopper_data, hopper_expert, drift_model, "hopper", _cfg(), seed=0)
    fresh.load_state_dict(learner.state_dict())
    torch.testing.assert_close(fresh.weights, w)
    assert "clare_z" not in fresh.step()  # prepare() runs only at iteration 0


def test_clare_rollouts_start_from_expert_states(hopper_data, hopper_expert, drift_model):
    learner = CLARE(hopper_data, hopper_expert, drift_model, "hopper", _cfg(horizon=1), seed=0)
    learner.rollout_phase()
    starts = learner.buffer.data.observations
    expert = torch.as_tensor(hopper_expert.observations)
    assert torch.all((starts[:, None, :] == expert[None]).all(-1).any(-1))


def test_clare_ddm_weights_use_U(hopper_data, hopper_expert, drift_model):
    cfg = _cfg(weight_uncertainty=PenaltyConfig(kind="ddm"))
    learner = CLARE(hopper_data, hopper_expert, drift_model, "hopper", cfg, seed=0)
    w, info = learner.compute_weights()
    unc = drift_model.uncertainty(learner.d_obs, learner.d_act)
    w2, _ = clare_weights(unc["aleatoric"] + unc["epistemic"], learner.d_is_expert, cfg.u0)
    torch.testing.assert_close(w, w2)
