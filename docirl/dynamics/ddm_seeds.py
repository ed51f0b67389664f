"""The spread across independently trained DDMs as an epistemic term: a labelled variant beside the
paper's Bayesian layers (Eq. 7), not the paper's method.

Deep ensembles are what the field uses for the epistemic uncertainty of a learned model when a
weight posterior is hard to get right; for diffusion models that means several denoisers trained
from independent initialisations and minibatch streams on the same data. ``DDMSeedEnsemble`` holds
J such DDMs (same training split, so the same normalisers) and reports the terms of
``DDM.uncertainty`` with the members in place of the posterior draws:

* ``epistemic``: mean_m Var_j y[j, m], the members' spread with the sampler noise eps_m common to
  all members (so only the weights differ), in z-scored target units;
* ``aleatoric``: mean_j Var_m y[j, m], each member's own sampler spread;
* ``tsr_var``: Var[s'] pooled over all J M samples (TSR's input, Eq. 9); ``aleatoric_bound`` as
  the DDM's.

Bayesian members predict with their posterior-mean weights here, so the spread is the members'
alone. ``sample`` draws each row from a member chosen uniformly at random (like the ensemble's
random elite).

Two ways to get one: ``DDMSeedEnsemble.from_members`` over DDMs fit elsewhere (notebook 03 reuses
Table I's plain DDM as member 0), or ``DDMSeedEnsemble(obs_dim, act_dim, DDMSeedsConfig, device)``
with ``fit`` / ``save`` / ``load`` like every dynamics model (kind ``ddm_seeds`` in
``docirl.paper.store``; the IRL variant ``ours-seeds`` rolls out in it). Member k is initialised
with seed ``config.seed + 1000 k``.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Optional, Sequence

import torch

from docirl.dynamics.base import MODEL_JSON
from docirl.dynamics.ddm import DDM, DDMConfig, grid_uncertainty
from docirl.dynamics.sampler import SamplerConfig, draw_sampler_noise
from docirl.utils import atomic_write_json, read_json

MEMBER_SEED_STRIDE = 1000
"""Member k's initialisation seed is ``seed + MEMBER_SEED_STRIDE * k``."""


@dataclass(frozen=True)
class DDMSeedsConfig:
    """A seed ensemble of DDMs."""

    members: int = 3
    """Number of independently initialised DDMs (J >= 2)."""
    seed: int = 0
    """Member 0's seed; member k uses ``seed + 1000 k``."""
    member: DDMConfig = field(default_factory=lambda: DDMConfig(bayesian=False))
    """Config of every member (its own ``seed`` is replaced per member); plain by default."""

    def __post_init__(self) -> None:
        if self.members < 2:
            raise ValueError(f"DDMSeedsConfig.members must be >= 2, got {self.members}")
        if isinstance(self.member, dict):  # from a saved model.json
            object.__setattr__(self, "member", DDMConfig(**self.member))

    def member_config(self, k: int) -> DDMConfig:
        return replace(self.member, seed=self.seed + MEMBER_SEED_STRIDE * k)


