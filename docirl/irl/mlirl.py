"""Offline ML-IRL (Zeng et al. 2023) and the paper's method on top of it (Sec. III-C).

Policy improvement: SAC in the dynamics model on the conservative MDP of Eq. 8,
Q(s, a) <- r_θ(s, a) + αH(π(·|s)) - δU(s, a) - ηZ(s, a) + γ E_{s'~T̂}[V(s')], with soft policy
iteration π_k ∝ exp Q (Eq. 10); ``docirl.irl.base`` runs rollouts and SAC.

Reward optimisation, every iteration (the public code's one step every 20 iterations is a defect
of that code): the ML-IRL gradient (Eq. 11)

    ∇θ J(θ) = E_{(s,a)~D^E}[∇θ r(s, a; θ)] - E_{(s,a)~π}[∇θ r(s, a; θ)],

ascended by minimising  L(θ) = mean_π r_θ - mean_E r_θ (+ l2_coef · mean(r²) over both sides),
with Adam's weight decay. The expert side is the first L steps of every expert demonstration; the
agent side is the current policy rolled out in the model from the demonstrations' initial states
for L steps (stochastic actions, terminated branches stop).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import torch

from docirl.irl.base import ModelBasedIRL, ModelIRLConfig
from docirl.irl.reward import RewardNet
from docirl.irl.rollout import branched_rollout
from docirl.rl.sac import SACConfig


@dataclass(frozen=True)
class MLIRLConfig(ModelIRLConfig):
    """Offline ML-IRL (defaults: the public configs' values, Zeng et al. 2023)."""

    sac: SACConfig = field(default_factory=lambda: SACConfig(hidden=(256, 256, 256),
                                                             target_entropy_scale=0.5))
    """SAC in the model: 3 x 256 ReLU, target entropy -|A|/2."""
    agent_trajectory_length: int = 200
    """L: steps of the agent-side model trajectories of the reward update (and of expert demos)."""
    reward_batch_size: Optional[int] = None
    """State-action pairs per side per reward step (None: all of them, full batch)."""


def mlirl_reward_loss(reward: RewardNet, expert_obs: torch.Tensor, expert_act: torch.Tensor,
                      agent_obs: torch.Tensor, agent_act: torch.Tensor,
                      l2_coef: float = 0.0) -> tuple[torch.Tensor, dict[str, float]]:
    """L(θ) = mean r_θ(agent) - mean r_θ(expert) [+ l2_coef (mean r_a² + mean r_e²)/2].

    -∇L is Eq. 11's ∇J. Inputs ``[N, ·]``; returns (loss, metrics).
    """
    r_e = reward(expert_obs, expert_act)  # [N_E]
    r_a = reward(agent_obs, agent_act)  # [N_π]
    loss = r_a.mean() - r_e.mean()
    if l2_coef > 0:
        loss = loss + l2_coef * 0.5 * (r_a.pow(2).mean() + r_e.pow(2).mean())
    return loss, {"reward_expert_mean": float(r_e.detach().mean()),
                  "reward_agent_mean": float(r_a.detach().mean()),
                  "reward_gap": float((r_e.detach().mean() - r_a.detach().mean()))}


class MLIRL(ModelBasedIRL):
    """Offline ML-IRL; with a DDM and ``PenaltyConfig(kind='ddm', ...)`` it is the paper's method."""

    name = "mlirl"
    config: MLIRLConfig

    def _take(self, n: int, size: Optional[int]) -> Optional[torch.Tensor]:
        return None if size is None or size >= n else self._randint(n, size)

    def reward_phase(self) -> dict[str, float]:
        cfg = self.config
        traj, stats = branched_rollout(self.model, self.sac.actor, self.expert_init,
                                       cfg.agent_trajectory_length, self.done_fn, self.gen, None)
        if len(traj) == 0:
            raise RuntimeError("reward_phase: the agent-side model trajectories are empty")
        metrics: dict[str, float] = {"agent_traj_mean_length": stats["rollout_mean_length"]}
        for _ in range(cfg.reward_updates_per_iteration):
            ie = self._take(len(self.expert["observations"]), cfg.reward_batch_size)
            ia = self._take(len(traj), cfg.reward_batch_size)
            eo, ea = self.expert["observations"], self.expert["actions"]
            ao, aa = traj.observations, traj.actions
            if ie is not None:
                eo, ea = eo[ie], ea[ie]
            if ia is not None:
                ao, aa = ao[ia], aa[ia]
            loss, m = mlirl_reward_loss(self.reward, eo, ea, ao, aa, cfg.reward.l2_coef)
            self.reward_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.reward_opt.step()
            metrics.update(m, reward_loss=float(loss.detach()))
        return metrics
