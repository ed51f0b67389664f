"""Builders of small synthetic datasets in the real on-disk formats (D4RL hdf5, a Minari store),
shared by the data tests and the notebook matrix (tests/test_notebook_matrix.py)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from docirl.envs import get_task


def synthetic_arrays(task: str, n: int = 50, episode_len: int = 10, obs_dim: int | None = None,
                     seed: int = 0) -> dict[str, np.ndarray]:
    """D4RL-schema arrays with trajectories of ``episode_len`` rows (timeouts) and continuous
    next states (next_observations[i] == observations[i + 1] inside a trajectory)."""
    spec = get_task(task)
    rng = np.random.default_rng(seed)
    width = obs_dim or spec.obs_dim
    states = rng.standard_normal((n + 1, width)).astype(np.float32)
    timeouts = np.zeros(n, bool)
    timeouts[episode_len - 1 :: episode_len] = True
    return {
        "observations": states[:-1],
        "actions": rng.uniform(-1, 1, (n, spec.act_dim)).astype(np.float32),
        "next_observations": states[1:],
        "rewards": rng.standard_normal(n).astype(np.float32),
        "terminals": np.zeros(n, bool),
        "timeouts": timeouts,
    }


def write_d4rl_file(path: Path, arrays: dict[str, np.ndarray], drop: tuple[str, ...] = ()) -> Path:
    """Write ``arrays`` as a D4RL hdf5 file (one top-level dataset per key, ``drop`` left out)."""
    import h5py

    with h5py.File(path, "w") as f:
        for k, v in arrays.items():
            if k not in drop:
                f.create_dataset(k, data=v)
    return path


def _episode(rng, i, steps, obs_dim, act_dim, terminated=False, truncated=False):
    from minari.data_collector import EpisodeBuffer

    return EpisodeBuffer(
        id=i,
        observations=rng.standard_normal((steps + 1, obs_dim)).astype(np.float32),
        actions=rng.uniform(-1, 1, (steps, act_dim)).astype(np.float32),
        rewards=list(rng.standard_normal(steps)),
        terminations=[False] * (steps - 1) + [terminated],
        truncations=[False] * (steps - 1) + [truncated],
    )


def make_minari(task: str, part: str, lengths: list[int], flags: list[tuple[bool, bool]],
                obs_dim: int | None = None, seed: int = 0) -> list:
    """Create ``mujoco/<task>/<part>-v0`` in the local Minari store (``$MINARI_DATASETS_PATH``):
    one episode per entry of ``lengths``, ending with the (terminated, truncated) ``flags``.
    Returns the episode buffers."""
    import gymnasium as gym
    import minari

    spec = get_task(task)
    width = obs_dim or spec.obs_dim
    rng = np.random.default_rng(seed)
    buffers = [_episode(rng, i, n, width, spec.act_dim, *f) for i, (n, f) in enumerate(zip(lengths, flags))]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # minari warns about missing author / permalink metadata
        minari.create_dataset_from_buffers(
            f"mujoco/{task}/{part}-v0", buffers,
            observation_space=gym.spaces.Box(-np.inf, np.inf, (width,), np.float32),
            action_space=gym.spaces.Box(-1, 1, (spec.act_dim,), np.float32),
        )
    return buffers
