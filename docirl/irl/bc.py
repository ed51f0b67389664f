"""Behaviour cloning of the expert demonstrations: the imitation baseline of Table II.

The policy is the SAC actor every IRL method learns (``docirl.rl.sac.TanhGaussianActor``, the same
hidden widths), fit by maximum likelihood on the expert pairs (s_E, a_E), no reward, no model, no
critic:  min_π  E_(s,a)~D_E [ -log π(a | s) ],  the BC term of CLARE's and docirl's SAC alone.
``BCConfig.iterations`` x ``updates_per_iteration`` Adam steps on minibatches drawn with the run's
generator; the runner (``docirl.experiments.runs``) evaluates, checkpoints and resumes it as it does
the IRL learners (``iteration``, ``step``, ``state_dict``, ``load_state_dict``, ``act``).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Mapping

import numpy as np
import torch

from docirl.data.transitions import Transitions
from docirl.dynamics.base import check_transitions
from docirl.rl.sac import TanhGaussianActor


@dataclass(frozen=True)
class BCConfig:
    """Behaviour cloning's settings."""

    iterations: int = 100
    """Outer iterations (the runner evaluates and checkpoints between them)."""
    updates_per_iteration: int = 400
    """Gradient steps per iteration (the budget's SAC updates per iteration, so BC gets as many
    actor steps as ML-IRL's SAC)."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden widths of the policy (the budget's SAC actor)."""
    lr: float = 3e-4
    """Adam learning rate (SAC's actor learning rate)."""
    batch_size: int = 256
    """Expert pairs per step (the budget's SAC batch)."""

    def __post_init__(self) -> None:
        for name in ("iterations", "updates_per_iteration", "batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"BCConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.lr <= 0:
            raise ValueError(f"BCConfig.lr must be > 0, got {self.lr}")


class BehaviourCloning:
    """Behaviour cloning of ``expert`` (``data`` and ``model`` are accepted for the runner's common
    signature and unused: BC reads the demonstrations' states and actions only, never a reward)."""

    name = "bc"
    reward = None
    """BC learns no reward (the runner's reward correlations are NaN for it)."""
    model = None

    def __init__(self, data: Transitions, expert: Transitions, model, task: str, config: BCConfig, seed: int = 0,
                 device: torch.device | str = "cpu"):
        check_transitions(expert, "expert")
        self.config, self.task, self.seed = config, task, int(seed)
        self.device = torch.device(device)
        self.obs = torch.as_tensor(expert.observations, dtype=torch.float32, device=self.device)  # [N, ds]
        self.act_target = torch.as_tensor(expert.actions, dtype=torch.float32, device=self.device)  # [N, da]
        torch.manual_seed(self.seed)
        self.gen = torch.Generator(device=self.device).manual_seed(self.seed + 1)
        self.actor = TanhGaussianActor(expert.obs_dim, expert.act_dim, config.hidden).to(self.device)
        self.opt = torch.optim.Adam(self.actor.parameters(), lr=config.lr)
        self.iteration = 0

    @property
    def policy(self) -> TanhGaussianActor:
        """The learned policy network (what ``policy.pt`` saves)."""
        return self.actor

    def step(self) -> dict[str, float]:
        """One iteration: ``updates_per_iteration`` steps of -log π(a_E|s_E); its metrics row."""
        t0 = time.perf_counter()
        losses = []
        n = self.obs.shape[0]
        for _ in range(self.config.updates_per_iteration):
            idx = torch.randint(n, (self.config.batch_size,), generator=self.gen, device=self.gen.device).to(self.device)
            loss = -self.actor.log_prob(self.obs[idx], self.act_target[idx]).mean()
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            self.opt.step()
            losses.append(float(loss.detach()))
        self.iteration += 1
        return {"iteration": self.iteration, "bc_loss": float(np.mean(losses)), "time_sac": time.perf_counter() - t0}

    @torch.no_grad()
    def act(self, obs, deterministic: bool = True):
        """Numpy in, numpy out (a single observation or a batch): tanh(μ(s)) when ``deterministic``."""
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        single = x.dim() == 1
        a = self.actor.act(x.unsqueeze(0) if single else x, deterministic=deterministic).cpu().numpy()
        return a[0] if single else a

    def state_dict(self, include_buffer: bool = True) -> dict:
        """Everything a resume needs (``include_buffer`` is accepted for the runner; BC has no buffer)."""
        return {"name": self.name, "iteration": self.iteration, "config": asdict(self.config),
                "actor": {k: v.clone() for k, v in self.actor.state_dict().items()},
                "opt": self.opt.state_dict(), "gen": self.gen.get_state(), "torch_rng": torch.get_rng_state()}

    def load_state_dict(self, state: Mapping) -> None:
        if state.get("name") != self.name:
            raise ValueError(f"BehaviourCloning.load_state_dict: a checkpoint of {state.get('name')!r}, not of BC")
        self.actor.load_state_dict(state["actor"])
        self.opt.load_state_dict(state["opt"])
        self.gen.set_state(state["gen"])
        torch.set_rng_state(state["torch_rng"])
        self.iteration = int(state["iteration"])
