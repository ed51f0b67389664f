"""Evaluation of IRL results: real-environment returns and learned-vs-true reward correlation.

Only evaluation reads true rewards. ``evaluate_in_env`` runs a policy in the real Gymnasium task
(``docirl.envs.make_env``) with deterministic actions (tanh of the mean) for ``episodes`` episodes
seeded ``seed, seed + 1, ...`` and reports the raw undiscounted return (Table II's "reward gain")
and the D4RL-normalised score. ``reward_correlation`` is the Pearson correlation between a learned
reward and the true reward on given transitions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from docirl.data.transitions import Transitions
from docirl.envs import get_task, make_env, normalized_score

ActFn = Callable[[np.ndarray], np.ndarray]


@dataclass
class EvalResult:
    """Returns of a policy in the real environment."""

    task: str
    """Task name."""
    returns: np.ndarray
    """Raw undiscounted return per episode ``[episodes]``."""
    lengths: np.ndarray
    """Steps per episode ``[episodes]``."""
    transitions: Optional[Transitions] = None
    """The visited transitions with their true rewards (when ``collect=True``)."""
    meta: dict = field(default_factory=dict)
    """Settings (episodes, seed, deterministic)."""

    @property
    def return_mean(self) -> float:
        return float(np.mean(self.returns))

    @property
    def return_std(self) -> float:
        return float(np.std(self.returns))

    @property
    def normalized(self) -> np.ndarray:
        """D4RL normalised score per episode."""
        return normalized_score(self.task, self.returns)

    def summary(self) -> dict[str, float]:
        return {"return_mean": self.return_mean, "return_std": self.return_std,
                "normalized_mean": float(np.mean(self.normalized)), "normalized_std": float(np.std(self.normalized)),
                "length_mean": float(np.mean(self.lengths)), "episodes": float(len(self.returns))}


def _act_fn(policy) -> ActFn:
    if hasattr(policy, "act"):
        return lambda obs: policy.act(obs)  # SAC / learners: deterministic by default
    if callable(policy):
        return policy
    raise TypeError(f"policy must have .act(obs) or be callable obs -> action, got {type(policy).__name__}")


def evaluate_in_env(policy, task: str, episodes: int = 10, seed: int = 10_000, collect: bool = False,
                    max_steps: Optional[int] = None) -> EvalResult:
    """Run ``policy`` (``.act(obs)`` deterministic, or a callable) in the real task.

    Policy actions live in [-1, 1] and are mapped to the action space's bounds. ``collect`` keeps
    the visited transitions (with true rewards) for reward-correlation checks; ``max_steps`` caps
    every episode (None: the environment's time limit).
    """
    if episodes < 1:
        raise ValueError(f"evaluate_in_env: episodes must be >= 1, got {episodes}")
    spec, act = get_task(task), _act_fn(policy)
    env = make_env(task)
    low, high = env.action_space.low.astype(np.float32), env.action_space.high.astype(np.float32)
    returns, lengths, rows = [], [], {k: [] for k in ("o", "a", "r", "n", "t", "to")}
    try:
        for ep in range(episodes):
            obs, _ = env.reset(seed=seed + ep)
            total, steps, done = 0.0, 0, False
            while not done:
                a = np.clip(np.asarray(act(obs), np.float32).reshape(spec.act_dim), -1.0, 1.0)
                nxt, rew, terminated, truncated, _ = env.step(low + 0.5 * (a + 1.0) * (high - low))
                steps += 1
                total += float(rew)
                cut = max_steps is not None and steps >= max_steps
                done = terminated or truncated or cut
                if collect:
                    for k, v in zip(rows, (obs, a, rew, nxt, terminated, done and not terminated)):
                        rows[k].append(v)
                obs = nxt
            returns.append(total)
            lengths.append(steps)
    finally:
        env.close()
    trans = None
    if collect:
        trans = Transitions(np.asarray(rows["o"], np.float32), np.asarray(rows["a"], np.float32),
                            np.asarray(rows["n"], np.float32), np.asarray(rows["r"], np.float32),
                            np.asarray(rows["t"], bool), np.asarray(rows["to"], bool),
                            meta={"source": "evaluation", "task": spec.name})
    return EvalResult(spec.name, np.asarray(returns), np.asarray(lengths), trans,
                      {"episodes": episodes, "seed": seed, "deterministic": True})


def random_policy_return(task: str, episodes: int = 10, seed: int = 10_000) -> EvalResult:
    """The return of uniformly random actions in [-1, 1] in the real task: the floor a learned
    policy must clearly beat (measured here rather than taken from D4RL, whose environments are
    older versions). Seeded: the same ``seed`` gives the same episodes and actions."""
    rng = np.random.default_rng(seed)
    act_dim = get_task(task).act_dim
    return evaluate_in_env(lambda obs: rng.uniform(-1.0, 1.0, act_dim), task, episodes=episodes, seed=seed)


def pearson(x: np.ndarray, y: np.ndarray) -> float:
    """Pearson correlation of two vectors (NaN when either is constant or shorter than 2)."""
    x, y = np.asarray(x, np.float64).ravel(), np.asarray(y, np.float64).ravel()
    if x.shape != y.shape:
        raise ValueError(f"pearson: x and y must have the same length, got {x.shape} and {y.shape}")
    if len(x) < 2:
        return float("nan")
    x, y = x - x.mean(), y - y.mean()
    den = np.sqrt((x * x).sum() * (y * y).sum())
    return float((x * y).sum() / den) if den > 0 else float("nan")


def reward_correlation(reward_fn: Callable[[np.ndarray, np.ndarray], np.ndarray], data: Transitions) -> float:
    """Pearson correlation between ``reward_fn(obs, act) -> [N]`` and ``data.rewards`` (true)."""
    if len(data) == 0:
        raise ValueError("reward_correlation: data is empty")
    if not np.isfinite(data.rewards).all():
        raise ValueError("reward_correlation: data.rewards holds NaN/inf; pass the evaluation copy "
                         "with true rewards, not the learner's blinded copy")
    return pearson(reward_fn(data.observations, data.actions), data.rewards)
