import numpy as np
import pytest

from docirl.envs import make_env
from docirl.simulate import simulate_next_observations


@pytest.mark.parametrize("task", ["hopper", "halfcheetah", "walker2d", "ant"])
def test_reproduces_real_transitions(task, rng):
    env = make_env(task)
    obs, _ = env.reset(seed=1)
    rows_o, rows_a, rows_n = [], [], []
    for _ in range(200):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        nxt, _, term, trunc, _ = env.step(a)
        rows_o.append(obs); rows_a.append(a); rows_n.append(nxt)
        obs = nxt
        if term or trunc:
            obs, _ = env.reset()
    obs, act, nxt = map(np.asarray, (rows_o, rows_a, rows_n))
    sim = simulate_next_observations(task, obs, act)
    clips = task in ("hopper", "walker2d")  # their observations clip velocities at ±10
    unclipped = np.all(np.abs(obs) < 9.99, axis=1) if clips else np.ones(len(obs), bool)
    assert unclipped.sum() >= 20
    np.testing.assert_allclose(sim[unclipped], nxt[unclipped], atol=1e-4)


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match=r"obs must be \[B, 11\]"):
        simulate_next_observations("hopper", np.zeros((2, 5)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="act must be"):
        simulate_next_observations("hopper", np.zeros((2, 11)), np.zeros((2, 4)))