class DDMSeedEnsemble:
    """J ``DDM`` s on the same training data, as one dynamics model (module docstring)."""

    kind = "ddm_seeds"

    def __init__(self, obs_dim: int, act_dim: int, config: DDMSeedsConfig = DDMSeedsConfig(),
                 device: torch.device | str = "cpu"):
        self.config_all = config
        self._set_members([DDM(obs_dim, act_dim, config.member_config(k), device) for k in range(config.members)],
                          check=False)

    @classmethod
    def from_members(cls, members: Sequence[Any]) -> "DDMSeedEnsemble":
        """The ensemble of DDMs fit elsewhere (they must share one training split)."""
        members = list(members)
        self = cls.__new__(cls)
        self._set_members(members, check=True)  # raises for fewer than 2 members
        self.config_all = DDMSeedsConfig(members=len(members), seed=members[0].config.seed, member=members[0].config)
        return self

    def _set_members(self, members: list, check: bool) -> None:
        if len(members) < 2:
            raise ValueError(f"DDMSeedEnsemble: need at least 2 members, got {len(members)}")
        first = members[0]
        for j, m in enumerate(members[1:] if check else [], start=1):
            if (m.obs_dim, m.act_dim) != (first.obs_dim, first.act_dim):
                raise ValueError(f"DDMSeedEnsemble: member {j} has dims {(m.obs_dim, m.act_dim)}, "
                                 f"member 0 {(first.obs_dim, first.act_dim)}")
            if m.norm is None or first.norm is None or m.norm.to_dict() != first.norm.to_dict():
                raise ValueError(f"DDMSeedEnsemble: member {j} was not fit on member 0's training data "
                                 "(its normalisers differ); the members must share one train split")
        self.members = members
        self.obs_dim, self.act_dim, self.device = first.obs_dim, first.act_dim, first.device
        self.config = first.config  # K, M defaults and the sampler settings of member 0
        self.variance_sampler_cfg = first.variance_sampler_cfg

    def __len__(self) -> int:
        return len(self.members)

    @property
    def steps_done(self) -> int:
        return sum(m.steps_done for m in self.members)

    def fit(self, train, heldout=None, steps: Optional[int] = None, progress: bool = True) -> dict[str, list]:
        """Fit every member on ``train`` (same data, own initialisation and minibatch stream); the
        history is member 0's, plus each member's last held-out metrics as ``member<k>_<metric>``."""
        histories = [m.fit(train, heldout, steps=steps, progress=progress) for m in self.members]
        out = dict(histories[0])
        for k, h in enumerate(histories):
            for key, values in h.items():
                if key.startswith("heldout_") and values:
                    out[f"member{k}_{key}"] = [values[-1]]
        return out

    @torch.no_grad()
    def evaluate(self, data, rows: Optional[int] = None, seed: int = 0) -> dict[str, float]:
        """Member 0's held-out metrics (``DDM.evaluate``)."""
        return self.members[0].evaluate(data, rows, seed)

    def save(self, directory: str) -> None:
        """Each member in ``member<k>/``, then ``model.json`` (its presence marks a finished model)."""
        for k, m in enumerate(self.members):
            m.save(os.path.join(directory, f"member{k}"))
        atomic_write_json({"kind": self.kind, "config": asdict(self.config_all),
                           "obs_dim": self.obs_dim, "act_dim": self.act_dim},
                          os.path.join(directory, MODEL_JSON))

    @classmethod
    def load(cls, directory: str, device: torch.device | str = "cpu") -> "DDMSeedEnsemble":
        meta = read_json(os.path.join(directory, MODEL_JSON), "a saved ddm_seeds model's model.json",
                         keys=("kind", "config"))
        if meta["kind"] != cls.kind:
            raise ValueError(f"{os.path.join(directory, MODEL_JSON)} holds a {meta['kind']!r} model, expected {cls.kind!r}")
        config = DDMSeedsConfig(**meta["config"])
        self = cls.__new__(cls)
        self.config_all = config
        self._set_members([DDM.load(os.path.join(directory, f"member{k}"), device) for k in range(config.members)],
                          check=True)
        return self

    @torch.no_grad()
    def sample(self, obs: Any, act: Any, n: int = 1, generator: Optional[torch.Generator] = None) -> torch.Tensor:
        """``[n, B, obs_dim]`` next states, each row from a uniformly chosen member."""
        outs = torch.stack([m.sample(obs, act, n=n, generator=generator) for m in self.members])  # [J, n, B, d]
        device = generator.device if generator is not None else outs.device
        pick = torch.randint(len(self.members), outs.shape[1:3], generator=generator, device=device).to(outs.device)
        return torch.gather(outs, 0, pick[None, :, :, None].expand(1, *outs.shape[1:]))[0]

    @torch.no_grad()
    def uncertainty(self, obs: Any, act: Any, K: Optional[int] = None, M: Optional[int] = None,
                    generator: Optional[torch.Generator] = None,
                    sampler: Optional[SamplerConfig] = None) -> dict[str, torch.Tensor]:
        """Per-input terms ``[B]`` (module docstring); ``K`` is accepted and ignored (the members are
        the draws), ``M`` sampler-noise draws per member (default: member 0's ``uncertainty_M``)."""
        first = self.members[0]
        M = first.config.uncertainty_M if M is None else int(M)
        if M < 2:
            raise ValueError(f"DDMSeedEnsemble.uncertainty: need M >= 2, got M={M}")
        o, a = first._inputs(obs, act)
        b = o.shape[0]
        cond = first.norm.inputs(o, a).repeat(M, 1)  # [M*B, c]: the members share the normalisers
        gen = generator if generator is not None else first._gen
        scfg = sampler or self.variance_sampler_cfg
        noise = draw_sampler_noise((M * b, self.obs_dim), scfg.steps, gen, self.device)
        ys = []
        for m in self.members:
            with m.predictor.net.mean_weights():
                ys.append(m._sample_z(cond, gen, noise, scfg).reshape(M, b, self.obs_dim))
        return grid_uncertainty(torch.stack(ys), scfg)  # [J, M, B, obs_dim]: the members as the K draws
