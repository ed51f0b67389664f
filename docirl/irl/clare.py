"""CLARE (Yue et al., ICLR 2023): conservative model-based reward learning.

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

Its model tuples come from a replay (``RewardReplay``): at the end of each outer iteration 25k tuples
of the SAC model buffer join it, as in CLARE's public code (``use_data_replay``), so the reward
contrasts the expert with the rollouts of every policy so far, not only the latest.

Policy: SAC in the model (rollouts of horizon 5 from expert states), with the behaviour-cloning
term 0.25 · (-log π(a_E | s_E)) in the actor loss and the correct critic target
r + γ(1 - done)V(s') (CLARE's public code multiplies by ``done``; not reproduced).

**Schedule (as published).** CLARE alternates 10 *outer* iterations, each a policy phase in the
model followed by 5 reward steps; the first policy phase is short (20 policy epochs, the later ones
500). docirl's loop is made of *rounds* (rollouts, then ``sac_updates_per_iteration`` SAC updates;
``iterations`` rounds in all, so the model buffer is refreshed as in MOPO-style training instead
of once per outer iteration). ``outer_iteration_ends`` splits the rounds into the 10 outer
iterations in the proportion 20 : 500 : ... : 500 (at least one round each), and the reward phase
runs at the end of each outer iteration only: 50 reward steps per run, as CLARE, whatever the budget.

**Weights (as published).** CLARE's runs use as many diverse tuples as expert tuples (10k + 10k),
so N_D / N_E = 2 and w- = -2. docirl's offline datasets are much larger than its demonstrations
(100k vs 10k at the cpu budget), which would make w- = -11 (about -100 at the paper's scale):
``diverse_tuples`` (None: N_E) draws that many tuples of the offline data, uniformly without
replacement with the run's generator, as D_B. With a DDM the weights' U is estimated once per run with
``weight_uncertainty_kwargs`` (more samples than the rollouts' cheap estimate; how stable that
estimate is has not been measured yet).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Optional

import torch

from docirl.irl.base import ModelBasedIRL, ModelIRLConfig
from docirl.irl.penalty import PenaltyConfig, uncertainty_u
from docirl.irl.reward import RewardConfig, RewardNet
from docirl.rl.sac import SACConfig


@dataclass(frozen=True)
class CLAREConfig(ModelIRLConfig):
    """CLARE (defaults from CLARE's paper and public code)."""

    iterations: int = 10
    """Rounds of the loop (rollouts + ``sac_updates_per_iteration`` SAC updates each); they are split
    into ``outer_iterations`` (see the module docstring). CLARE: 10 outer iterations."""
    outer_iterations: int = 10
    """CLARE's outer iterations (10), each ending with ``reward_updates_per_iteration`` reward steps;
    capped at ``iterations`` (one round each)."""
    first_outer_epochs: int = 20
    """Policy epochs of CLARE's first outer iteration (20): its share of the rounds."""
    later_outer_epochs: int = 500
    """Policy epochs of each later outer iteration (500)."""
    diverse_tuples: Optional[int] = None
    """Tuples of the offline data that form D_B (None: as many as expert tuples, CLARE's 1:1)."""
    weight_uncertainty_kwargs: dict = field(default_factory=dict)
    """Arguments of ``model.uncertainty`` for the once-per-run weights (e.g. the DDM's ``K``, ``M``);
    empty: ``uncertainty_kwargs``."""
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
    reward_replay_samples: int = 25000
    """Model tuples put into the reward's replay (``RewardReplay``) at the end of each outer iteration,
    drawn uniformly with replacement from the SAC model buffer (CLARE: ``sample_data`` = 2.5e4); the
    reward's model batch is drawn from that replay, so its negatives are the rollouts of every past
    policy. 0: no replay, the model batch comes from the SAC model buffer (the recent rounds only)."""
    reward_replay_capacity: int = 1_200_000
    """Rows the replay keeps, oldest dropped first (CLARE: ``reward_buffer_size`` = 1.2e6)."""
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
        if self.outer_iterations < 1:
            raise ValueError(f"CLAREConfig.outer_iterations must be >= 1, got {self.outer_iterations}")
        if self.first_outer_epochs < 1 or self.later_outer_epochs < 1:
            raise ValueError("CLAREConfig.first_outer_epochs and later_outer_epochs must be >= 1, got "
                             f"{self.first_outer_epochs}, {self.later_outer_epochs}")
        if self.diverse_tuples is not None and self.diverse_tuples < 1:
            raise ValueError(f"CLAREConfig.diverse_tuples must be >= 1 or None, got {self.diverse_tuples}")
        if self.reward_replay_samples < 0 or self.reward_replay_capacity < 1:
            raise ValueError("CLAREConfig: reward_replay_samples must be >= 0 and reward_replay_capacity >= 1, got "
                             f"{self.reward_replay_samples}, {self.reward_replay_capacity}")


def outer_iteration_ends(rounds: int, outer: int, first_epochs: int, later_epochs: int) -> list[int]:
    """The round (1-based) after which each of CLARE's ``outer`` iterations ends: the ``rounds`` are
    shared in proportion ``first_epochs : later_epochs : ... : later_epochs``, at least one round
    each, the last ending at ``rounds``. E.g. (100, 10, 20, 500) -> [1, 12, 23, ..., 100]."""
    if not 1 <= outer <= rounds:
        raise ValueError(f"outer_iteration_ends: need 1 <= outer <= rounds, got outer={outer}, rounds={rounds}")
    shares = [first_epochs] + [later_epochs] * (outer - 1)
    total, ends, cum = sum(shares), [], 0
    for i, share in enumerate(shares):
        cum += share
        end = max(math.ceil(rounds * cum / total - 1e-9), (ends[-1] if ends else 0) + 1)
        ends.append(min(end, rounds - (outer - 1 - i)))  # leave a round for every later outer iteration
    return ends


class RewardReplay:
    """CLARE's replay of model (s, a) tuples for its reward's model batch: rows appended once per outer
    iteration, the oldest dropped beyond ``capacity``; uniform sampling with replacement."""

    def __init__(self, capacity: int):
        if capacity < 1:
            raise ValueError(f"RewardReplay: capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.observations: Optional[torch.Tensor] = None  # [N, obs_dim]
        self.actions: Optional[torch.Tensor] = None  # [N, act_dim]

    def __len__(self) -> int:
        return 0 if self.observations is None else self.observations.shape[0]

    def add(self, observations: torch.Tensor, actions: torch.Tensor) -> None:
        """Append ``observations [n, obs_dim]``, ``actions [n, act_dim]``; keep the newest ``capacity`` rows."""
        if observations.shape[0] != actions.shape[0]:
            raise ValueError(f"RewardReplay.add: {observations.shape[0]} observations but {actions.shape[0]} actions")
        obs = observations if self.observations is None else torch.cat([self.observations, observations])
        act = actions if self.actions is None else torch.cat([self.actions, actions])
        self.observations, self.actions = obs[-self.capacity:], act[-self.capacity:]

    def sample(self, n: int, generator: Optional[torch.Generator] = None) -> tuple[torch.Tensor, torch.Tensor]:
        """``n`` rows drawn uniformly with replacement: ``(obs [n, obs_dim], act [n, act_dim])``."""
        if not len(self):
            raise RuntimeError("RewardReplay: the replay is empty (nothing added yet)")
        device = generator.device if generator is not None else self.observations.device
        idx = torch.randint(len(self), (n,), generator=generator, device=device).to(self.observations.device)
        return self.observations[idx], self.actions[idx]

    def state_dict(self) -> dict:
        return {"capacity": self.capacity, "observations": None if self.observations is None else self.observations.cpu(),
                "actions": None if self.actions is None else self.actions.cpu()}

    def load_state_dict(self, state: Mapping, device: torch.device | str = "cpu") -> None:
        if int(state["capacity"]) != self.capacity:
            raise ValueError(f"RewardReplay checkpoint keeps {state['capacity']} rows, this replay keeps {self.capacity}")
        self.observations = None if state["observations"] is None else state["observations"].to(device)
        self.actions = None if state["actions"] is None else state["actions"].to(device)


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
        # D = D_E ∪ D_B: expert rows first; D_B is ``diverse_tuples`` rows of the offline data
        n_e, n_data = self.expert["observations"].shape[0], self.data["observations"].shape[0]
        n_b = min(n_data, self.config.diverse_tuples or n_e)
        pick = torch.randperm(n_data, generator=self.gen, device=self.gen.device)[:n_b].to(self.device)
        self.d_obs = torch.cat([self.expert["observations"], self.data["observations"][pick]])  # [N_D, obs]
        self.d_act = torch.cat([self.expert["actions"], self.data["actions"][pick]])  # [N_D, act]
        self.d_is_expert = torch.zeros(self.d_obs.shape[0], dtype=torch.bool, device=self.device)
        self.d_is_expert[:n_e] = True
        self.outer_ends = outer_iteration_ends(self.config.iterations,
                                               min(self.config.outer_iterations, self.config.iterations),
                                               self.config.first_outer_epochs, self.config.later_outer_epochs)
        self.weights: torch.Tensor | None = None
        self.weight_info: dict[str, float] = {}
        self.reward_replay = RewardReplay(self.config.reward_replay_capacity)

    def weight_u(self) -> torch.Tensor:
        """One estimate of u ``[N_D]`` for the weights (``weight_uncertainty``, with
        ``weight_uncertainty_kwargs`` samples)."""
        kw = self.config.weight_uncertainty_kwargs or self.config.uncertainty_kwargs
        return uncertainty_u(self.model_uncertainty(self.d_obs, self.d_act, kwargs=kw),
                             self.config.weight_uncertainty)

    def compute_weights(self) -> tuple[torch.Tensor, dict[str, float]]:
        """The fixed weights of D from the model's uncertainty (``weight_u``)."""
        return clare_weights(self.weight_u(), self.d_is_expert, self.config.u0)

    def prepare(self) -> dict[str, float]:
        out = super().prepare()
        if self.weights is None:
            self.weights, self.weight_info = self.compute_weights()
        return {**out, **{f"clare_{k}": v for k, v in self.weight_info.items()}}

    def reward_phase(self) -> dict[str, float]:
        """CLARE's reward steps, at the end of each outer iteration only (``outer_ends``)."""
        cfg, n = self.config, self.config.reward_batch_size
        if self.iteration + 1 not in self.outer_ends:
            return {}
        z = self.weight_info["z"]
        metrics: dict[str, float] = {"outer_iteration": float(self.outer_ends.index(self.iteration + 1) + 1)}
        if cfg.reward_replay_samples > 0:  # this outer iteration's rollouts join the replay of every earlier one
            put = self.buffer.sample(cfg.reward_replay_samples, self.gen)
            self.reward_replay.add(put.observations, put.actions)
            metrics["reward_replay_size"] = float(len(self.reward_replay))
        for _ in range(cfg.reward_updates_per_iteration):
            if cfg.reward_replay_samples > 0:
                m_obs, m_act = self.reward_replay.sample(n, self.gen)  # [n, obs], [n, act]
            else:
                mb = self.buffer.sample(n, self.gen)
                m_obs, m_act = mb.observations, mb.actions
            jd = self._randint(self.d_obs.shape[0], n)
            je = self._randint(self.expert["observations"].shape[0], n)
            loss, m = clare_reward_loss(self.reward, m_obs, m_act, self.d_obs[jd], self.d_act[jd],
                                        self.weights[jd], self.expert["observations"][je],
                                        self.expert["actions"][je], z, cfg.reward.l2_coef)
            self.reward_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.reward_opt.step()
            metrics.update(m, reward_loss=float(loss.detach()))
        return metrics

    def extra_state(self) -> dict:
        return {"clare_weights": None if self.weights is None else self.weights.cpu(),
                "clare_weight_info": dict(self.weight_info), "clare_reward_replay": self.reward_replay.state_dict()}

    def load_extra_state(self, state: Mapping) -> None:
        w = state.get("clare_weights")
        self.weights = None if w is None else w.to(self.device)
        self.weight_info = dict(state.get("clare_weight_info", {}))
        if state.get("clare_reward_replay") is not None:
            self.reward_replay.load_state_dict(state["clare_reward_replay"], self.device)
