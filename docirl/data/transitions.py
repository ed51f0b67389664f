"""``Transitions``: a D4RL-schema dataset of transitions in plain numpy arrays."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

ARRAY_KEYS = ("observations", "actions", "next_observations", "rewards", "terminals", "timeouts")


@dataclass
class Transitions:
    """D4RL's schema: row i is the transition (s_i, a_i, r_i, s'_i).

    ``terminals[i]`` marks a true environment termination at s'_i; ``timeouts[i]`` marks the
    end of an episode by the time limit (or the end of the data). A trajectory ends at every row
    where either is set. ``meta["source"]`` says where the data came from.
    """

    observations: np.ndarray  # [N, obs_dim] float32
    actions: np.ndarray  # [N, act_dim] float32
    next_observations: np.ndarray  # [N, obs_dim] float32
    rewards: np.ndarray  # [N] float32
    terminals: np.ndarray  # [N] bool
    timeouts: np.ndarray  # [N] bool
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.observations)
        for key in ARRAY_KEYS:
            value = getattr(self, key)
            if len(value) != n:
                raise ValueError(f"Transitions: {key!r} has {len(value)} rows, observations has {n}")
        if self.observations.shape != self.next_observations.shape:
            raise ValueError(
                f"Transitions: observations {self.observations.shape} and next_observations "
                f"{self.next_observations.shape} differ in shape"
            )

    def __len__(self) -> int:
        return len(self.observations)

    @property
    def obs_dim(self) -> int:
        return self.observations.shape[1]

    @property
    def act_dim(self) -> int:
        return self.actions.shape[1]

    def fingerprint(self) -> str:
        """A short content hash of the arrays (not of ``meta``): caches keyed on it notice when the
        data behind them changed (e.g. new behaviour policies). Rewards are left out, so a blinded
        copy (rewards NaN) has the same fingerprint as the original."""
        import hashlib

        h = hashlib.sha1()
        for key in ARRAY_KEYS:
            if key != "rewards":
                h.update(np.ascontiguousarray(getattr(self, key)).tobytes())
        return h.hexdigest()[:16]

    def episode_ends(self) -> np.ndarray:
        """Indices of the last row of every trajectory (the final row always ends one)."""
        ends = np.flatnonzero(self.terminals | self.timeouts)
        if len(self) and (len(ends) == 0 or ends[-1] != len(self) - 1):
            ends = np.append(ends, len(self) - 1)
        return ends

    def episode_slices(self) -> list[slice]:
        """One ``slice`` of rows per trajectory, in order."""
        ends = self.episode_ends()
        starts = np.concatenate([[0], ends[:-1] + 1])
        return [slice(int(s), int(e) + 1) for s, e in zip(starts, ends)]

    def episode_returns(self) -> np.ndarray:
        """Undiscounted return of every trajectory (evaluation only: uses the true reward)."""
        return np.array([self.rewards[s].sum() for s in self.episode_slices()], dtype=np.float64)

    def subset(self, rows: np.ndarray, **meta) -> "Transitions":
        """The rows ``rows`` (index array or boolean mask) as a new ``Transitions``."""
        return Transitions(
            **{k: getattr(self, k)[rows] for k in ARRAY_KEYS}, meta={**self.meta, **meta}
        )

    def select_episodes(self, episode_ids, **meta) -> "Transitions":
        """The whole trajectories ``episode_ids`` (positions in ``episode_slices()``)."""
        slices = self.episode_slices()
        if len(episode_ids) == 0:
            rows = np.zeros(0, dtype=np.int64)
        else:
            rows = np.concatenate([np.arange(len(self))[slices[i]] for i in episode_ids])
        return self.subset(rows, **meta)

    def split(self, heldout_fraction: float, seed: int = 0) -> tuple["Transitions", "Transitions"]:
        """(train, held-out) by whole trajectories, chosen with ``seed``; at least one of each."""
        if not 0.0 < heldout_fraction < 1.0:
            raise ValueError(f"split: heldout_fraction must be in (0, 1), got {heldout_fraction}")
        n_ep = len(self.episode_slices())
        if n_ep < 2:
            raise ValueError(f"split: need at least 2 trajectories to split, dataset has {n_ep}")
        perm = np.random.default_rng(seed).permutation(n_ep)
        n_held = int(np.clip(round(heldout_fraction * n_ep), 1, n_ep - 1))
        held, train = np.sort(perm[:n_held]), np.sort(perm[n_held:])
        return (self.select_episodes(train, split="train"), self.select_episodes(held, split="heldout"))

    @staticmethod
    def concatenate(parts: list["Transitions"], **meta) -> "Transitions":
        """Stack datasets (e.g. medium + expert = medium-expert); the last row of each part ends
        a trajectory."""
        if not parts:
            raise ValueError("Transitions.concatenate: no parts given")
        arrays = {}
        for k in ARRAY_KEYS:
            arrays[k] = np.concatenate([getattr(p, k) for p in parts])
        offset = 0
        for p in parts:  # make each part's final row close its trajectory
            offset += len(p)
            if len(p) and not (arrays["terminals"][offset - 1] or arrays["timeouts"][offset - 1]):
                arrays["timeouts"][offset - 1] = True
        return Transitions(**arrays, meta={**parts[0].meta, **meta})


@dataclass(frozen=True)
class Normalizer:
    """Per-dimension z-scoring ``(x - mean) / std``, statistics from training data only."""

    mean: np.ndarray
    std: np.ndarray

    @staticmethod
    def fit(x: np.ndarray, min_std: float = 1e-6) -> "Normalizer":
        x = np.asarray(x, dtype=np.float64)
        return Normalizer(x.mean(0).astype(np.float32), np.maximum(x.std(0), min_std).astype(np.float32))

    def normalize(self, x):
        return (x - self.mean) / self.std

    def denormalize(self, z):
        return z * self.std + self.mean
