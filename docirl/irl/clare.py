"""CLARE (Yue et al., ICLR 2023): conservative model-based reward learning (REFERENCES §2).

Data D = D_E ∪ D_B (expert demonstrations and the "diverse" offline data). Once per run, every
tuple of D gets an uncertainty u (ensemble: max_k ||σ_k(s, a)||_2; with a DDM: U = U_al + U_ep),
normalised ũ = u / max_D u, and a fixed weight (N_D = |D|, N_E = |D_E|, n_low = #{D: ũ < u0},
n_highE = #{D_E: ũ > u0}):

    w+ = (N_D / N_E) · n_highE / n_low   for every tuple with ũ < u0,
    w- = -N_D / N_E                       for expert tuples with ũ > u0,
    0                                     for the other (diverse, uncertain) tuples,

so Σ_D w = n_low w+ + n_highE w- = 0 and z = 1 + mean_D(w) = 1 (when n_low > 0). The reward loss
(minimised; λ = ``reward.l2_coef``):

    z · mean_model[r] - mean_D[w · r] - mean_E[r] + λ z (Σ_model r² + Σ_D r²) / (n_model + n_D).

Policy: SAC in the model (rollouts of horizon 5 from expert states), with the behaviour-cloning
term 0.25 · (-log π(a_E | s_E)) in the actor loss and the correct critic target
r + γ(1 - done)V(s') (CLARE's public code multiplies by ``done``; not reproduced).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import torch

from docirl.irl.base import ModelBasedIRL, ModelIRLConfig
from docirl.irl.penalty import PenaltyConfig, uncertainty_u
from docirl.irl.reward import RewardConfig, RewardNet
from docirl.rl.sac import SACConfig


@dataclass(frozen=True)
class CLAREConfig(ModelIRLConfig):
    """CLARE (defaults from REFERENCES §2)."""

    iterations: int = 10
    """Outer iterations (CLARE: 10)."""
    horizon: int = 5
    """Rollout horizon (CLARE: 5)."""
    start_states: str = "expert"
    """Rollouts start from expert states."""
    real_ratio: float = 0.0
    """SAC trains in the model only (0); > 0 mixes in dataset transitions with the learned reward."""
    penalty: PenaltyConfig = field(default_factory=lambda: PenaltyConfig(kind="none"))
    """No Bellman penalty in CLARE itself (its conservatism is in the reward weights); the
    ``clare+ddm+tsr`` ablation adds η Z here."""
    reward: RewardConfig = field(default_factory=lambda: RewardConfig(
        hidden=(256, 256, 256, 256), activation="silu", lr=5e-5, weight_decay=1e-5, l2_coef=1.0))
    """4 x 256 Swish, Adam 5e-5, weight decay 1e-5, λ = 1."""
    reward_updates_per_iteration: int = 5
    """Reward steps per outer iteration (CLARE: 5)."""
    reward_batch_size: int = 5000
    """Tuples per reward batch, for each of model, D and D_E (CLARE: 5000)."""
    sac: SACConfig = field(default_factory=lambda: SACConfig(hidden=(256, 256), target_entropy_scale=1.0,
                                                             bc_weight=0.25))
    """2 x 256, target entropy -|A|, BC weight 0.25 (CLARE uses Swish; docirl's SAC uses ReLU)."""
    weight_uncertainty: PenaltyConfig = field(default_factory=lambda: PenaltyConfig(kind="mopo_max_sigma"))
    """Which uncertainty u the weights use (``kind`` and ``u_keys``; coefficients are ignored)."""
    u0: float = 0.5
    """Threshold on ũ (0.5; 0.1 for halfcheetah-medium)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 < self.u0 < 1.0:
            raise ValueError(f"CLAREConfig.u0 must be in (0, 1), got {self.u0}")


def clare_weights(u: torch.Tensor, is_expert: torch.Tensor, u0: float) -> tuple[torch.Tensor, dict[str, float]]:
    """CLARE's per-tuple weights ``w [N_D]`` and a summary (w+, w-, n_low, n_highE, z).

    ``u [N_D]``: uncertainty of every tuple of D; ``is_expert [N_D]``: True for D_E tuples.
    If no tuple is below ``u0`` (n_low = 0) w+ is undefined and set to 0.
    """
    if u.dim() != 1 or is_expert.shape != u.shape:
        raise ValueError(f"clare_weights: u and is_expert must both be [N_D], got {tuple(u.shape)}, "
                         f"{tuple(is_expert.shape)}")
    if not torch.isfinite(u).all() or (u < 0).any():
        raise ValueError("clare_weights: u must be finite and >= 0")
    is_expert = is_expert.bool()
    n_d, n_e = u.shape[0], int(is_expert.sum())
    if n_e == 0:
        raise ValueError("clare_weights: D holds no expert tuple (is_expert is all False)")
    u_tilde = u / u.max().clamp_min(1e-12)  # [N_D] in [0, 1]
    low = u_tilde < u0
    high_e = is_expert & (u_tilde > u0)
    n_low, n_high_e = int(low.sum()), int(high_e.sum())
    w_plus = (n_d / n_e) * n_high_e / n_low if n_low > 0 else 0.0
    w_minus = -n_d / n_e
    w = torch.zeros_like(u, dtype=torch.float32)
    w[low] = w_plus
    w[high_e] = w_minus
    return w, {"w_plus": w_plus, "w_minus": w_minus, "n_low": float(n_low), "n_high_expert": float(n_high_e),
               "n_D": float(n_d), "n_E": float(n_e), "z": 1.0 + float(w.mean())}


def clare_reward_loss(reward: RewardNet, model_obs, model_act, d_obs, d_act, d_w, e_obs, e_act,
                      z: float, l2_coef: float) -> tuple[torch.Tensor, dict[str, float]]:
    """z·mean_model r - mean_D[w r] - mean_E r + λ z (Σ_model r² + Σ_D r²)/(n_model + n_D)."""
    r_m = reward(model_obs, model_act)  # [n_model]
    r_d = reward(d_obs, d_act)  # [n_D]
    r_e = reward(e_obs, e_act)  # [n_E]
    reg = (r_m.pow(2).sum() + r_d.pow(2).sum()) / (r_m.shape[0] + r_d.shape[0])
    loss = z * r_m.mean() - (d_w * r_d).mean() - r_e.mean() + l2_coef * z * reg
    return loss, {"reward_model_mean": float(r_m.detach().mean()), "reward_data_mean": float(r_d.detach().mean()),
                  "reward_expert_mean": float(r_e.detach().mean()), "reward_l2": float(reg.detach())}


class CLARE(ModelBasedIRL):
    """CLARE with an ensemble (baseline) or a DDM (ablations) as the model."""

    name = "clare"
    config: CLAREConfig

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # D = D_E ∪ D_B: expert rows first
        self.d_obs = torch.cat([self.expert["observations"], self.data["observations"]])  # [N_D, obs]
        self.d_act = torch.cat([self.expert["actions"], self.data["actions"]])  # [N_D, act]
        self.d_is_expert = torch.zeros(self.d_obs.shape[0], dtype=torch.bool, device=self.device)
        self.d_is_expert[: self.expert["observations"].shape[0]] = True
        self.weights: torch.Tensor | None = None
        self.weight_info: dict[str, float] = {}

    def compute_weights(self) -> tuple[torch.Tensor, dict[str, float]]:
        """The fixed weights of D from the model's uncertainty (``weight_uncertainty``)."""
        u = uncertainty_u(self.model_uncertainty(self.d_obs, self.d_act), self.config.weight_uncertainty)
        return clare_weights(u, self.d_is_expert, self.config.u0)

    def prepare(self) -> dict[str, float]:
        out = super().prepare()
        if self.weights is None:
            self.weights, self.weight_info = self.compute_weights()
        return {**out, **{f"clare_{k}": v for k, v in self.weight_info.items()}}

    def reward_phase(self) -> dict[str, float]:
        cfg, n = self.config, self.config.reward_batch_size
        z = self.weight_info["z"]
        metrics: dict[str, float] = {}
        for _ in range(cfg.reward_updates_per_iteration):
            mb = self.buffer.sample(n, self.gen)
            jd = self._randint(self.d_obs.shape[0], n)
            je = self._randint(self.expert["observations"].shape[0], n)
            loss, m = clare_reward_loss(self.reward, mb.observations, mb.actions, self.d_obs[jd], self.d_act[jd],
                                        self.weights[jd], self.expert["observations"][je],
                                        self.expert["actions"][je], z, cfg.reward.l2_coef)
            self.reward_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.reward_opt.step()
            metrics.update(m, reward_loss=float(loss.detach()))
        return metrics

    def extra_state(self) -> dict:
        return {"clare_weights": None if self.weights is None else self.weights.cpu(),
                "clare_weight_info": dict(self.weight_info)}

    def load_extra_state(self, state: Mapping) -> None:
        w = state.get("clare_weights")
        self.weights = None if w is None else w.to(self.device)
        self.weight_info = dict(state.get("clare_weight_info", {}))
