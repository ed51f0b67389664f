import math

import pytest
import torch

from docirl.irl.clare import (CLARE, CLAREConfig, RewardReplay, clare_reward_loss, clare_weights,
                              outer_iteration_ends)
from docirl.irl.penalty import PenaltyConfig
from docirl.irl.reward import RewardConfig, RewardNet
from docirl.rl.sac import SACConfig

from tests.irl.irl_helpers import DriftModel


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
    return CLAREConfig(**{"iterations": 2, "rollout_batch": 16, "sac_updates_per_iteration": 3,
                          "sac": SACConfig(hidden=(16, 16), batch_size=16, bc_weight=0.25),
                          "reward": RewardConfig(hidden=(16, 16), activation="silu", l2_coef=1.0),
                          "reward_batch_size": 32, **kw})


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


class _SplitUncertainty(DriftModel):
    """DriftModel whose DDM terms are not MOPO's heuristic (act² + 0.1, small on the expert's small
    actions): the aleatoric term is its inverse, high on the expert's tuples, the epistemic term
    grows with the second state coordinate (an angle)."""

    def uncertainty(self, obs, act, generator=None, **kwargs):
        out = super().uncertainty(obs, act, generator, **kwargs)
        out["aleatoric"] = 1.0 / out["mopo_max_sigma"]  # [B]
        out["epistemic"] = 0.1 * torch.as_tensor(obs)[:, 1].abs()
        return out


def test_clare_ddm_weights_use_U(hopper_data, hopper_expert):
    model = _SplitUncertainty()
    cfg = _cfg(weight_uncertainty=PenaltyConfig(kind="ddm"))
    learner = CLARE(hopper_data, hopper_expert, model, "hopper", cfg, seed=0)
    w, info = learner.compute_weights()
    unc = model.uncertainty(learner.d_obs, learner.d_act)
    w_u, _ = clare_weights(unc["aleatoric"] + unc["epistemic"], learner.d_is_expert, cfg.u0)
    torch.testing.assert_close(w, w_u)
    assert info["n_high_expert"] > 0 and (w > 0).any() and (w < 0).any()  # the weights are not all zero
    default, _ = CLARE(hopper_data, hopper_expert, model, "hopper", _cfg(), seed=0).compute_weights()
    assert not torch.equal(w, default)  # U, not MOPO's max sigma, set them


def test_outer_iterations_share_the_rounds_as_published():
    # 20 : 500 x 9 policy epochs over 100 rounds: a one-round first outer iteration, then ~11 each
    ends = outer_iteration_ends(100, 10, 20, 500)
    assert ends == [1, 12, 23, 34, 45, 56, 67, 78, 89, 100]
    assert outer_iteration_ends(2, 2, 20, 500) == [1, 2]
    assert outer_iteration_ends(10, 10, 20, 500) == list(range(1, 11))  # one round each
    assert outer_iteration_ends(7, 1, 20, 500) == [7]
    with pytest.raises(ValueError, match="outer"):
        outer_iteration_ends(3, 4, 20, 500)


def test_reward_steps_only_at_the_end_of_outer_iterations(hopper_data, hopper_expert, drift_model):
    learner = CLARE(hopper_data, hopper_expert, drift_model, "hopper",
                    _cfg(iterations=5, outer_iterations=3, reward_updates_per_iteration=2), seed=0)
    assert learner.outer_ends == [1, 3, 5]
    before = [p.detach().clone() for p in learner.reward.parameters()]
    rows = [learner.step() for _ in range(5)]
    assert [r.get("outer_iteration") for r in rows] == [1.0, None, 2.0, None, 3.0]
    assert all("reward_loss" not in rows[i] for i in (1, 3))
    assert any((a != b).any() for a, b in zip(before, learner.reward.parameters()))
    with pytest.raises(ValueError, match="outer_iterations"):
        _cfg(outer_iterations=0)


