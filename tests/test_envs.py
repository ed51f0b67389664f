"""Tasks, scores and termination functions, checked against the real Gymnasium v5 environments."""

import numpy as np
import pytest
import torch

from docirl.envs import TASKS, get_task, make_env, normalized_score, termination_fn

ALL_TASKS = sorted(TASKS)


def _rollout(task: str, n_steps: int, rng: np.random.Generator, qvel_kick: float = 0.0):
    """Random-action transitions ``(next_obs [N, d], terminated [N])`` of the real env.

    After each reset the state is perturbed (qpos ± 0.1, qvel ± ``qvel_kick``) so episodes also
    visit states that a plain random policy rarely reaches.
    """
    env = make_env(task)
    u = env.unwrapped
    next_obs, terminated = [], []
    env.reset(seed=int(rng.integers(1 << 30)))
    env.action_space.seed(int(rng.integers(1 << 30)))
    for _ in range(n_steps):
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        next_obs.append(obs)
        terminated.append(term)
        if term or trunc:
            env.reset(seed=int(rng.integers(1 << 30)))
            if qvel_kick > 0:
                qpos = u.data.qpos.copy() + rng.uniform(-0.1, 0.1, u.model.nq)
                qvel = u.data.qvel.copy() + rng.uniform(-qvel_kick, qvel_kick, u.model.nv)
                u.set_state(qpos, qvel)
    env.close()
    return np.asarray(next_obs), np.asarray(terminated)


@pytest.mark.parametrize("task,kick,min_terminations", [
    ("hopper", 0.0, 50), ("hopper", 3.0, 50),
    ("walker2d", 0.0, 30), ("walker2d", 3.0, 30),
    ("ant", 6.0, 20), ("halfcheetah", 3.0, 0),
])
def test_termination_matches_real_env_transitions(task, kick, min_terminations, rng):
    next_obs, terminated = _rollout(task, 3000, rng, qvel_kick=kick)
    fn = termination_fn(task)
    predicted = fn(None, None, next_obs)
    assert predicted.shape == terminated.shape and predicted.dtype == bool
    mismatches = np.flatnonzero(predicted != terminated)
    assert mismatches.size == 0, f"{task}: {mismatches.size} mismatches, first obs {next_obs[mismatches[0]]}"
    assert terminated.sum() >= min_terminations, f"{task}: only {terminated.sum()} terminations seen"
    if task == "halfcheetah":
        assert not predicted.any()


def _perturbed_states(task: str, n: int, rng: np.random.Generator):
    """Random states around the initial one (z and angles widely spread, joints sometimes beyond
    ±100 rad, velocities within the ±10 observation clip) and exact rule boundaries."""
    u = make_env(task).unwrapped
    nq, nv = u.model.nq, u.model.nv
    states = []
    for i in range(n):
        qpos = u.init_qpos + rng.uniform(-1.0, 1.0, nq) * rng.choice([0.05, 0.3, 1.0])
        qvel = rng.uniform(-9.0, 9.0, nv)
        if task in ("hopper", "walker2d"):
            qpos[1] = rng.uniform(0.4, 2.3)  # torso height around both z bounds
            qpos[2] = rng.uniform(-1.3, 1.3)  # torso angle around both angle bounds
        if task == "ant":
            qpos[2] = rng.uniform(0.0, 1.3)
        if rng.random() < 0.1:  # a joint angle outside Hopper's healthy_state_range
            qpos[3 + rng.integers(nq - 3)] = rng.choice([-1, 1]) * rng.uniform(99.0, 150.0)
        states.append((qpos, qvel))
    # Exact boundaries (strict for Hopper/Walker2d, closed for Ant).
    bounds = {"hopper": [(1, 0.7), (2, 0.2), (2, -0.2), (3, 100.0), (4, -100.0)],
              "walker2d": [(1, 0.8), (1, 2.0), (2, 1.0), (2, -1.0)],
              "ant": [(2, 0.2), (2, 1.0)], "halfcheetah": [(1, 100.0)]}[task]
    for idx, value in bounds:
        qpos = u.init_qpos.copy()
        qpos[idx] = value
        states.append((qpos, np.zeros(nv)))
    return u, states


