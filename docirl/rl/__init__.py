"""Soft actor-critic and its replay buffer (used for behaviour policies and inside IRL)."""

from docirl.rl.replay import ReplayBuffer
from docirl.rl.sac import SAC, SACConfig, TanhGaussianActor

__all__ = ["SAC", "SACConfig", "TanhGaussianActor", "ReplayBuffer"]
