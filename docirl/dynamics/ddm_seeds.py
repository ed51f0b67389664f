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
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import torch

from docirl.dynamics.sampler import SamplerConfig, draw_sampler_noise, injected_noise_variance


class DDMSeedEnsemble:
    """J fitted ``DDM`` s on the same training data, as one dynamics model (module docstring)."""

    kind = "ddm_seeds"

    def __init__(self, members: Sequence[Any]):
        members = list(members)
        if len(members) < 2:
            raise ValueError(f"DDMSeedEnsemble: need at least 2 members, got {len(members)}")
        first = members[0]
        for j, m in enumerate(members[1:], start=1):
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
        y = torch.stack(ys)  # [J, M, B, obs_dim]
        return {"aleatoric": y.var(dim=1).mean(dim=(0, 2)),
                "epistemic": y.var(dim=0).mean(dim=(0, 2)),
                "aleatoric_bound": torch.full((b,), injected_noise_variance(scfg), device=self.device),
                "tsr_var": y.reshape(-1, b, self.obs_dim).var(dim=0).mean(dim=1)}
