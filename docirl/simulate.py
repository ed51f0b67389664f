"""Ground-truth next states from the real simulator for arbitrary (s, a) pairs.

Used to score dynamics models off the data (notebook 03): a probe with random actions or perturbed
states has no recorded s', but MuJoCo can produce one. The observation of every task omits only
the global horizontal position (x for Hopper/HalfCheetah/Walker2d, x and y for Ant), which the
dynamics do not depend on, so setting those coordinates to 0 reproduces the transition. Hopper and
Walker2d observations clip velocities to ±10, so a state with a clipped velocity is reproduced only
approximately.
"""

from __future__ import annotations

import numpy as np

from docirl.envs import get_task, make_env


def simulate_next_observations(task: str, obs: np.ndarray, act: np.ndarray) -> np.ndarray:
    """s' = T(s, a) in the real Gymnasium MuJoCo environment for every row: ``[B, obs_dim]``."""
    spec = get_task(task)
    obs = np.asarray(obs, dtype=np.float64)
    act = np.asarray(act, dtype=np.float64)
    if obs.ndim != 2 or obs.shape[1] != spec.obs_dim:
        raise ValueError(f"simulate_next_observations: obs must be [B, {spec.obs_dim}] for {task}, "
                         f"got {obs.shape}")
    if act.shape != (obs.shape[0], spec.act_dim):
        raise ValueError(f"simulate_next_observations: act must be [{obs.shape[0]}, {spec.act_dim}], "
                         f"got {act.shape}")
    env = make_env(task)
    env.reset(seed=0)
    sim = env.unwrapped
    nq, nv = sim.model.nq, sim.model.nv
    hidden = nq + nv - spec.obs_dim  # position coordinates left out of the observation
    out = np.empty_like(obs)
    for i in range(len(obs)):
        qpos = np.concatenate([np.zeros(hidden), obs[i, : nq - hidden]])
        qvel = obs[i, nq - hidden:]
        sim.set_state(qpos, qvel)
        out[i] = sim.step(np.clip(act[i], -1.0, 1.0))[0]
    env.close()
    return out.astype(np.float32)
