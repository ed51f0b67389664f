"""Train SAC in a real Gymnasium environment, resumably (used for the behaviour policies).

Layout of ``out_dir``:
    config.json             the ``OnlineConfig`` and the caller's ``info`` (e.g. the task)
    checkpoint.pt           agent (nets, optimisers, α, counters) + loop state + RNG states
    buffer.npz              replay buffer (optional; refilled by the current policy if absent)
    curve.csv               step, episodes, eval return mean/std, wall time, training metrics
    snapshots/actor_<step>.pt   actor state_dicts at every evaluation (for medium/expert picking)
"""

from __future__ import annotations

import csv
import json
import os
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Mapping, Optional

import gymnasium as gym
import numpy as np
import torch
from tqdm.auto import tqdm

from docirl.rl.replay import ReplayBuffer
from docirl.rl.sac import SAC, SACConfig
from docirl.utils import atomic_path, atomic_torch_save, load_torch_state, read_json


@dataclass(frozen=True)
class OnlineConfig:
    """Settings of an online SAC run."""

    total_steps: int = 1_000_000
    """Environment steps (one SAC update per step after ``learning_starts``)."""
    learning_starts: int = 5_000
    """Uniform-random steps collected before the first update."""
    buffer_size: int = 1_000_000
    """Replay capacity."""
    eval_every: int = 10_000
    """Evaluate (deterministic) and snapshot the actor every this many steps."""
    eval_episodes: int = 5
    """Episodes per evaluation during training (final selection re-evaluates with more)."""
    checkpoint_every: int = 10_000
    """Write ``checkpoint.pt`` every this many steps."""
    save_buffer: bool = False
    """Also write the replay buffer with each checkpoint."""
    refill_steps: int = 20_000
    """On resume without a saved buffer, collect this many steps with the current policy first."""
    seed: int = 0
    """Seed of torch, numpy and the environment."""
    sac: SACConfig = field(default_factory=SACConfig)
    """Agent hyper-parameters."""


def evaluate_policy(
    env: gym.Env, act_fn: Callable[[np.ndarray], np.ndarray], episodes: int, seed: int
) -> np.ndarray:
    """Undiscounted returns of ``episodes`` episodes of ``act_fn`` (seeds seed, seed+1, ...)."""
    returns = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        done, total = False, 0.0
        while not done:
            obs, rew, terminated, truncated, _ = env.step(act_fn(obs))
            total += float(rew)
            done = terminated or truncated
        returns.append(total)
    return np.asarray(returns)


