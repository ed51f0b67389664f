"""A fixed-capacity ring replay buffer of transitions stored as numpy arrays."""

from __future__ import annotations


import numpy as np
import torch

from docirl.utils import atomic_path

FIELDS = ("observations", "actions", "rewards", "next_observations", "terminals")


class ReplayBuffer:
    """Ring buffer; ``sample`` returns a dict of float32 torch tensors on ``device``."""

    def __init__(self, obs_dim: int, act_dim: int, capacity: int, device="cpu"):
        if capacity <= 0:
            raise ValueError(f"ReplayBuffer: capacity must be positive, got {capacity}")
        self.capacity, self.device = int(capacity), torch.device(device)
        self.data = {
            "observations": np.zeros((capacity, obs_dim), np.float32),
            "actions": np.zeros((capacity, act_dim), np.float32),
            "rewards": np.zeros((capacity,), np.float32),
            "next_observations": np.zeros((capacity, obs_dim), np.float32),
            "terminals": np.zeros((capacity,), np.float32),
        }
        self.size = 0
        self.ptr = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs, act, rew, next_obs, terminal) -> None:
        """Add one transition (or a batch when arrays have a leading batch dimension)."""
        obs = np.asarray(obs, np.float32)
        n = 1 if obs.ndim == 1 else obs.shape[0]
        idx = (self.ptr + np.arange(n)) % self.capacity
        for key, value in zip(FIELDS, (obs, act, rew, next_obs, terminal)):
            self.data[key][idx] = np.asarray(value, np.float32).reshape((n,) + self.data[key].shape[1:])
        self.ptr = int((self.ptr + n) % self.capacity)
        self.size = int(min(self.size + n, self.capacity))

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        if self.size == 0:
            raise RuntimeError("ReplayBuffer.sample: the buffer is empty")
        idx = rng.integers(0, self.size, size=batch_size)
        return {k: torch.from_numpy(v[idx]).to(self.device) for k, v in self.data.items()}

    def save(self, path: str) -> None:
        """Write the filled part to ``path`` (npz) atomically."""
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez(f, ptr=self.ptr, size=self.size, **{k: v[: self.size] for k, v in self.data.items()})

    def load(self, path: str) -> None:
        with np.load(path) as f:
            size = int(f["size"])
            if size > self.capacity:
                raise ValueError(f"{path}: holds {size} transitions, buffer capacity is {self.capacity}")
            for k in FIELDS:
                if f[k].shape[1:] != self.data[k].shape[1:]:
                    raise ValueError(f"{path}: field {k!r} has shape {f[k].shape}, expected "
                                     f"(N, *{self.data[k].shape[1:]})")
                self.data[k][:size] = f[k]
            self.size, self.ptr = size, int(f["ptr"])
