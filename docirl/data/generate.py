"""The built-in stand-in for D4RL: behaviour policies rolled out in Gymnasium MuJoCo v5.

``generate_standin(task, level, n_transitions, seed)`` rolls out the ``level`` behaviour policy
(``docirl.policies.load(task, level)``, or a policy passed in) for exactly ``n_transitions``
transitions of complete episodes (the last one cut at the count and closed by a timeout) and
caches the result in D4RL's hdf5 schema under ``$DOCIRL_DATA`` (default ``~/.cache/docirl``)
``/standin/``. The cache name hashes everything that determines the data (task, level, size, seed,
generator settings, policy info), so a changed policy gets a new file; a cached file is reused.
Each file stores a sha256 of its arrays, verified on every read: a corrupt or unreadable cache file
is regenerated with a warning. A file cached before docirl stored checksums gets one on its first
read (trusting that read).
Medium-expert is the medium and expert stand-ins concatenated, as D4RL built it.

A policy is any object with ``act(obs, deterministic=...)`` on one numpy observation and an
``info`` dict. D4RL sampled its SAC behaviour policies stochastically, so the default is
``deterministic=False`` when ``act`` accepts that argument. The sampling noise comes from a seeded
numpy generator passed as ``act(..., rng=)`` when ``act`` takes one (``docirl.policies``), else
from torch's global generator, seeded inside ``torch.random.fork_rng`` for the rollout; either way
the data are a function of the seed.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
import warnings
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import torch
from tqdm.auto import tqdm

from docirl.data.d4rl import DatasetFormatError, has_checksum, read_hdf5, validate_arrays, write_hdf5
from docirl.data.transitions import ARRAY_KEYS, Transitions
from docirl.envs import get_task, make_env

FORMAT_VERSION = 1


@dataclass(frozen=True)
class StandinConfig:
    """How the stand-in rolls out a behaviour policy (part of the cache key)."""

    stochastic: bool = True
    """Sample a ~ π(·|s) (``act(obs, deterministic=False)``) when the policy supports it, as D4RL
    did; otherwise, or if False, use the deterministic action."""
    action_noise: float = 0.0
    """Standard deviation of extra Gaussian noise added to every action (then clipped to [-1, 1])."""
    max_episode_steps: int = 1000
    """Time limit of an episode (D4RL's: 1000); reaching it sets ``timeouts``."""


def cache_dir() -> Path:
    """docirl's data cache: ``$DOCIRL_DATA``, else ``~/.cache/docirl``."""
    return Path(os.environ.get("DOCIRL_DATA") or Path.home() / ".cache" / "docirl")


def _act_parameters(policy: Any) -> set[str]:
    """Names of the keyword arguments ``policy.act`` takes (``deterministic``, ``rng``)."""
    try:
        return set(inspect.signature(policy.act).parameters)
    except (TypeError, ValueError):
        return set()


def _seeds(seed: int, tag: str) -> tuple[int, int, np.random.Generator, np.random.Generator]:
    """Independent (env reset seed, torch seed, action-noise generator, policy-sampling generator)
    for one rollout stream."""
    ss = np.random.SeedSequence([int(seed), zlib.crc32(tag.encode())])
    env_seed, torch_seed = (int(x) for x in ss.generate_state(2))
    noise_ss, policy_ss = ss.spawn(2)
    return env_seed, torch_seed, np.random.default_rng(noise_ss), np.random.default_rng(policy_ss)


def rollout(
    task: str,
    policy: Any,
    *,
    n_transitions: int | None = None,
    n_episodes: int | None = None,
    seed: int = 0,
    tag: str = "rollout",
    config: StandinConfig = StandinConfig(),
    progress: bool = True,
) -> Transitions:
    """Roll ``policy`` out in task ``task`` until ``n_transitions`` transitions or ``n_episodes``
    episodes (exactly one of them). ``tag`` separates random streams that share a seed."""
    if (n_transitions is None) == (n_episodes is None):
        raise ValueError("rollout: give exactly one of n_transitions and n_episodes")
    target = n_transitions if n_transitions is not None else n_episodes
    if target < 1:
        raise ValueError(f"rollout: the count must be >= 1, got {target}")
    spec = get_task(task)
    params = _act_parameters(policy)
    stochastic = config.stochastic and "deterministic" in params
    capacity = n_transitions if n_transitions is not None else n_episodes * config.max_episode_steps
    obs_buf = np.zeros((capacity, spec.obs_dim), np.float32)
    next_buf = np.zeros_like(obs_buf)
    act_buf = np.zeros((capacity, spec.act_dim), np.float32)
    rew_buf = np.zeros(capacity, np.float32)
    term_buf = np.zeros(capacity, bool)
    tout_buf = np.zeros(capacity, bool)
    env_seed, torch_seed, noise_rng, policy_rng = _seeds(seed, tag)
    act_kwargs: dict[str, Any] = {}
    if "deterministic" in params:
        act_kwargs["deterministic"] = not stochastic
    if stochastic and "rng" in params:
        act_kwargs["rng"] = policy_rng  # docirl.policies' act draws its noise from a numpy generator
    env = make_env(task, max_episode_steps=config.max_episode_steps)
    n, episodes = 0, 0
    bar = tqdm(total=target, desc=f"stand-in {task} {tag}", unit="step" if n_transitions else "ep",
               disable=not progress, leave=False)
    try:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(torch_seed)
            obs, _ = env.reset(seed=env_seed)
            while n < capacity and (n_episodes is None or episodes < n_episodes):
                obs32 = np.asarray(obs, np.float32)
                act = policy.act(obs32, **act_kwargs)
                act = np.asarray(act, np.float32).reshape(spec.act_dim)
                if config.action_noise > 0:
                    act = act + config.action_noise * noise_rng.standard_normal(spec.act_dim).astype(np.float32)
                act = np.clip(act, -1.0, 1.0)
                next_obs, reward, terminated, truncated, _ = env.step(act)
                obs_buf[n], act_buf[n], next_buf[n] = obs32, act, next_obs
                rew_buf[n], term_buf[n], tout_buf[n] = reward, terminated, truncated and not terminated
                n += 1
                if n_transitions is not None:
                    bar.update(1)
                if terminated or truncated:
                    episodes += 1
                    if n_episodes is not None:
                        bar.update(1)
                    obs, _ = env.reset()
                else:
                    obs = next_obs
    finally:
        bar.close()
        env.close()
    if not (term_buf[n - 1] or tout_buf[n - 1]):
        tout_buf[n - 1] = True  # the data end cuts the final episode
    return Transitions(obs_buf[:n], act_buf[:n], next_buf[:n], rew_buf[:n], term_buf[:n], tout_buf[:n],
                       meta={"task": spec.name, "stochastic_actions": stochastic})


def _policy_for(task: str, level: str, policy: Any) -> Any:
    if isinstance(policy, Mapping):
        policy = policy.get(level)
    if policy is not None:
        return policy
    from docirl import policies  # lazy: the stand-in needs it, the readers do not

    try:
        return policies.load(task, level)
    except Exception as e:
        raise RuntimeError(
            f"stand-in {task}-{level}: could not load the {level} behaviour policy via "
            f"docirl.policies.load ({type(e).__name__}: {e}); put D4RL or Minari data in place, "
            f"or train a policy with python -m docirl.policies.train"
        ) from e


def _cached(task: str, level: str, tag: str, count: dict, seed: int, policy: Any, config: StandinConfig,
            cache: Path | None, progress: bool) -> Transitions:
    """Read the cached rollout for these settings, or roll out, write atomically and return it."""
    spec = get_task(task)
    info = dict(getattr(policy, "info", {}) or {})
    key = {"format": FORMAT_VERSION, "task": spec.name, "level": level, "tag": tag, **count,
           "seed": int(seed), "generator": asdict(config), "policy_info": info}
    digest = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:12]
    size = "-".join(f"{k[2:]}{v}" for k, v in count.items())  # n_transitions=4000 -> transitions4000
    path = (cache or cache_dir()) / "standin" / f"{spec.name}_{tag}-{size}-seed{seed}-{digest}.hdf5"
    data = _read_cache(path, spec.name)
    if data is None:
        data = rollout(task, policy, seed=seed, tag=tag, config=config, progress=progress, **count)
        validate_arrays({k: getattr(data, k) for k in ARRAY_KEYS}, spec.name,
                        f"stand-in rollout {spec.name}-{tag} (not cached)")  # e.g. NaN from the physics
        returns = data.episode_returns()
        stored = {**key, "gym_id": spec.gym_id, "stochastic_actions": data.meta["stochastic_actions"],
                  "n_rows": len(data), "n_episodes": len(returns),
                  "mean_episode_return": float(returns.mean()), "versions": _versions()}
        write_hdf5(path, data, stored)
        data = read_hdf5(path, spec.name)
    data.meta.update(data.meta.pop("stored", {}))
    return data


