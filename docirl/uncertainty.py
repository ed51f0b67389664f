"""Model-agnostic uncertainty penalties: TSR (paper Eq. 9) and the MOPO heuristics; Eq. 8's
delta U + eta Z is ``docirl.irl.penalty.penalty_terms``.

Sign convention: every function here returns a *penalty* (larger = less trusted); the
conservative Bellman target of Eq. 8 is

    Q(s, a) <- r(s, a; theta) + alpha H(pi(.|s)) - delta U(s, a) - eta Z(s, a) + gamma E[V(s')],

i.e. ``reward - penalty``. U = U_aleatoric + U_epistemic (Sec. III-B).

TSR. The paper writes Z(s, a) = exp(-Var[s'], s' ~ T_hat(s, a)) (Eq. 9) and subtracts eta Z.
Taken literally (``tsr_literal``) that penalises the *most stable* transitions hardest (Z = 1 at
zero variance, -> 0 as variance grows), the opposite of the text's intent ("we penalize the
variance in predicted states"). ``tsr_stability_penalty`` = 1 - exp(-Var) is the orientation the
text intends: 0 for a perfectly stable transition, increasing and bounded by 1. Both take the
per-sample variance ``[B]`` (e.g. ``uncertainty(...)["tsr_var"]``, mean over state dims).
"""

from __future__ import annotations

import torch

TSR_KINDS = ("stability", "literal")
"""The two orientations of TSR: ``stability`` 1 - exp(-Var) (the text's intent) and ``literal`` exp(-Var)."""


def _check_var(var: torch.Tensor, name: str = "var") -> torch.Tensor:
    var = torch.as_tensor(var)
    if torch.isnan(var).any():
        raise ValueError(f"{name} contains NaN")
    if (var < 0).any():
        raise ValueError(f"{name} must be a variance (>= 0), got minimum {float(var.min())}")
    return var


def tsr_literal(var: torch.Tensor) -> torch.Tensor:
    """Eq. 9 as printed: Z = exp(-Var[s']) ``[B]``; 1 for a deterministic transition."""
    return torch.exp(-_check_var(var))


def tsr_stability_penalty(var: torch.Tensor) -> torch.Tensor:
    """The intended TSR penalty 1 - exp(-Var[s']) ``[B]``: 0 when stable, -> 1 when unstable."""
    return -torch.expm1(-_check_var(var))


def tsr(var: torch.Tensor, kind: str = "stability") -> torch.Tensor:
    """``tsr_stability_penalty`` (``kind="stability"``) or ``tsr_literal`` (``"literal"``)."""
    if kind == "stability":
        return tsr_stability_penalty(var)
    if kind == "literal":
        return tsr_literal(var)
    raise ValueError(f"tsr: kind must be one of {TSR_KINDS}, got {kind!r}")


def ensemble_heuristics(means: torch.Tensor, stds: torch.Tensor, unbiased: bool = False
                        ) -> dict[str, torch.Tensor]:
    """MOPO-family penalties of a Gaussian ensemble (MOPO, Yu et al. 2020, as the public Offline ML-IRL code uses them), each ``[B]``.

    ``means``, ``stds``: member predictions ``[E, B, d]`` (in the units the penalty is wanted in).

    * ``mopo_max_std``: max_i ||sigma_i(s, a)||_2 (``mopo_default``);
    * ``ensemble_var``: mean_d [mean_i sigma_{i,d}^2 + Var_i(mu_{i,d})] (law of total variance);
    * ``ensemble_std``: sqrt of ``ensemble_var``.

    ``Var_i`` over members is the population variance unless ``unbiased``.
    """
    if means.dim() != 3 or means.shape != stds.shape:
        raise ValueError(f"ensemble_heuristics: means and stds must both be [E, B, d], got "
                         f"{tuple(means.shape)} and {tuple(stds.shape)}")
    if torch.isnan(means).any() or torch.isnan(stds).any():
        raise ValueError("ensemble_heuristics: means or stds contain NaN")
    if (stds < 0).any():
        raise ValueError("ensemble_heuristics: stds must be >= 0")
    var_of_means = means.var(dim=0, unbiased=unbiased) if means.shape[0] > 1 else torch.zeros_like(means[0])
    ens_var = ((stds ** 2).mean(dim=0) + var_of_means).mean(dim=-1)  # [B]
    return {"mopo_max_std": stds.norm(dim=-1).max(dim=0).values,
            "ensemble_var": ens_var,
            "ensemble_std": ens_var.sqrt()}
