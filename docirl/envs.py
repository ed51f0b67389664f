"""The four MuJoCo tasks: gymnasium ids, observation layouts and D4RL reference scores.

Observation layout: Hopper, HalfCheetah and Walker2d use Gymnasium v5's default observation
(11 / 17 / 17 dims, as in D4RL). Ant uses v5 *without* contact forces (27 dims): D4RL's ant-v2
files hold 111 dims whose 84 contact-force entries are zeros (a mujoco-py 2.x artefact) and
Minari's 105 dims hold noisy forces; the 27 positional/velocity dims carry the dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym


@dataclass(frozen=True)
class TaskSpec:
    """Static facts about one task."""

    name: str
    """Short name used in dataset ids (``hopper`` etc.)."""
    gym_id: str
    """Gymnasium environment id."""
    obs_dim: int
    """Observation width of the built-in (Gymnasium v5) layout."""
    act_dim: int
    """Action width; every task's actions lie in [-1, 1]."""
    ref_min_score: float
    """D4RL's random-policy reference return (normalised score 0)."""
    ref_max_score: float
    """D4RL's expert reference return (normalised score 100)."""
    make_kwargs: dict = field(default_factory=dict)
    """Extra keyword arguments for ``gym.make``."""
    accepted_obs_dims: tuple[int, ...] = ()
    """Observation widths accepted from external data (D4RL / Minari layouts)."""


TASKS: dict[str, TaskSpec] = {
    "hopper": TaskSpec("hopper", "Hopper-v5", 11, 3, -20.272305, 3234.3, accepted_obs_dims=(11,)),
    "halfcheetah": TaskSpec(
        "halfcheetah", "HalfCheetah-v5", 17, 6, -280.178953, 12135.0, accepted_obs_dims=(17,)
    ),
    "walker2d": TaskSpec("walker2d", "Walker2d-v5", 17, 6, 1.629008, 4592.3, accepted_obs_dims=(17,)),
    "ant": TaskSpec(
        "ant", "Ant-v5", 27, 8, -325.6, 3879.7,
        make_kwargs={"include_cfrc_ext_in_observation": False},
        accepted_obs_dims=(27, 105, 111),
    ),
}


def get_task(name: str) -> TaskSpec:
    """The ``TaskSpec`` for ``name``; a clear error lists the valid names."""
    key = name.lower()
    if key not in TASKS:
        raise KeyError(f"unknown task {name!r}; expected one of {sorted(TASKS)}")
    return TASKS[key]


def make_env(name: str, **kwargs) -> gym.Env:
    """A Gymnasium environment for task ``name`` with docirl's observation layout."""
    spec = get_task(name)
    return gym.make(spec.gym_id, **{**spec.make_kwargs, **kwargs})


def normalized_score(name: str, returns):
    """D4RL normalised score 100·(R - min)/(max - min) (REFERENCES §5)."""
    spec = get_task(name)
    return 100.0 * (returns - spec.ref_min_score) / (spec.ref_max_score - spec.ref_min_score)