@pytest.mark.parametrize("task", ALL_TASKS)
def test_termination_matches_is_healthy_on_perturbed_states(task, rng):
    """The rule on the observation equals ``not env.is_healthy`` (HalfCheetah: never) on states
    far from the data, including exact boundaries, and after a real step from those states."""
    u, states = _perturbed_states(task, 1500, rng)
    fn = termination_fn(task)
    obs, unhealthy, next_obs, terminated = [], [], [], []
    for qpos, qvel in states:
        u.set_state(qpos, qvel)
        obs.append(u._get_obs())
        unhealthy.append(False if task == "halfcheetah" else not u.is_healthy)
    # Real steps from the perturbed states whose joints are within physical reach (stepping from a
    # joint at 150 rad makes MuJoCo report an unstable simulation and reset).
    steppable = [(q, v) for q, v in states if np.all(np.abs(q[3:]) < 50)]
    for qpos, qvel in steppable[:300]:
        u.set_state(qpos, qvel)
        o, _, term, _, _ = u.step(u.action_space.sample())
        next_obs.append(o)
        terminated.append(term)
    obs, unhealthy = np.asarray(obs), np.asarray(unhealthy)
    np.testing.assert_array_equal(fn(None, None, obs), unhealthy)
    np.testing.assert_array_equal(fn(None, None, np.asarray(next_obs)), np.asarray(terminated))
    if task != "halfcheetah":
        assert 0.2 < unhealthy.mean() < 0.95, f"{task}: perturbed states too one-sided"
        assert unhealthy[-3:].any()  # some boundary state is unhealthy


@pytest.mark.parametrize("task", ALL_TASKS)
def test_termination_numpy_torch_single_agree(task, rng):
    d = get_task(task).obs_dim
    x = rng.normal(size=(500, d)) * 0.5
    x[:, 0] += rng.uniform(0.0, 2.0, 500)
    x[:7, 2] = [-150, 150, -99, 99, 100, -100, np.nan]
    fn = termination_fn(task)
    a = fn(None, None, x)
    t = fn(None, None, torch.as_tensor(x, dtype=torch.float32))
    assert isinstance(t, torch.Tensor) and t.dtype == torch.bool and t.shape == (500,)
    np.testing.assert_array_equal(a, t.numpy())
    for i in range(0, 500, 37):
        single = fn(None, None, x[i])
        assert np.ndim(single) == 0 and bool(single) == a[i]
        assert bool(fn(None, None, torch.as_tensor(x[i]))) == a[i]


def test_termination_known_failure_patterns():
    """Negative out-of-range entries terminate (the ``np.abs(x < 100)`` bug would miss them),
    NaN terminates, and Walker2d accepts 1-D input (the ML-IRL code's bug)."""
    hop = np.zeros(11)
    hop[0] = 1.25
    assert not termination_fn("hopper")(None, None, hop)
    for idx, value in [(3, -150.0), (3, 150.0), (1, -0.3), (0, 0.6), (0, np.nan), (2, np.nan)]:
        bad = hop.copy()
        bad[idx] = value
        assert termination_fn("hopper")(None, None, bad), (idx, value)
    walker = np.zeros(17)
    walker[0] = 1.25
    assert not termination_fn("walker2d")(None, None, walker)
    walker[1] = 1.5
    assert termination_fn("walker2d")(None, None, walker)
    ant = np.zeros(27)
    ant[0] = 0.55
    assert not termination_fn("ant")(None, None, ant)
    ant[20] = np.inf
    assert termination_fn("ant")(None, None, ant)
    assert termination_fn("ant")(None, None, np.full((2, 111), 0.5)).tolist() == [False, False]


def test_termination_rejects_wrong_width():
    with pytest.raises(ValueError, match=r"hopper.*\(11,\).*\(4, 17\)"):
        termination_fn("hopper")(None, None, np.zeros((4, 17)))
    with pytest.raises(ValueError, match="next_obs"):
        termination_fn("walker2d")(None, None, np.zeros((2, 3, 17)))


def test_normalized_score_endpoints():
    for name, spec in TASKS.items():
        assert normalized_score(name, spec.ref_min_score) == pytest.approx(0.0)
        assert normalized_score(name, spec.ref_max_score) == pytest.approx(100.0)
        mid = 0.5 * (spec.ref_min_score + spec.ref_max_score)
        np.testing.assert_allclose(
            normalized_score(name, np.array([spec.ref_min_score, mid])), [0.0, 50.0], atol=1e-9
        )
    assert normalized_score("hopper", 3234.3 + 3254.572305) == pytest.approx(200.0)


def test_get_task_and_make_env():
    assert get_task("Hopper").gym_id == "Hopper-v5"
    with pytest.raises(KeyError, match=r"'pendulum'.*\['ant', 'halfcheetah', 'hopper', 'walker2d'\]"):
        get_task("pendulum")
    for name, spec in TASKS.items():
        env = make_env(name)
        assert env.observation_space.shape == (spec.obs_dim,)
        assert env.action_space.shape == (spec.act_dim,)
        np.testing.assert_array_equal(env.action_space.low, -1.0)
        env.close()


def test_make_env_drops_gymnasium_xml_deprecation_and_forwards_other_mujoco_warnings(capfd):
    import warnings

    import mujoco

    from docirl.envs import MujocoWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        make_env("halfcheetah").close()  # its XML sets the deprecated settotalmass
    out, err = capfd.readouterr()
    assert "settotalmass" not in out + err and not [w for w in caught if issubclass(w.category, MujocoWarning)]
    handler = mujoco.get_mju_user_warning()
    with pytest.warns(MujocoWarning, match="MuJoCo: something else"):
        handler("something else went wrong")