def test_diverse_data_is_as_large_as_the_expert_data(hopper_data, hopper_expert, drift_model):
    """CLARE's recipe (10k + 10k tuples): N_D / N_E = 2, so w- = -2 whatever the offline data's size."""
    n_e = len(hopper_expert)
    assert len(hopper_data) > 2 * n_e
    learner = CLARE(hopper_data, hopper_expert, drift_model, "hopper", _cfg(), seed=0)
    assert learner.d_obs.shape[0] == 2 * n_e and int(learner.d_is_expert.sum()) == n_e
    data_rows = torch.as_tensor(hopper_data.observations)
    assert torch.all((learner.d_obs[n_e:, None, :] == data_rows[None]).all(-1).any(-1))  # rows of the data
    _, info = learner.compute_weights()
    assert info["w_minus"] == pytest.approx(-2.0)
    wide = CLARE(hopper_data, hopper_expert, drift_model, "hopper", _cfg(diverse_tuples=10 ** 9), seed=0)
    assert wide.d_obs.shape[0] == n_e + len(hopper_data)  # capped at the whole dataset


def test_weights_use_their_own_uncertainty_samples(hopper_data, hopper_expert):
    seen = []

    class Recording:
        device = torch.device("cpu")

        def sample(self, obs, act, n=1, generator=None):
            return torch.as_tensor(obs)[None].repeat(n, 1, 1)

        def uncertainty(self, obs, act, K=None, M=None, generator=None):
            seen.append((K, M))
            u = torch.as_tensor(act).pow(2).sum(-1) + 0.1
            return {"aleatoric": u, "epistemic": u, "tsr_var": u}

    cfg = _cfg(weight_uncertainty=PenaltyConfig(kind="ddm"), uncertainty_kwargs={"K": 2, "M": 2},
               weight_uncertainty_kwargs={"K": 8, "M": 8})
    CLARE(hopper_data, hopper_expert, Recording(), "hopper", cfg, seed=0).compute_weights()
    assert seen and set(seen) == {(8, 8)}



def test_reward_replay_keeps_the_newest_rows_and_round_trips():
    replay = RewardReplay(capacity=5)
    with pytest.raises(RuntimeError, match="empty"):
        replay.sample(2)
    replay.add(torch.arange(6.0).reshape(3, 2), torch.zeros(3, 1))
    replay.add(torch.arange(6.0, 12.0).reshape(3, 2), torch.ones(3, 1))
    assert len(replay) == 5 and replay.observations[0].tolist() == [2.0, 3.0]  # the oldest row dropped
    obs, act = replay.sample(50, torch.Generator().manual_seed(0))
    assert obs.shape == (50, 2) and act.shape == (50, 1)
    assert {tuple(r) for r in obs.tolist()} <= {tuple(r) for r in replay.observations.tolist()}
    copy = RewardReplay(capacity=5)
    copy.load_state_dict(replay.state_dict())
    torch.testing.assert_close(copy.observations, replay.observations)
    with pytest.raises(ValueError, match="keeps"):
        RewardReplay(capacity=4).load_state_dict(replay.state_dict())
    with pytest.raises(ValueError, match="observations but"):
        replay.add(torch.zeros(2, 2), torch.zeros(3, 1))


def test_the_reward_contrasts_the_rollouts_of_every_outer_iteration(hopper_data, hopper_expert, drift_model):
    """CLARE's public code: each outer iteration adds sample_data model tuples to the reward's replay,
    and the reward's model batch is drawn from it; the replay survives a resume."""
    cfg = _cfg(iterations=3, outer_iterations=3, reward_replay_samples=7)
    learner = CLARE(hopper_data, hopper_expert, drift_model, "hopper", cfg, seed=0)
    sizes = [learner.step().get("reward_replay_size") for _ in range(2)]
    assert sizes == [7.0, 14.0] and len(learner.reward_replay) == 14
    first = learner.reward_replay.observations[:7].clone()
    fresh = CLARE(hopper_data, hopper_expert, drift_model, "hopper", cfg, seed=0)
    fresh.load_state_dict(learner.state_dict())
    torch.testing.assert_close(fresh.reward_replay.observations[:7], first)
    assert fresh.step()["reward_replay_size"] == 21.0
    off = CLARE(hopper_data, hopper_expert, drift_model, "hopper", _cfg(reward_replay_samples=0), seed=0)
    assert "reward_replay_size" not in off.step() and len(off.reward_replay) == 0
    with pytest.raises(ValueError, match="reward_replay"):
        _cfg(reward_replay_samples=-1)
