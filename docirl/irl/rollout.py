"""Branched model rollouts (MBPO/MOPO style) and the model replay buffer of offline IRL.

``branched_rollout`` starts B branches at given states, steps each with the stochastic policy
a ~ π(·|s) and one model sample s' ~ T̂(·|s, a) for up to ``horizon`` steps, and stops a branch
when the task's termination function fires at s' (the terminal transition is kept, marked
``terminals = 1``). Next states that are not finite are dropped and end their branch. Every kept
transition carries the per-transition terms of a ``terms_fn(obs, act) -> {"penalty", ...}``
(the conservative penalty of Eq. 8 and its parts), computed at (s, a) when the transition is made.

The same routine with ``terms_fn=None`` rolls out the agent-side trajectories of the ML-IRL reward
update: the current policy in the model from the expert trajectories' initial states for L steps.
All randomness (actions and model samples) comes from one explicit ``torch.Generator``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Mapping, Optional

import torch

from docirl.rl.sac import LOG_STD_MAX, LOG_STD_MIN, TanhGaussianActor

TermsFn = Callable[[torch.Tensor, torch.Tensor], Mapping[str, torch.Tensor]]
DoneFn = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]
BATCH_FIELDS = ("observations", "actions", "next_observations", "terminals", "penalty")


@dataclass
class RolloutBatch:
    """Model transitions as tensors; ``extras`` holds further per-transition terms (u, z, step)."""

    observations: torch.Tensor  # [N, obs_dim]
    actions: torch.Tensor  # [N, act_dim]
    next_observations: torch.Tensor  # [N, obs_dim]
    terminals: torch.Tensor  # [N] float, 1 where the termination function fired
    penalty: torch.Tensor  # [N] subtracted from r_θ in the Bellman target (0 without penalty)
    extras: dict[str, torch.Tensor] = field(default_factory=dict)  # each [N]

    def __len__(self) -> int:
        return self.observations.shape[0]

    def index(self, idx: torch.Tensor) -> "RolloutBatch":
        return RolloutBatch(*(getattr(self, k)[idx] for k in BATCH_FIELDS),
                            extras={k: v[idx] for k, v in self.extras.items()})

    @staticmethod
    def cat(parts: list["RolloutBatch"]) -> "RolloutBatch":
        if not parts:
            raise ValueError("RolloutBatch.cat: no parts given")
        keys = set(parts[0].extras)
        if any(set(p.extras) != keys for p in parts):
            raise ValueError("RolloutBatch.cat: parts have different extras")
        return RolloutBatch(*(torch.cat([getattr(p, k) for p in parts]) for k in BATCH_FIELDS),
                            extras={k: torch.cat([p.extras[k] for p in parts]) for k in sorted(keys)})

    def to_dict(self) -> dict[str, torch.Tensor]:
        return {**{k: getattr(self, k).cpu() for k in BATCH_FIELDS},
                **{f"extra.{k}": v.cpu() for k, v in self.extras.items()}}

    @staticmethod
    def from_dict(d: Mapping[str, torch.Tensor], device: torch.device | str = "cpu") -> "RolloutBatch":
        missing = [k for k in BATCH_FIELDS if k not in d]
        if missing:
            raise KeyError(f"RolloutBatch.from_dict: missing fields {missing}")
        return RolloutBatch(*(d[k].to(device) for k in BATCH_FIELDS),
                            extras={k[6:]: v.to(device) for k, v in d.items() if k.startswith("extra.")})


@torch.no_grad()
def sample_actions(actor: TanhGaussianActor, obs: torch.Tensor,
                   generator: Optional[torch.Generator]) -> torch.Tensor:
    """a = tanh(μ(s) + σ(s) ε), ε ~ N(0, I) drawn from ``generator``: ``[B, act_dim]``."""
    mean, log_std = actor.distribution(obs)  # [B, A] each
    log_std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
    device = generator.device if generator is not None else mean.device
    eps = torch.randn(mean.shape, generator=generator, device=device).to(mean.device, mean.dtype)
    return torch.tanh(mean + log_std.exp() * eps)


@torch.no_grad()
def branched_rollout(model, actor: TanhGaussianActor, start_obs: torch.Tensor, horizon: int,
                     done_fn: DoneFn, generator: Optional[torch.Generator] = None,
                     terms_fn: Optional[TermsFn] = None) -> tuple[RolloutBatch, dict[str, float]]:
    """Roll out ``start_obs [B, obs_dim]`` for up to ``horizon`` steps in ``model``.

    ``model`` implements ``sample(obs, act, n=1, generator) -> [1, B, obs_dim]``; ``done_fn`` is
    the task's vectorised termination function on torch tensors. Returns the kept transitions
    (``extras["step"]`` is the step index within the branch, plus every term of ``terms_fn``
    other than ``penalty``) and statistics (``rollout_transitions``, ``rollout_mean_length``,
    ``rollout_terminal_frac``, ``rollout_nonfinite``).
    """
    if horizon < 1:
        raise ValueError(f"branched_rollout: horizon must be >= 1, got {horizon}")
    if start_obs.dim() != 2:
        raise ValueError(f"branched_rollout: start_obs must be [B, obs_dim], got {tuple(start_obs.shape)}")
    n_start = start_obs.shape[0]
    obs, parts, n_nonfinite = start_obs, [], 0
    for step in range(horizon):
        if obs.shape[0] == 0:
            break
        act = sample_actions(actor, obs, generator)  # [b, A]
        nxt = model.sample(obs, act, n=1, generator=generator)[0].to(obs.device, obs.dtype)  # [b, obs]
        finite = torch.isfinite(nxt).all(dim=-1)  # [b]
        n_nonfinite += int((~finite).sum())
        done = torch.as_tensor(done_fn(obs, act, nxt), device=obs.device).bool() & finite  # [b]
        terms = dict(terms_fn(obs, act)) if terms_fn is not None else {}
        penalty = terms.pop("penalty", torch.zeros(obs.shape[0], device=obs.device))
        keep = finite
        extras = {k: v.to(obs.device).float()[keep] for k, v in terms.items()}
        extras["step"] = torch.full((int(keep.sum()),), float(step), device=obs.device)
        parts.append(RolloutBatch(obs[keep], act[keep], nxt[keep], done[keep].float(),
                                  penalty.to(obs.device).float()[keep], extras))
        obs = nxt[finite & ~done]
    batch = RolloutBatch.cat(parts)
    n = len(batch)
    stats = {"rollout_transitions": float(n), "rollout_mean_length": n / max(n_start, 1),
             "rollout_terminal_frac": float(batch.terminals.mean()) if n else 0.0,
             "rollout_nonfinite": float(n_nonfinite)}
    return batch, stats


class ModelBuffer:
    """The rollouts of the last ``keep_iterations`` iterations (ML-IRL: 5); uniform sampling."""

    def __init__(self, keep_iterations: int):
        if keep_iterations < 1:
            raise ValueError(f"ModelBuffer: keep_iterations must be >= 1, got {keep_iterations}")
        self.keep_iterations = int(keep_iterations)
        self._parts: deque[RolloutBatch] = deque(maxlen=self.keep_iterations)
        self._all: Optional[RolloutBatch] = None

    def __len__(self) -> int:
        return 0 if self._all is None else len(self._all)

    def add(self, batch: RolloutBatch) -> None:
        """Append one iteration's rollouts; the oldest iteration beyond ``keep_iterations`` drops."""
        self._parts.append(batch)
        self._all = RolloutBatch.cat(list(self._parts))

    @property
    def data(self) -> RolloutBatch:
        if self._all is None or len(self._all) == 0:
            raise RuntimeError("ModelBuffer: the buffer is empty (no rollouts added yet)")
        return self._all

    def sample(self, n: int, generator: Optional[torch.Generator] = None) -> RolloutBatch:
        """``n`` transitions drawn uniformly with replacement."""
        data = self.data
        device = generator.device if generator is not None else data.observations.device
        idx = torch.randint(len(data), (n,), generator=generator, device=device)
        return data.index(idx.to(data.observations.device))

    def state_dict(self) -> dict:
        return {"keep_iterations": self.keep_iterations, "parts": [p.to_dict() for p in self._parts]}

    def load_state_dict(self, state: Mapping, device: torch.device | str = "cpu") -> None:
        if int(state["keep_iterations"]) != self.keep_iterations:
            raise ValueError(f"ModelBuffer checkpoint keeps {state['keep_iterations']} iterations, "
                             f"this buffer keeps {self.keep_iterations}")
        self._parts.clear()
        for p in state["parts"]:
            self._parts.append(RolloutBatch.from_dict(p, device))
        self._all = RolloutBatch.cat(list(self._parts)) if self._parts else None
