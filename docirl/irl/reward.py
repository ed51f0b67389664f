"""The learned reward r(s, a; θ) of offline IRL (paper Eq. 8 and 11; ML-IRL and CLARE).

An MLP on z-scored [s, a] (statistics from the offline data, fixed for the run) whose output is
clamped to [-clamp, clamp] (ML-IRL: ±10). The z-scoring statistics are buffers, so they travel
with ``state_dict``. The reward depends on (s, a) only; ``as_reward_fn`` adapts it to the
``reward_fn(obs, act, next_obs)`` signature of :meth:`docirl.rl.sac.SAC.update`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch
from torch import nn

from docirl.data.transitions import Normalizer, Transitions
from docirl.nets import check_precision, mlp, precision_context

ACTIVATIONS: dict[str, type[nn.Module]] = {"relu": nn.ReLU, "silu": nn.SiLU, "tanh": nn.Tanh}


@dataclass(frozen=True)
class RewardConfig:
    """The reward network and its optimiser."""

    hidden: tuple[int, ...] = (256, 256)
    """Hidden widths (ML-IRL: 256 wide; CLARE: 4 x 256)."""
    activation: str = "relu"
    """Hidden activation: ``relu``, ``silu`` (Swish, CLARE) or ``tanh``."""
    clamp: float = 10.0
    """Output clamped to [-clamp, clamp] (ML-IRL: 10)."""
    output: str = "clamp"
    """``clamp``: f(s, a) clamped to [-clamp, clamp] (ML-IRL); ``sigmoid``: clamp·sigmoid(f) in
    [0, clamp], a non-negative reward. In tasks that terminate (Hopper, Walker2d, Ant) a reward that
    is negative on the agent's states makes falling over attractive (ending the episode stops the
    losses); a non-negative reward removes that survival bias, as GAIL's -log(1 - D) does."""
    lr: float = 1e-4
    """Adam learning rate (ML-IRL 1e-4, CLARE 5e-5)."""
    weight_decay: float = 1e-3
    """Adam weight decay (ML-IRL 1e-3, CLARE 1e-5)."""
    l2_coef: float = 0.0
    """Coefficient of an optional L2 penalty on the reward values (CLARE: λ = 1)."""
    precision: str = "fp32"
    """Matmul precision of the network's forward pass (training and every evaluation): ``fp32``, or
    ``bf16`` (autocast: matmuls in bfloat16; weights, gradients, optimiser state, input scaling and
    the output squashing stay float32)."""

    def __post_init__(self) -> None:
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"RewardConfig.activation must be one of {sorted(ACTIVATIONS)}, "
                             f"got {self.activation!r}")
        if self.output not in ("clamp", "sigmoid"):
            raise ValueError(f"RewardConfig.output must be 'clamp' or 'sigmoid', got {self.output!r}")
        if self.clamp <= 0:
            raise ValueError(f"RewardConfig.clamp must be > 0, got {self.clamp}")
        check_precision(self.precision, "RewardConfig.precision")


class RewardNet(nn.Module):
    """r(s, a; θ): ``forward(obs [B, obs_dim], act [B, act_dim]) -> [B]`` in [-clamp, clamp]."""

    def __init__(self, obs_dim: int, act_dim: int, config: RewardConfig = RewardConfig(),
                 obs_norm: Normalizer | None = None, act_norm: Normalizer | None = None):
        super().__init__()
        self.obs_dim, self.act_dim, self.config = int(obs_dim), int(act_dim), config
        self.net = mlp(obs_dim + act_dim, 1, config.hidden, ACTIVATIONS[config.activation])
        mean = np.zeros(obs_dim + act_dim, np.float32)
        std = np.ones(obs_dim + act_dim, np.float32)
        if obs_norm is not None:
            mean[:obs_dim], std[:obs_dim] = obs_norm.mean, obs_norm.std
        if act_norm is not None:
            mean[obs_dim:], std[obs_dim:] = act_norm.mean, act_norm.std
        self.register_buffer("in_mean", torch.as_tensor(mean))  # [obs_dim + act_dim]
        self.register_buffer("in_std", torch.as_tensor(std))  # [obs_dim + act_dim]

    @classmethod
    def from_data(cls, data: Transitions, config: RewardConfig = RewardConfig()) -> "RewardNet":
        """A reward net whose input z-scoring uses the statistics of ``data`` (the offline data)."""
        return cls(data.obs_dim, data.act_dim, config, Normalizer.fit(data.observations),
                   Normalizer.fit(data.actions))

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        if obs.shape[-1] != self.obs_dim or act.shape[-1] != self.act_dim:
            raise ValueError(f"RewardNet expects obs [B, {self.obs_dim}] and act [B, {self.act_dim}], "
                             f"got {tuple(obs.shape)} and {tuple(act.shape)}")
        x = (torch.cat([obs, act], dim=-1) - self.in_mean) / self.in_std  # [B, obs+act]
        with precision_context(x.device, self.config.precision):
            f = self.net(x).squeeze(-1).float()  # [B]
        c = self.config.clamp
        if self.config.output == "sigmoid":
            return c * torch.sigmoid(f)  # [B] in [0, c]
        return f.clamp(-c, c)  # [B]

    def as_reward_fn(self) -> Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]:
        """``reward_fn(obs, act, next_obs) -> [B]`` (no gradient) for ``SAC.update``."""
        def reward_fn(obs, act, next_obs=None):
            with torch.no_grad():
                return self(obs, act)
        return reward_fn

    @torch.no_grad()
    def predict_numpy(self, obs: np.ndarray, act: np.ndarray, batch: int = 65_536) -> np.ndarray:
        """r(s, a) for numpy arrays ``[N, ·]`` -> ``[N]`` float64 (evaluation helper)."""
        device = self.in_mean.device
        out = []
        for i in range(0, len(obs), batch):
            o = torch.as_tensor(np.asarray(obs[i:i + batch], np.float32), device=device)
            a = torch.as_tensor(np.asarray(act[i:i + batch], np.float32), device=device)
            out.append(self(o, a).cpu().numpy())
        return np.concatenate(out).astype(np.float64) if out else np.zeros(0)


def make_reward_optimizer(reward: RewardNet) -> torch.optim.Adam:
    """Adam with the config's learning rate and weight decay (ML-IRL: 1e-4, 1e-3)."""
    return torch.optim.Adam(reward.parameters(), lr=reward.config.lr,
                            weight_decay=reward.config.weight_decay)
