"""Score SDEs (Song et al. 2021): VE, VP and sub-VP forward processes and their aleatoric bound.

The forward SDE of paper Eq. 1 is ``dX = f(X, t) dt + g(t) dW`` on t in [0, 1]. The paper
(Sec. III-B, Eq. 6) defines the aleatoric uncertainty of a ScoreSDE as ``U = int_0^1 g(t)^2 dt``
and bounds it in Theorems 1-4 (Appendices A-D). Each class gives ``f``, ``g``, the Gaussian
perturbation kernel ``p_t(x_t | x_0) = N(marginal_mean_coef(t) x_0, marginal_std(t)^2 I)`` used by
denoising score matching, and ``aleatoric_bound()`` = Eq. 6 in closed form:

* VE (Theorem 2, Eq. 13-21): ``sigma_max^2 - sigma_min^2``;
* VP (Theorem 3): ``(beta_0 + beta_1) / 2``;
* sub-VP (Theorem 4): ``B(1) - (1 - exp(-2 B(1))) / 2`` with ``B(t) = int_0^t beta``.

What ``int g^2`` means physically: it is the variance the diffusion term *injects*. For VE (no
drift) it is exactly the variance the forward SDE adds to a point mass. For VP / sub-VP the drift
``-beta x / 2`` shrinks what was injected, so the added variance (``added_variance(t)``: VP
``1 - e^{-B}``, sub-VP ``(1 - e^{-B})^2``) is strictly below ``int_0^t g^2``: Eq. 6 is an upper
bound there, not the variance. ``forward_sde_moments`` checks both facts by Monte Carlo.
The DSM loss and samplers live in ``score_sde_sampling``, the dynamics model in
``score_sde_model``.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence, Union

import torch
from scipy import integrate

TimeLike = Union[float, torch.Tensor]


def _t(t: TimeLike) -> torch.Tensor:
    return t if isinstance(t, torch.Tensor) else torch.tensor(float(t), dtype=torch.float64)


def _bcast(coef: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """``coef`` of shape [] or [B] reshaped to broadcast against ``x`` [B, ...]."""
    coef = coef.to(x.dtype)
    if coef.dim() == 0:
        return coef
    if coef.dim() != 1 or coef.shape[0] != x.shape[0]:
        raise ValueError(f"t must be a scalar or [B={x.shape[0]}], got shape {tuple(coef.shape)}")
    return coef.reshape(-1, *([1] * (x.dim() - 1)))


class ScoreSDE:
    """Common interface of the three forward SDEs (time horizon T = 1)."""

    name = "base"
    T = 1.0

    # --- to be provided by subclasses -------------------------------------------------------
    def drift_coef(self, t: TimeLike) -> torch.Tensor:
        """``c(t)`` with ``f(x, t) = c(t) x`` (all three SDEs have a linear drift)."""
        raise NotImplementedError

    def g2(self, t: TimeLike) -> torch.Tensor:
        """Squared diffusion coefficient ``g(t)^2``."""
        raise NotImplementedError

    def marginal_mean_coef(self, t: TimeLike) -> torch.Tensor:
        """``a(t)`` in ``E[x_t | x_0] = a(t) x_0``."""
        raise NotImplementedError

    def marginal_std(self, t: TimeLike) -> torch.Tensor:
        """Std of the DSM perturbation kernel ``p_t(x_t | x_0)`` (score_sde's ``marginal_prob``)."""
        raise NotImplementedError

    def added_variance(self, t: TimeLike) -> torch.Tensor:
        """``Var[X_t | X_0 = x_0]`` of the forward SDE started from a point mass at time 0."""
        raise NotImplementedError

    def integral_g2(self, t: TimeLike) -> torch.Tensor:
        """``int_0^t g(u)^2 du`` in closed form."""
        raise NotImplementedError

    def prior_std(self) -> float:
        """Std of the Gaussian the reverse process starts from at t = T."""
        raise NotImplementedError

    def config(self) -> dict:
        """Constructor arguments plus ``kind`` (JSON-serialisable, see ``sde_from_config``)."""
        raise NotImplementedError

    # --- shared -----------------------------------------------------------------------------
    def f(self, x: torch.Tensor, t: TimeLike) -> torch.Tensor:
        """Drift ``f(x, t)`` of Eq. 1: x [B, d], t [] or [B] -> [B, d]."""
        return _bcast(self.drift_coef(_t(t)), x) * x

    def g(self, t: TimeLike) -> torch.Tensor:
        """Diffusion coefficient ``g(t)`` of Eq. 1."""
        return self.g2(t).sqrt()

    def aleatoric_bound(self) -> float:
        """Eq. 6, ``U_aleatoric = int_0^1 g(t)^2 dt``, in closed form."""
        return float(self.integral_g2(1.0))

    def aleatoric_bound_quadrature(self) -> float:
        """Eq. 6 by adaptive quadrature (``scipy.integrate.quad``), to check the closed form."""
        value, _ = integrate.quad(lambda u: float(self.g2(u)), 0.0, self.T, limit=200,
                                  epsabs=1e-12, epsrel=1e-10)
        return float(value)

    def sup_g2(self, grid: int = 100_001) -> float:
        """``max_t g(t)^2`` on a dense grid of [0, T] (kappa^2 of Theorem 1)."""
        t = torch.linspace(0.0, self.T, grid, dtype=torch.float64)
        return float(self.g2(t).max())

    def noise_condition(self, t: torch.Tensor) -> torch.Tensor:
        """Network noise input ``ln(marginal_std(t)) / 4`` (EDM's c_noise scale, about [-2, 1])."""
        return self.marginal_std(t).log() / 4.0


class VESDE(ScoreSDE):
    """Variance exploding SDE (SMLD): ``sigma(t) = sigma_min (sigma_max/sigma_min)^t``, f = 0,
    ``g(t) = sigma(t) sqrt(2 ln(sigma_max/sigma_min))`` (paper Eq. 13-14)."""

    name = "ve"

    def __init__(self, sigma_min: float = 0.01, sigma_max: float = 50.0):
        if not 0.0 < sigma_min < sigma_max:
            raise ValueError(f"VESDE: need 0 < sigma_min < sigma_max, got sigma_min={sigma_min}, "
                             f"sigma_max={sigma_max}")
        self.sigma_min, self.sigma_max = float(sigma_min), float(sigma_max)
        self._log_ratio = math.log(self.sigma_max / self.sigma_min)

    def sigma(self, t: TimeLike) -> torch.Tensor:
        return self.sigma_min * torch.exp(_t(t) * self._log_ratio)

    def drift_coef(self, t):
        return torch.zeros_like(_t(t))

    def g2(self, t):
        return self.sigma(t) ** 2 * (2.0 * self._log_ratio)

    def marginal_mean_coef(self, t):
        return torch.ones_like(_t(t))

    def marginal_std(self, t):
        return self.sigma(t)  # score_sde convention: x_0 already carries sigma_min of noise

    def added_variance(self, t):
        return self.sigma(t) ** 2 - self.sigma_min ** 2

    def integral_g2(self, t):
        return self.sigma(t) ** 2 - self.sigma_min ** 2  # Eq. 21 at t = 1

    def integral_g(self) -> float:
        """``int_0^1 g(t) dt`` (the paper's Eq. 15 literally integrates g, not g^2)."""
        return (self.sigma_max - self.sigma_min) * math.sqrt(2.0 / self._log_ratio)

    def prior_std(self):
        return self.sigma_max

    def config(self):
        return {"kind": "ve", "sigma_min": self.sigma_min, "sigma_max": self.sigma_max}


class VPSDE(ScoreSDE):
    """Variance preserving SDE (DDPM): ``beta(t) = beta_0 + t (beta_1 - beta_0)``,
    ``f = -beta(t) x / 2``, ``g = sqrt(beta(t))``; kernel mean ``e^{m(t)} x_0``, std
    ``sqrt(1 - e^{2 m(t)})`` with ``m(t) = -B(t)/2``."""

    name = "vp"

    def __init__(self, beta_min: float = 0.1, beta_max: float = 20.0):
        if not 0.0 < beta_min <= beta_max:
            raise ValueError(f"{type(self).__name__}: need 0 < beta_min <= beta_max, got "
                             f"beta_min={beta_min}, beta_max={beta_max}")
        self.beta_min, self.beta_max = float(beta_min), float(beta_max)

    def beta(self, t: TimeLike) -> torch.Tensor:
        return self.beta_min + _t(t) * (self.beta_max - self.beta_min)

    def big_b(self, t: TimeLike) -> torch.Tensor:
        """``B(t) = int_0^t beta = beta_0 t + (beta_1 - beta_0) t^2 / 2`` (so m(t) = -B(t)/2)."""
        t = _t(t)
        return self.beta_min * t + 0.5 * (self.beta_max - self.beta_min) * t ** 2

    def drift_coef(self, t):
        return -0.5 * self.beta(t)

    def g2(self, t):
        return self.beta(t)

    def marginal_mean_coef(self, t):
        return torch.exp(-0.5 * self.big_b(t))

    def marginal_std(self, t):
        return (-torch.expm1(-self.big_b(t))).sqrt()

    def added_variance(self, t):
        return -torch.expm1(-self.big_b(t))  # 1 - e^{-B(t)} < B(t) = int_0^t g^2

    def integral_g2(self, t):
        return self.big_b(t)  # (beta_0 + beta_1)/2 at t = 1

    def prior_std(self):
        return 1.0

    def config(self):
        return {"kind": self.name, "beta_min": self.beta_min, "beta_max": self.beta_max}


class SubVPSDE(VPSDE):
    """sub-VP SDE: VP drift, ``g^2 = beta(t) (1 - e^{-2 B(t)})`` (paper Eq. 23); kernel mean
    ``e^{m(t)} x_0``, std ``1 - e^{2 m(t)}`` (no square root)."""

    name = "subvp"

    def g2(self, t):
        return self.beta(t) * (-torch.expm1(-2.0 * self.big_b(t)))

    def marginal_std(self, t):
        return -torch.expm1(-self.big_b(t))

    def added_variance(self, t):
        return torch.expm1(-self.big_b(t)) ** 2  # (1 - e^{-B})^2

    def integral_g2(self, t):
        b = self.big_b(t)
        return b + 0.5 * torch.expm1(-2.0 * b)  # B - (1 - e^{-2B})/2


SDE_CLASSES = {"ve": VESDE, "vp": VPSDE, "subvp": SubVPSDE}


def sde_from_config(config: dict) -> ScoreSDE:
    """Rebuild an SDE from ``ScoreSDE.config()`` (``{"kind": "ve"|"vp"|"subvp", ...}``)."""
    config = dict(config)
    kind = config.pop("kind", None)
    if kind not in SDE_CLASSES:
        raise ValueError(f"sde kind must be one of {sorted(SDE_CLASSES)}, got {kind!r}")
    return SDE_CLASSES[kind](**config)


def forward_sde_moments(sde: ScoreSDE, x0: float, times: Sequence[float], n_paths: int = 20_000,
                        n_steps: int = 1_000, generator: Optional[torch.Generator] = None) -> dict:
    """Monte-Carlo check of the forward SDE (Eq. 1) from the point mass ``X_0 = x0``.

    Euler-Maruyama on a uniform grid of [0, max(times)] (coefficients at the step midpoint),
    ``n_paths`` scalar paths in float64. Returns tensors of shape [len(times)]: the empirical
    ``mean`` and ``var`` of X_t, the analytic ``analytic_mean`` (``a(t) x0``) and
    ``analytic_var`` (``added_variance(t)``), and ``integral_g2`` (``int_0^t g^2``). For VE,
    ``analytic_var == integral_g2``; for VP / sub-VP the drift makes ``analytic_var`` smaller.
    """
    times = [float(s) for s in times]
    if not times or min(times) <= 0.0 or max(times) > sde.T:
        raise ValueError(f"forward_sde_moments: times must be in (0, {sde.T}], got {times}")
    if n_paths < 2 or n_steps < 1:
        raise ValueError(f"forward_sde_moments: need n_paths >= 2 and n_steps >= 1, got "
                         f"{n_paths}, {n_steps}")
    t_end = max(times)
    dt = t_end / n_steps
    x = torch.full((n_paths,), float(x0), dtype=torch.float64)  # [P]
    out_idx = {min(n_steps, max(1, round(s / dt))): k for k, s in enumerate(times)}
    means, variances = [0.0] * len(times), [0.0] * len(times)
    for i in range(1, n_steps + 1):
        t_mid = torch.tensor((i - 0.5) * dt, dtype=torch.float64)
        z = torch.randn(n_paths, generator=generator, dtype=torch.float64)
        x = x + sde.drift_coef(t_mid) * x * dt + (sde.g2(t_mid) * dt).sqrt() * z
        if i in out_idx:
            means[out_idx[i]], variances[out_idx[i]] = float(x.mean()), float(x.var())
    tt = torch.tensor(times, dtype=torch.float64)
    return {
        "times": tt,
        "mean": torch.tensor(means, dtype=torch.float64),
        "var": torch.tensor(variances, dtype=torch.float64),
        "analytic_mean": sde.marginal_mean_coef(tt) * float(x0),
        "analytic_var": sde.added_variance(tt),
        "integral_g2": sde.integral_g2(tt),
    }


def theorem_checks(sdes: Optional[dict[str, ScoreSDE]] = None) -> dict[str, dict]:
    """Numbers behind Theorems 1-4 for each SDE (defaults: VE(0.01, 50), VP(0.1, 20), sub-VP).

    Per SDE: ``closed_form`` (Eq. 6), ``quadrature``, ``abs_error``, ``sup_g2`` (kappa^2),
    ``added_variance_at_1`` and ``theorem1_holds`` (``int g^2 <= kappa^2 T``, Eq. 12). Claim checks:
    VE ``thm2_claim_within_0_1`` (the statement "upper bounded within [0, 1]"),
    ``thm2_eq21_value`` / ``thm2_eq21_matches`` (its own derivation, sigma_min^2((max/min)^2 - 1))
    and ``eq15_integral_g`` (Eq. 15 literally writes int g dt); VP ``thm3_holds``
    (``int g^2 <= beta_max T``, Eq. 22); sub-VP ``thm4_claim_g2_le_1`` (Eq. 26),
    ``thm4_g2_le_beta_max`` and ``thm4_integral_le_MT`` (Eq. 27).
    """
    sdes = sdes if sdes is not None else {"ve": VESDE(), "vp": VPSDE(), "subvp": SubVPSDE()}
    out: dict[str, dict] = {}
    for key, sde in sdes.items():
        closed, quad, sup = sde.aleatoric_bound(), sde.aleatoric_bound_quadrature(), sde.sup_g2()
        row = {"sde": sde.config(), "closed_form": closed, "quadrature": quad,
               "abs_error": abs(closed - quad), "sup_g2": sup,
               "added_variance_at_1": float(sde.added_variance(1.0)),
               "theorem1_holds": bool(closed <= sup * sde.T * (1 + 1e-12))}
        if isinstance(sde, VESDE):
            eq21 = sde.sigma_min ** 2 * ((sde.sigma_max / sde.sigma_min) ** 2 - 1.0)
            row.update(thm2_claim_within_0_1=bool(0.0 <= closed <= 1.0), thm2_eq21_value=eq21,
                       thm2_eq21_matches=bool(math.isclose(eq21, closed, rel_tol=1e-9)),
                       eq15_integral_g=sde.integral_g())
        elif isinstance(sde, SubVPSDE):
            beta_sup = max(sde.beta_min, sde.beta_max)
            row.update(thm4_claim_g2_le_1=bool(sup <= 1.0), beta_max=beta_sup,
                       thm4_g2_le_beta_max=bool(sup <= beta_sup * (1 + 1e-12)),
                       thm4_integral_le_MT=bool(closed <= beta_sup * sde.T))
        elif isinstance(sde, VPSDE):
            beta_sup = max(sde.beta_min, sde.beta_max)
            row.update(beta_max=beta_sup, thm3_holds=bool(closed <= beta_sup * sde.T))
        out[key] = row
    return out
