import math

import numpy as np
import pytest

from docirl.data.transitions import Transitions
from docirl.envs import make_env, normalized_score
from docirl.evaluate import evaluate_in_env, pearson, reward_correlation


def _manual_returns(task, act, episodes, seed):
    env, out = make_env(task), []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(act(obs))
            total += r
            done = term or trunc
        out.append(total)
    return np.asarray(out)


def test_returns_match_a_manual_rollout_and_are_normalised():
    policy = lambda obs: np.full(3, 0.3, np.float32)  # noqa: E731  (hopper falls quickly)
    res = evaluate_in_env(policy, "hopper", episodes=2, seed=7, collect=True)
    np.testing.assert_allclose(res.returns, _manual_returns("hopper", policy, 2, 7), rtol=1e-6)
    s = res.summary()
    assert s["episodes"] == 2
    assert math.isclose(s["normalized_mean"], float(np.mean(normalized_score("hopper", res.returns))))
    # the collected transitions carry the true rewards and close each episode
    assert math.isclose(float(res.transitions.rewards.sum()), float(res.returns.sum()), rel_tol=1e-5)
    assert len(res.transitions.episode_slices()) == 2 and len(res.transitions) == res.lengths.sum()


def test_policy_objects_with_act_are_used_deterministically():
    class P:
        def act(self, obs):
            return np.zeros(3, np.float32)
    a = evaluate_in_env(P(), "hopper", episodes=1, max_steps=5)
    assert a.lengths[0] <= 5
    with pytest.raises(TypeError, match="policy"):
        evaluate_in_env(42, "hopper", episodes=1)
    with pytest.raises(ValueError, match="episodes"):
        evaluate_in_env(P(), "hopper", episodes=0)


def test_reward_correlation():
    rng = np.random.default_rng(0)
    obs, act = rng.normal(size=(50, 2)).astype(np.float32), rng.normal(size=(50, 1)).astype(np.float32)
    true = (obs[:, 0] + 2 * act[:, 0]).astype(np.float32)
    data = Transitions(obs, act, obs, true, np.zeros(50, bool), np.zeros(50, bool))
    assert reward_correlation(lambda o, a: 3 * (o[:, 0] + 2 * a[:, 0]) + 1, data) == pytest.approx(1.0)
    assert reward_correlation(lambda o, a: -(o[:, 0] + 2 * a[:, 0]), data) == pytest.approx(-1.0)
    blind = Transitions(obs, act, obs, np.full(50, np.nan, np.float32), np.zeros(50, bool), np.zeros(50, bool))
    with pytest.raises(ValueError, match="blinded"):
        reward_correlation(lambda o, a: o[:, 0], blind)
    assert math.isnan(pearson(np.ones(5), np.arange(5)))


def test_random_policy_return_is_seeded_and_below_a_standing_policy():
    from docirl.evaluate import random_policy_return

    a = random_policy_return("hopper", episodes=3, seed=5)
    b = random_policy_return("hopper", episodes=3, seed=5)
    np.testing.assert_array_equal(a.returns, b.returns)
    assert len(a.returns) == 3
    c = random_policy_return("hopper", episodes=3, seed=6)
    assert not np.array_equal(a.returns, c.returns)
    # random actions make the hopper fall within a few dozen steps; the zero action stands longer
    still = evaluate_in_env(lambda obs: np.zeros(3), "hopper", episodes=3, seed=5)
    assert a.lengths.mean() < 200
    assert a.returns.mean() < still.returns.mean()
