"""Soft actor-critic (Haarnoja et al. 2018) with twin critics as one batched ensemble.

``SAC.update(batch)`` performs one critic, actor and temperature step and returns a metrics dict
(CORL habit). The reward is either a field of the batch (``batch["rewards"]``) or supplied by a
``reward_fn(obs, act, next_obs) -> [B]`` callable, which is how IRL plugs in a learned reward: the
true reward never has to be in the batch.

Critic target (correct form; CLARE's public code multiplies by ``done`` instead):
    y = r + γ (1 - terminal) [min_i Q̄_i(s', a') - α log π(a'|s')],  a' ~ π(·|s').
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass
from typing import Callable, Mapping, Optional

import torch
from torch import nn
from torch.nn import functional as F

from docirl.nets import VectorizedMLP, check_precision, mlp, precision_context

RewardFn = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


def _adam(params, lr: float) -> torch.optim.Adam:
    """Adam with the fused (single-kernel) step, chosen for SAC's update throughput on one CPU thread
    (``bench/sac_throughput.py``; docs/measurement-log.md#fused-adam)."""
    return torch.optim.Adam(params, lr=lr, fused=True)


def _use_fused(opt: torch.optim.Adam) -> None:
    """Set the fused step on ``opt``'s parameter groups (``load_state_dict`` copies the saved flags)."""
    for group in opt.param_groups:
        group["fused"], group["foreach"] = True, None


BOOTSTRAP_MASKS = ("1 - done", "done")
"""Accepted ``SACConfig.bootstrap`` masks."""


def bootstrap_mask(terminals: torch.Tensor, kind: str) -> torch.Tensor:
    """The factor of γV(s') in the critic target: ``1 - terminals`` or, for ``done``, ``terminals``."""
    return terminals if kind == "done" else 1.0 - terminals


@dataclass(frozen=True)
class SACConfig:
    """Hyper-parameters of soft actor-critic."""

    hidden: tuple[int, ...] = (256, 256)
    """Hidden widths of the actor and of each critic."""
    n_critics: int = 2
    """Number of Q networks; the target takes their minimum (twin Q for 2)."""
    actor_lr: float = 3e-4
    """Adam learning rate of the actor."""
    critic_lr: float = 3e-4
    """Adam learning rate of the critics."""
    alpha_lr: float = 3e-4
    """Adam learning rate of log α (automatic temperature)."""
    gamma: float = 0.99
    """Discount factor."""
    tau: float = 5e-3
    """Polyak rate of the target critics."""
    init_alpha: float = 1.0
    """Initial temperature α."""
    target_entropy_scale: float = 1.0
    """Target entropy = -scale · |A| (1.0 as in SAC, 0.5 in ML-IRL's configs)."""
    auto_alpha: bool = True
    """Tune α towards the target entropy; if False, α stays at ``init_alpha``."""
    bc_weight: float = 0.0
    """Weight of a behaviour-cloning term -log π(a_E|s_E) in the actor loss (CLARE uses 0.25)."""
    bootstrap: str = "1 - done"
    """Mask of the bootstrap term in the critic target: ``1 - done`` (correct: y = r + γ(1 - done)V(s')),
    or ``done`` (y = r + γ·done·V(s'), the target of CLARE's public code, for its labelled variant
    only: on model rollouts that never terminate it drops the bootstrap, a one-step critic)."""
    batch_size: int = 256
    """Minibatch size used by training loops built on this agent."""
    precision: str = "fp32"
    """Matmul precision of the forward passes in ``update``: ``fp32``, or ``bf16`` (autocast: matmuls
    in bfloat16; weights, gradients, optimiser state and the log-probability / loss arithmetic stay
    float32). Evaluation and rollouts (``act``, ``actor.sample`` outside ``update``) stay float32."""

    def __post_init__(self) -> None:
        check_precision(self.precision, f"{type(self).__name__}.precision")
        if self.bootstrap not in BOOTSTRAP_MASKS:
            raise ValueError(f"{type(self).__name__}.bootstrap must be one of {BOOTSTRAP_MASKS}, got {self.bootstrap!r}")


class TanhGaussianActor(nn.Module):
    """π(a|s) = tanh(N(μ(s), σ(s))), with the change-of-variables log-probability."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...] = (256, 256)):
        super().__init__()
        self.obs_dim, self.act_dim, self.hidden = obs_dim, act_dim, tuple(hidden)
        self.trunk = mlp(obs_dim, 2 * act_dim, hidden)

    def distribution(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        # obs [B, obs_dim] -> mean, log_std [B, act_dim] (float32 also under bf16 autocast)
        mean, log_std = self.trunk(obs).float().chunk(2, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Reparameterised sample ``a [B, A]`` and its log-probability ``[B]``."""
        mean, log_std = self.distribution(obs)
        std = log_std.exp()
        u = mean + std * torch.randn_like(mean)
        action = torch.tanh(u)
        log_prob = _gaussian_log_prob(u, mean, log_std) - _tanh_log_det(u)
        return action, log_prob

    def log_prob(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """log π(a|s) for given actions in (-1, 1) (used by behaviour cloning)."""
        mean, log_std = self.distribution(obs)
        a = action.clamp(-1 + 1e-6, 1 - 1e-6)
        u = torch.atanh(a)
        return _gaussian_log_prob(u, mean, log_std) - _tanh_log_det(u)

    @torch.no_grad()
    def act(self, obs: torch.Tensor, deterministic: bool = True) -> torch.Tensor:
        """Deterministic action tanh(μ(s)) or a stochastic sample."""
        if deterministic:
            return torch.tanh(self.distribution(obs)[0])
        return self.sample(obs)[0]

    def config(self) -> dict:
        return {"obs_dim": self.obs_dim, "act_dim": self.act_dim, "hidden": list(self.hidden)}


def _gaussian_log_prob(u: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    z = (u - mean) * torch.exp(-log_std)
    return (-0.5 * z.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)


def _tanh_log_det(u: torch.Tensor) -> torch.Tensor:
    # log |d tanh(u)/du| = log(1 - tanh(u)^2), numerically stable form.
    return (2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))).sum(-1)


class SAC:
    """Soft actor-critic agent. Actions live in [-1, 1]^A (scale to the env outside)."""

    def __init__(self, obs_dim: int, act_dim: int, config: SACConfig = SACConfig(), device="cpu"):
        self.obs_dim, self.act_dim, self.config, self.device = obs_dim, act_dim, config, torch.device(device)
        c = config
        self.actor = TanhGaussianActor(obs_dim, act_dim, c.hidden).to(self.device)
        self.critic = VectorizedMLP(obs_dim + act_dim, 1, c.hidden, c.n_critics).to(self.device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_alpha = torch.tensor(math.log(c.init_alpha), device=self.device, requires_grad=True)
        self.target_entropy = -c.target_entropy_scale * act_dim
        self.actor_opt = _adam(self.actor.parameters(), c.actor_lr)
        self.critic_opt = _adam(self.critic.parameters(), c.critic_lr)
        self.alpha_opt = _adam([self.log_alpha], c.alpha_lr)
        self.num_updates = 0

    @property
    def alpha(self) -> torch.Tensor:
        return self.log_alpha.detach().exp()

    def _forward_precision(self):
        """The autocast context of ``config.precision`` on this agent's device (see ``SACConfig``)."""
        return precision_context(self.device, self.config.precision)

    def q_values(self, obs: torch.Tensor, act: torch.Tensor, target: bool = False) -> torch.Tensor:
        """Q_i(s, a) for every critic: ``[n_critics, B]``."""
        net = self.critic_target if target else self.critic
        return net(torch.cat([obs, act], dim=-1)).squeeze(-1).float()

    def critic_target_values(
        self, rewards: torch.Tensor, next_obs: torch.Tensor, terminals: torch.Tensor
    ) -> torch.Tensor:
        """Bellman target y = r + γ(1 - terminal)(min_i Q̄_i(s',a') - α log π(a'|s')): ``[B]``."""
        with torch.no_grad():
            next_act, next_logp = self.actor.sample(next_obs)
            next_q = self.q_values(next_obs, next_act, target=True).min(dim=0).values
            soft_v = next_q - self.alpha * next_logp
            return rewards + self.config.gamma * bootstrap_mask(terminals, self.config.bootstrap) * soft_v

    def update(
        self,
        batch: Mapping[str, torch.Tensor],
        reward_fn: Optional[RewardFn] = None,
        expert_batch: Optional[Mapping[str, torch.Tensor]] = None,
        term_grad_norms: bool = False,
    ) -> dict[str, float]:
        """One SAC step on ``batch`` (keys observations, actions, next_observations, terminals and
        rewards unless ``reward_fn`` is given). ``expert_batch`` feeds the optional BC term.

        ``term_grad_norms``: also return the L2 norm of each actor-loss term's gradient over the actor's
        parameters (``grad_entropy`` of α·log π, ``grad_q`` of -Q, ``grad_bc`` of the weighted BC term),
        from the same graph before the step: a diagnostic that draws nothing and changes no number."""
        if self.config.bc_weight > 0 and expert_batch is None:
            raise ValueError("SAC.update: bc_weight > 0 needs an expert_batch")
        obs, act = batch["observations"], batch["actions"]
        next_obs, terminals = batch["next_observations"], batch["terminals"].float()
        if reward_fn is not None:
            with torch.no_grad():
                rewards = reward_fn(obs, act, next_obs).reshape(-1)
        elif "rewards" in batch:
            rewards = batch["rewards"].reshape(-1)
        else:
            raise KeyError("SAC.update: batch has no 'rewards' and no reward_fn was given")

        # Critic step.
        with self._forward_precision():
            target = self.critic_target_values(rewards, next_obs, terminals)  # [B]
            q = self.q_values(obs, act)  # [n_critics, B]
            critic_loss = (q - target.unsqueeze(0)).pow(2).mean(dim=1).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        # Actor step (critics frozen for this pass).
        self.critic.requires_grad_(False)
        with self._forward_precision():
            new_act, logp = self.actor.sample(obs)
            q_new = self.q_values(obs, new_act).min(dim=0).values
            actor_loss = (self.alpha * logp - q_new).mean()
            bc_loss = torch.zeros((), device=self.device)
            if self.config.bc_weight > 0:
                bc_loss = -self.actor.log_prob(expert_batch["observations"], expert_batch["actions"]).mean()
                actor_loss = actor_loss + self.config.bc_weight * bc_loss
        grads = {}
        if term_grad_norms:
            params = [p for p in self.actor.parameters() if p.requires_grad]
            terms = {"grad_entropy": (self.alpha * logp).mean(), "grad_q": -q_new.mean()}
            if self.config.bc_weight > 0:
                terms["grad_bc"] = self.config.bc_weight * bc_loss
            for name, term in terms.items():
                g = torch.autograd.grad(term, params, retain_graph=True, allow_unused=True)
                grads[name] = float(torch.sqrt(sum((x.float() ** 2).sum() for x in g if x is not None)))
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        self.critic.requires_grad_(True)

        # Temperature step.
        alpha_loss = torch.zeros(())
        if self.config.auto_alpha:
            alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()

        # Polyak averaging of the target critics.
        with torch.no_grad():
            torch._foreach_lerp_(
                list(self.critic_target.parameters()), list(self.critic.parameters()), self.config.tau
            )
        self.num_updates += 1
        return {
            "critic_loss": float(critic_loss.detach()),
            "actor_loss": float(actor_loss.detach()),
            "alpha_loss": float(alpha_loss.detach()),
            "alpha": float(self.alpha),
            "entropy": float(-logp.detach().mean()),
            "q_mean": float(q.detach().mean()),
            "bc_loss": float(bc_loss.detach()),
            "reward_mean": float(rewards.mean()),
            **grads,
        }

    @torch.no_grad()
    def act(self, obs, deterministic: bool = True):
        """Numpy in, numpy out; accepts a single observation or a batch."""
        import numpy as np

        x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        single = x.dim() == 1
        a = self.actor.act(x.unsqueeze(0) if single else x, deterministic=deterministic)
        a = a.cpu().numpy()
        return a[0] if single else a

    # ---- checkpointing ------------------------------------------------------------------
    def state_dict(self) -> dict:
        """A deep copy (no tensor is shared with the live agent or its optimisers)."""
        return copy.deepcopy({
            "config": asdict(self.config),
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "log_alpha": self.log_alpha.detach().clone(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "alpha_opt": self.alpha_opt.state_dict(),
            "num_updates": self.num_updates,
        })

    def load_state_dict(self, state: Mapping) -> None:
        if state["obs_dim"] != self.obs_dim or state["act_dim"] != self.act_dim:
            raise ValueError(
                f"SAC checkpoint is for obs_dim={state['obs_dim']}, act_dim={state['act_dim']}, "
                f"agent has {self.obs_dim}, {self.act_dim}"
            )
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
        for opt in (self.actor_opt, self.critic_opt, self.alpha_opt):
            _use_fused(opt)  # checkpoints written before the fused optimisers load as fused too
        self.num_updates = int(state["num_updates"])