def train_online(
    make_env: Callable[[], gym.Env],
    out_dir: str,
    config: OnlineConfig = OnlineConfig(),
    progress: bool = True,
    stop_after_seconds: Optional[float] = None,
    info: Optional[Mapping[str, Any]] = None,
) -> SAC:
    """Run (or resume) SAC on ``make_env()`` until ``config.total_steps``; returns the agent.

    ``info`` (JSON values, e.g. ``{"task": "hopper"}``) is recorded in ``config.json``; resuming a
    run whose ``config.json`` records other values for these keys is refused before anything loads.
    """
    info = dict(info or {})
    cfg_path = os.path.join(out_dir, "config.json")
    if info and os.path.exists(cfg_path):
        recorded = read_json(cfg_path, "a training run's config.json")
        clash = {k: recorded[k] for k in info if k in recorded and recorded[k] != info[k]}
        if clash:
            raise ValueError(f"{cfg_path}: this run was started with {clash}, not "
                             f"{ {k: info[k] for k in clash} }; use another output folder")
    os.makedirs(os.path.join(out_dir, "snapshots"), exist_ok=True)
    env, eval_env = make_env(), make_env()
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    low, high = env.action_space.low.astype(np.float32), env.action_space.high.astype(np.float32)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise ValueError("train_online: the environment's action space must be bounded")

    def to_env(a: np.ndarray) -> np.ndarray:  # agent actions live in [-1, 1]
        return low + 0.5 * (a + 1.0) * (high - low)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    agent = SAC(obs_dim, act_dim, config.sac)
    buffer = ReplayBuffer(obs_dim, act_dim, config.buffer_size)
    ckpt_path = os.path.join(out_dir, "checkpoint.pt")
    buffer_path = os.path.join(out_dir, "buffer.npz")
    curve_path = os.path.join(out_dir, "curve.csv")
    with atomic_path(cfg_path) as tmp, open(tmp, "w") as f:
        json.dump({**asdict(config), **info}, f, indent=2)

    step, episodes, wall_offset = 0, 0, 0.0
    refill = 0
    if os.path.exists(ckpt_path):
        state = load_torch_state(ckpt_path, "an online SAC checkpoint (docirl.rl.online)",
                                 keys=("agent", "step", "episodes", "wall_time", "torch_rng", "numpy_rng"))
        agent.load_state_dict(state["agent"])
        step, episodes, wall_offset = state["step"], state["episodes"], state["wall_time"]
        torch.set_rng_state(state["torch_rng"])
        rng.bit_generator.state = state["numpy_rng"]
        if os.path.exists(buffer_path):
            buffer.load(buffer_path)
        else:
            refill = config.refill_steps
        _truncate_curve(curve_path, step)
    obs, _ = env.reset(seed=config.seed + 7919 * (episodes + 1))
    start = time.time()
    metrics: dict[str, float] = {}
    bar = tqdm(total=config.total_steps, initial=step, disable=not progress, mininterval=30,
               desc=f"SAC {env.spec.id if env.spec else ''}")
    while step < config.total_steps:
        if step < config.learning_starts and refill == 0:
            action = rng.uniform(-1, 1, act_dim).astype(np.float32)
        else:
            with torch.no_grad():
                action = agent.actor.act(torch.as_tensor(obs, dtype=torch.float32)[None], False)[0].numpy()
        next_obs, rew, terminated, truncated, _ = env.step(to_env(action))
        buffer.add(obs, action, rew, next_obs, float(terminated))
        obs = next_obs
        if terminated or truncated:
            episodes += 1
            obs, _ = env.reset(seed=config.seed + 7919 * (episodes + 1))
        if refill > 0:  # rebuilding the buffer after a resume: no updates, no step count
            refill -= 1
            continue
        if step >= config.learning_starts:
            metrics = agent.update(buffer.sample(config.sac.batch_size, rng))
        step += 1
        bar.update(1)
        if step % config.eval_every == 0:
            returns = evaluate_policy(eval_env, lambda o: to_env(agent.act(o)), config.eval_episodes, seed=10_000)
            atomic_torch_save(agent.actor.state_dict(),
                              os.path.join(out_dir, "snapshots", f"actor_{step:07d}.pt"))
            _append_curve(curve_path, {
                "step": step, "episodes": episodes, "return_mean": float(returns.mean()),
                "return_std": float(returns.std()), "wall_time": wall_offset + time.time() - start,
                **metrics,
            })
            bar.set_postfix(ret=f"{returns.mean():.0f}")
        if step % config.checkpoint_every == 0 or step == config.total_steps:
            _save_checkpoint(ckpt_path, agent, step, episodes, wall_offset + time.time() - start, rng)
            if config.save_buffer:
                buffer.save(buffer_path)
        if stop_after_seconds is not None and time.time() - start > stop_after_seconds:
            _save_checkpoint(ckpt_path, agent, step, episodes, wall_offset + time.time() - start, rng)
            break
    bar.close()
    return agent


def _save_checkpoint(path, agent: SAC, step, episodes, wall_time, rng) -> None:
    atomic_torch_save({
        "agent": agent.state_dict(), "step": step, "episodes": episodes, "wall_time": wall_time,
        "torch_rng": torch.get_rng_state(), "numpy_rng": rng.bit_generator.state,
    }, path)


CURVE_FIELDS = ("step", "episodes", "return_mean", "return_std", "wall_time", "critic_loss",
                "actor_loss", "alpha_loss", "alpha", "entropy", "q_mean")


def _append_curve(path: str, row: dict) -> None:
    new = not os.path.exists(path)
    row = {k: row.get(k, float("nan")) for k in CURVE_FIELDS}
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CURVE_FIELDS)
        if new:
            writer.writeheader()
        writer.writerow(row)


def _truncate_curve(path: str, step: int) -> None:
    """Drop curve rows beyond the checkpoint's step (written after the last checkpoint)."""
    if not os.path.exists(path):
        return
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return
    keep = [r for r in rows if int(r["step"]) <= step]
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CURVE_FIELDS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(keep)
