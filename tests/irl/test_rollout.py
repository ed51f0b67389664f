import pytest
import torch

from docirl.envs import termination_fn
from docirl.irl.rollout import ModelBuffer, RolloutBatch, branched_rollout, sample_actions
from docirl.rl.sac import TanhGaussianActor


class FallingModel:
    """Hopper height z drops by 0.1 per step; one branch (obs[1] = 5) jumps to NaN at once."""

    def sample(self, obs, act, n=1, generator=None):
        nxt = obs.clone()
        nxt[:, 0] -= 0.1
        nxt[obs[:, 1] == 5.0] = float("nan")
        return nxt[None]


def _start(n):
    obs = torch.zeros(n, 11)
    obs[:, 0] = 1.0  # healthy height
    return obs


def test_branches_stop_when_the_termination_function_fires():
    torch.manual_seed(0)
    actor = TanhGaussianActor(11, 3, (8,))
    start = _start(4)
    start[1, 0] = 1.25  # this branch survives one step longer
    terms = lambda o, a: {"penalty": torch.ones(o.shape[0]), "u": torch.full((o.shape[0],), 2.0)}  # noqa: E731
    g = torch.Generator().manual_seed(0)
    batch, stats = branched_rollout(FallingModel(), actor, start, 10, termination_fn("hopper"), g, terms)
    # z: 1.0 -> 0.9 -> 0.8 -> 0.7 (not > 0.7: terminated at step 3); 1.25 -> ... -> 0.65 at step 6
    assert stats["rollout_transitions"] == 3 * 3 + 6
    assert batch.terminals.sum() == 4
    steps = batch.extras["step"]
    assert steps.max() == 5 and torch.all(batch.terminals[steps == 5] == 1)
    assert torch.all(batch.penalty == 1) and torch.all(batch.extras["u"] == 2)
    assert torch.all(batch.terminals[steps < 2] == 0)


def test_nonfinite_model_outputs_are_dropped_and_end_their_branch():
    actor = TanhGaussianActor(11, 3, (8,))
    start = _start(3)
    start[2, 1] = 5.0
    batch, stats = branched_rollout(FallingModel(), actor, start, 2, termination_fn("hopper"),
                                    torch.Generator().manual_seed(0))
    assert stats["rollout_nonfinite"] == 1
    assert torch.isfinite(batch.next_observations).all()
    assert len(batch) == 4  # two healthy branches x 2 steps


def test_horizon_caps_branches_and_rollouts_are_reproducible(drift_model):
    actor = TanhGaussianActor(11, 3, (8,))
    start = _start(5)
    never = lambda o, a, n: torch.zeros(n.shape[0], dtype=torch.bool)  # noqa: E731
    runs = [branched_rollout(drift_model, actor, start, 4, never,
                             torch.Generator().manual_seed(3))[0] for _ in range(2)]
    assert len(runs[0]) == 20 and runs[0].terminals.sum() == 0
    torch.testing.assert_close(runs[0].next_observations, runs[1].next_observations)
    torch.testing.assert_close(runs[0].actions, runs[1].actions)
    # consecutive steps chain: s'_t of a branch is s_{t+1}
    torch.testing.assert_close(runs[0].observations[5:10], runs[0].next_observations[0:5])


def test_sample_actions_follow_the_policy_distribution():
    actor = TanhGaussianActor(2, 1, (8,))
    obs = torch.zeros(20000, 2)
    a = sample_actions(actor, obs, torch.Generator().manual_seed(0))
    with torch.no_grad():
        mean, log_std = actor.distribution(obs[:1])
    u = torch.atanh(a.clamp(-1 + 1e-6, 1 - 1e-6))
    assert abs(float(u.mean() - mean)) < 0.03 and abs(float(u.std() - log_std.exp())) < 0.03


def _batch(value, n):
    return RolloutBatch(torch.full((n, 2), float(value)), torch.zeros(n, 1), torch.zeros(n, 2), torch.zeros(n),
                        torch.full((n,), float(value)))


def test_model_buffer_keeps_the_last_k_iterations():
    buf = ModelBuffer(2)
    with pytest.raises(RuntimeError, match="empty"):
        buf.sample(1)
    for it, n in ((1, 10), (2, 20), (3, 30)):
        buf.add(_batch(it, n))
    assert len(buf) == 50
    s = buf.sample(500, torch.Generator().manual_seed(0))
    assert set(s.penalty.unique().tolist()) == {2.0, 3.0}
    other = ModelBuffer(2)
    other.load_state_dict(buf.state_dict())
    torch.testing.assert_close(other.data.observations, buf.data.observations)
    with pytest.raises(ValueError, match="keeps 2"):
        ModelBuffer(3).load_state_dict(buf.state_dict())
