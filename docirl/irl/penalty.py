"""The conservative penalty of model transitions, from a dynamics model's ``uncertainty`` dict.

Sign convention (paper Eq. 8, MOPO): the Bellman target of a *model* transition is

    y = r_θ(s, a) - penalty(s, a) + γ (1 - done) V(s'),    penalty = δ U(s, a) + η Z(s, a),

so a larger penalty always lowers the target by exactly that amount. Real (dataset) transitions
get penalty 0. Kinds:

* ensemble (MOPO's heuristics, as in the public Offline ML-IRL code): ``mopo_max_sigma`` (max_i ||σ_i||_2, MOPO's default),
  ``ensemble_var`` (mean_d[mean_i σ²_{i,d} + Var_i μ_{i,d}]) or ``ensemble_std`` (its sqrt);
  penalty = λ u with λ = ``coef``;
* ``ddm`` (Eq. 8): U = U_aleatoric + U_epistemic (the keys in ``u_keys``; DDM's per-sample
  ``aleatoric`` and ``epistemic``), penalty = δ U + η Z, δ = ``coef``, η = ``tsr_coef``, with
  Z from TSR (Eq. 9) on the model's ``tsr_var`` in one of two orientations:
  ``literal`` Z = exp(-Var[s']) exactly as Eq. 8-9 are printed (subtracting η Z then penalises
  the *most stable* transitions hardest), or ``stability`` Z = 1 - exp(-Var[s']) (penalises
  variance, as the text intends; see ``docirl.uncertainty``);
* ``none``: no penalty (CLARE's conservatism lives in its reward weights).

Optionally U is divided by its mean over the offline data (``u_scale="data_mean"``), which makes
δ unit-free, and likewise Z (``z_scale="data_mean"``, η unit-free); the scales are computed once
per run and kept in the learner's state. With both, the mean penalty on the offline data is δ + η
in units of the reward: ``docirl.irl.methods.ddm_penalty_coefficients`` sets them by that rule.

**Survival bias.** On tasks that terminate, a model transition whose penalised reward r_θ - penalty
is negative is worth less than ending the episode, so SAC learns to fall. ``reward_floor`` caps
how far the penalty may lower a reward: r̃ = max(r_θ - penalty, min(r_θ, floor)) (Eq. 8 with the
penalty clipped; ``None`` is Eq. 8 as printed). With floor 0 and a non-negative reward (the
sigmoid output) no transition is worth less than terminating, and a reward already below the floor
is left as it is (the penalty never raises a reward).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional

import torch

from docirl.uncertainty import TSR_KINDS, tsr

ENSEMBLE_KINDS = ("mopo_max_sigma", "ensemble_var", "ensemble_std")
PENALTY_KINDS = ENSEMBLE_KINDS + ("ddm", "none")
# accepted key spellings of each ensemble heuristic in a model's uncertainty dict
_ENSEMBLE_KEYS = {"mopo_max_sigma": ("mopo_max_sigma", "mopo_max_std"),
                  "ensemble_var": ("ensemble_var",), "ensemble_std": ("ensemble_std",)}


@dataclass(frozen=True)
class PenaltyConfig:
    """Which uncertainty enters the Bellman target and how strongly."""

    kind: str = "mopo_max_sigma"
    """One of ``mopo_max_sigma``, ``ensemble_var``, ``ensemble_std``, ``ddm``, ``none``."""
    coef: float = 1.0
    """λ for the ensemble kinds, δ (weight of U) for ``ddm``."""
    tsr_coef: float = 0.0
    """η, the weight of the TSR term Z (``ddm`` only; 0 disables TSR)."""
    tsr: str = "stability"
    """TSR orientation: ``stability`` (1 - exp(-Var)) or ``literal`` (exp(-Var), Eq. 9 as printed)."""
    u_keys: tuple[str, ...] = ("aleatoric", "epistemic")
    """Uncertainty keys summed into U for ``ddm`` (U = U_aleatoric + U_epistemic)."""
    tsr_key: str = "tsr_var"
    """Key of Var[s'] (the TSR input) in the uncertainty dict."""
    u_scale: str = "none"
    """``none`` or ``data_mean`` (U divided by its mean on the offline data, computed once)."""
    z_scale: str = "none"
    """``none`` or ``data_mean`` (Z divided by its mean on the offline data, computed once)."""
    reward_floor: Optional[float] = None
    """The penalty lowers no reward below this (None: unclipped, Eq. 8 as printed); 0 on
    terminating tasks removes the survival bias (module docstring)."""

    def __post_init__(self) -> None:
        if self.kind not in PENALTY_KINDS:
            raise ValueError(f"PenaltyConfig.kind must be one of {PENALTY_KINDS}, got {self.kind!r}")
        if self.tsr not in TSR_KINDS:
            raise ValueError(f"PenaltyConfig.tsr must be one of {TSR_KINDS}, got {self.tsr!r}")
        for name in ("u_scale", "z_scale"):
            if getattr(self, name) not in ("none", "data_mean"):
                raise ValueError(f"PenaltyConfig.{name} must be 'none' or 'data_mean', got {getattr(self, name)!r}")
        if self.coef < 0 or self.tsr_coef < 0:
            raise ValueError(f"PenaltyConfig: coef and tsr_coef must be >= 0, got {self.coef}, {self.tsr_coef}")
        if self.tsr_coef > 0 and self.kind != "ddm":
            raise ValueError(f"PenaltyConfig: TSR (tsr_coef > 0) needs kind='ddm', got {self.kind!r}")

    @property
    def active(self) -> bool:
        """Whether any term is computed (a model's ``uncertainty`` is needed)."""
        return self.kind != "none" and (self.coef > 0 or self.tsr_coef > 0)


def _lookup(unc: Mapping[str, torch.Tensor], keys: tuple[str, ...], what: str) -> torch.Tensor:
    for k in keys:
        if k in unc:
            return unc[k]
    raise KeyError(f"penalty {what!r} needs one of the uncertainty keys {list(keys)}; "
                   f"the model returned {sorted(unc)}")


def uncertainty_u(unc: Mapping[str, torch.Tensor], config: PenaltyConfig) -> torch.Tensor:
    """The (unscaled) uncertainty u / U ``[B]`` the config penalises with ``coef``."""
    if config.kind in ENSEMBLE_KINDS:
        return _lookup(unc, _ENSEMBLE_KEYS[config.kind], config.kind).float()
    if config.kind == "ddm":
        return sum(_lookup(unc, (k,), "ddm").float() for k in config.u_keys)
    raise ValueError(f"uncertainty_u: penalty kind {config.kind!r} has no uncertainty term")


def tsr_z(unc: Mapping[str, torch.Tensor], config: PenaltyConfig) -> torch.Tensor:
    """The (unscaled) TSR term Z ``[B]`` of Eq. 9 in the config's orientation."""
    return tsr(_lookup(unc, (config.tsr_key,), "tsr").float(), config.tsr)


def _positive(value: Optional[float], name: str) -> float:
    scale = 1.0 if value is None else float(value)
    if scale <= 0:
        raise ValueError(f"penalty_terms: {name} must be > 0, got {scale}")
    return scale


def penalty_terms(unc: Mapping[str, torch.Tensor], config: PenaltyConfig,
                  u_scale: Optional[float] = None, z_scale: Optional[float] = None) -> dict[str, torch.Tensor]:
    """``{"u", "z", "penalty"}``, each ``[B]``: penalty = coef · u / u_scale + tsr_coef · Z / z_scale.

    ``u_scale`` / ``z_scale`` divide U / Z (``None`` or 1: unscaled). ``u`` and ``z`` are returned
    unscaled (``z``: zeros without TSR).
    """
    if config.kind == "none":
        first = next(iter(unc.values()))
        zero = torch.zeros(first.shape[0], device=first.device)
        return {"u": zero, "z": zero, "penalty": zero}
    u = uncertainty_u(unc, config)
    if torch.isnan(u).any():
        raise ValueError("penalty_terms: the model's uncertainty contains NaN")
    su, sz = _positive(u_scale, "u_scale"), _positive(z_scale, "z_scale")
    z = tsr_z(unc, config) if config.tsr_coef > 0 else torch.zeros_like(u)
    return {"u": u, "z": z, "penalty": config.coef * u / su + config.tsr_coef * z / sz}


def floored_penalized_reward(reward: torch.Tensor, penalty: torch.Tensor,
                             floor: Optional[float]) -> torch.Tensor:
    """r̃ = r - penalty, or with a floor max(r - penalty, min(r, floor)) ``[B]`` (module docstring)."""
    out = reward - penalty
    if floor is None:
        return out
    return torch.maximum(out, torch.clamp(reward, max=float(floor)))
