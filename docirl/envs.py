"""The four MuJoCo tasks: gymnasium ids, observation layouts and D4RL reference scores.

Observation layout: Hopper, HalfCheetah and Walker2d use Gymnasium v5's default observation
(11 / 17 / 17 dims, as in D4RL). Ant uses v5 *without* contact forces (27 dims): D4RL's ant-v2
files hold 111 dims whose 84 contact-force entries are zeros (a mujoco-py 2.x artefact) and
Minari's 105 dims hold noisy forces; the 27 positional/velocity dims carry the dynamics.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Callable

import gymnasium as gym
import numpy as np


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


KNOWN_MUJOCO_WARNINGS: tuple[str, ...] = ("compiler attribute 'settotalmass' is deprecated",)
"""Starts of MuJoCo warnings about Gymnasium's own model files, dropped: HalfCheetah-v5's XML sets
``settotalmass`` (deprecated since MuJoCo 3.3, same physics), which MuJoCo would otherwise print at
every ``gym.make`` into each executed notebook and into a ``MUJOCO_LOG.TXT`` in the working directory."""


class MujocoWarning(UserWarning):
    """A warning MuJoCo raised (``mju_warning``), forwarded to Python's ``warnings``."""


def _forward_mujoco_warning(message: str) -> None:
    """MuJoCo's warning callback: drop ``KNOWN_MUJOCO_WARNINGS``, forward every other one."""
    if not message.startswith(KNOWN_MUJOCO_WARNINGS):
        warnings.warn(f"MuJoCo: {message}", MujocoWarning, stacklevel=2)


def route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings through ``_forward_mujoco_warning`` in this process, unless the
    user installed a callback of their own (MuJoCo's default prints to stdout and appends to
    ``MUJOCO_LOG.TXT``)."""
    import mujoco

    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_forward_mujoco_warning)


def make_env(name: str, **kwargs) -> gym.Env:
    """A Gymnasium environment for task ``name`` with docirl's observation layout (MuJoCo's
    warnings routed by ``route_mujoco_warnings``)."""
    spec = get_task(name)
    route_mujoco_warnings()
    return gym.make(spec.gym_id, **{**spec.make_kwargs, **kwargs})


def normalized_score(name: str, returns):
    """D4RL normalised score 100·(R - min)/(max - min) (D4RL, Fu et al. 2020)."""
    spec = get_task(name)
    return 100.0 * (returns - spec.ref_min_score) / (spec.ref_max_score - spec.ref_min_score)


# ---- termination functions for model rollouts ----------------------------------------------
#
# Gymnasium v5's health checks use the MuJoCo *state* (qpos, qvel); docirl observations drop the
# root x (and y for Ant) position and, for Hopper/Walker2d, clip velocities to [-10, 10]. What each
# rule can check from an observation (exclude_current_positions_from_observation=True):
#
#   hopper    obs = [qpos[1:] (5), clip(qvel, ±10) (6)];  healthy iff
#             -100 < obs[1:] < 100  (state[2:] = qpos[2:], qvel; the velocity part is clipped to ±10
#                                    in the observation, so a |qvel| ≥ 100 blow-up is invisible: the
#                                    rule is applied to obs[1:] as given, as MBPO/MOPO do),
#             0.7 < obs[0] (z) < inf,  -0.2 < obs[1] (torso angle) < 0.2.
#   walker2d  obs = [qpos[1:] (8), clip(qvel, ±10) (9)];  healthy iff 0.8 < obs[0] < 2, -1 < obs[1] < 1
#             (fully observable).
#   ant       obs = [qpos[2:] (13), qvel (14)] (+ contact forces in other layouts);  healthy iff every
#             entry is finite and 0.2 <= obs[0] (z) <= 1.0  (closed interval, as in the v5 source; the
#             dropped x, y positions cannot be checked).
#   halfcheetah never terminates.
#
# The v5 code uses strict inequalities for Hopper/Walker2d (NaN compares False, so NaN is unhealthy)
# and a closed interval plus an explicit finiteness test for Ant.

HOPPER_HEALTHY_STATE = (-100.0, 100.0)
HOPPER_HEALTHY_Z = (0.7, float("inf"))
HOPPER_HEALTHY_ANGLE = (-0.2, 0.2)
WALKER_HEALTHY_Z = (0.8, 2.0)
WALKER_HEALTHY_ANGLE = (-1.0, 1.0)
ANT_HEALTHY_Z = (0.2, 1.0)


def _is_torch(x) -> bool:
    return type(x).__module__.startswith("torch")


def _isfinite(x):
    if _is_torch(x):
        import torch

        return torch.isfinite(x)
    return np.isfinite(x)


def _open(x, lo: float, hi: float):
    """lo < x < hi elementwise (False for NaN)."""
    return (x > lo) & (x < hi)


def _hopper_healthy(o):
    # o [B, 11]
    state_ok = _open(o[:, 1:], *HOPPER_HEALTHY_STATE).all(-1)
    return state_ok & _open(o[:, 0], *HOPPER_HEALTHY_Z) & _open(o[:, 1], *HOPPER_HEALTHY_ANGLE)


def _walker_healthy(o):
    # o [B, 17]
    return _open(o[:, 0], *WALKER_HEALTHY_Z) & _open(o[:, 1], *WALKER_HEALTHY_ANGLE)


def _ant_healthy(o):
    # o [B, 27 | 105 | 111]
    lo, hi = ANT_HEALTHY_Z
    return _isfinite(o).all(-1) & (o[:, 0] >= lo) & (o[:, 0] <= hi)


def _halfcheetah_healthy(o):
    # o [B, 17] -> all True: HalfCheetah never terminates
    if _is_torch(o):
        import torch

        return torch.ones(o.shape[0], dtype=torch.bool, device=o.device)
    return np.ones(o.shape[0], dtype=bool)


_HEALTHY = {
    "hopper": _hopper_healthy,
    "walker2d": _walker_healthy,
    "ant": _ant_healthy,
    "halfcheetah": _halfcheetah_healthy,
}

TerminationFn = Callable[[Any, Any, Any], Any]


def termination_fn(name: str) -> TerminationFn:
    """Vectorised ``done(obs, act, next_obs)`` for model rollouts of task ``name``.

    Inputs are numpy arrays or torch tensors ``[B, obs_dim]`` / ``[B, act_dim]`` (or single 1-D
    vectors); the result is a bool array/tensor ``[B]`` (0-d for 1-D input) of the same library (and
    device), True where Gymnasium v5 would report ``terminated`` after reaching ``next_obs``.
    Only ``next_obs`` matters; ``obs`` and ``act`` are accepted for a uniform signature.
    """
    spec = get_task(name)
    healthy = _HEALTHY[spec.name]

    def done(obs, act, next_obs):
        single = next_obs.ndim == 1
        o = next_obs[None] if single else next_obs
        if o.ndim != 2 or o.shape[-1] not in spec.accepted_obs_dims:
            raise ValueError(
                f"termination_fn({spec.name!r}): next_obs must be [B, d] or [d] with d in "
                f"{spec.accepted_obs_dims}, got shape {tuple(next_obs.shape)}"
            )
        out = ~healthy(o)  # [B]
        return out[0] if single else out

    done.__doc__ = f"Termination rule of {spec.gym_id} on observations (see termination_fn)."
    return done