def _read_cache(path: Path, task: str) -> Transitions | None:
    """The cached stand-in at ``path`` (checksum verified), or None when there is none or it is
    corrupt (then it is removed, with a warning, to be regenerated)."""
    if not path.is_file():
        return None
    try:
        data = read_hdf5(path, task)  # whole-file checksum first, then every h5py error as DatasetFormatError
        legacy = not has_checksum(path)
    except (DatasetFormatError, OSError) as e:
        warnings.warn(f"corrupt stand-in cache file, regenerating it: {e}", stacklevel=3)
        path.unlink(missing_ok=True)
        return None
    if legacy:  # cached before docirl stored checksums: store this read's
        write_hdf5(path, data, data.meta.get("stored"))
    return data


def generate_standin(
    task: str,
    level: str,
    n_transitions: int,
    seed: int = 0,
    *,
    policy: Any = None,
    config: StandinConfig = StandinConfig(),
    cache: Path | None = None,
    progress: bool = True,
) -> Transitions:
    """The stand-in dataset (task, level) of ``n_transitions`` rows (cached; see module doc).

    ``policy`` is a policy object, a mapping level -> policy, or None for
    ``docirl.policies.load(task, level)``. Medium-expert holds ``n_transitions // 2`` medium rows
    followed by the rest as expert rows.
    """
    if level == "medium-expert":
        n_medium = n_transitions // 2
        parts = [generate_standin(task, lvl, n, seed, policy=policy, config=config, cache=cache,
                                  progress=progress)
                 for lvl, n in (("medium", n_medium), ("expert", n_transitions - n_medium))]
        data = Transitions.concatenate(
            parts, level="medium-expert", tag="medium-expert", n_transitions=n_transitions,
            n_rows=n_transitions, n_episodes=sum(p.meta["n_episodes"] for p in parts),
            policy_info={p.meta["level"]: p.meta["policy_info"] for p in parts},
            path=" + ".join(p.meta["path"] for p in parts), components=[dict(p.meta) for p in parts],
        )
        data.meta.pop("mean_episode_return", None)  # per part only (see meta["components"])
        return data
    if level not in ("medium", "expert"):
        raise KeyError(f"generate_standin: unknown level {level!r}; expected medium, expert or medium-expert")
    pol = _policy_for(task, level, policy)
    return _cached(task, level, level, {"n_transitions": int(n_transitions)}, seed, pol, config,
                   cache, progress)


def standin_demonstrations(
    task: str,
    n_trajectories: int,
    max_steps: int,
    seed: int = 0,
    *,
    policy: Any = None,
    config: StandinConfig = StandinConfig(),
    cache: Path | None = None,
    progress: bool = True,
) -> Transitions:
    """``n_trajectories`` expert episodes cut at ``max_steps`` steps (cached), drawn like the first
    ``max_steps`` steps of expert-dataset trajectories but from their own random stream."""
    pol = _policy_for(task, "expert", policy)
    capped = StandinConfig(config.stochastic, config.action_noise,
                           min(config.max_episode_steps, int(max_steps)))
    return _cached(task, "expert", "demos", {"n_episodes": int(n_trajectories)}, seed, pol, capped,
                   cache, progress)


def _versions() -> dict[str, str]:
    import gymnasium
    import mujoco

    return {"gymnasium": gymnasium.__version__, "mujoco": mujoco.__version__, "torch": torch.__version__}
