"""EDM samplers (Karras et al. 2022, Algorithm 2) and their injected-noise variance.

Schedule (EDM Eq. 5): t_i = (sigma_max^(1/rho) + i/(N-1) (sigma_min^(1/rho) - sigma_max^(1/rho)))^rho
for i = 0..N-1 and t_N = 0; the sampler starts at x_0 = t_0 eps.

Step i (Algorithm 2): gamma_i = min(S_churn/N, sqrt(2)-1) if S_min <= t_i <= S_max else 0;
t_hat = t_i (1 + gamma_i); x_hat = x_i + sqrt(t_hat^2 - t_i^2) S_noise eps_i;
d = (x_hat - D(x_hat; t_hat)) / t_hat; x_{i+1} = x_hat + (t_{i+1} - t_hat) d; for ``heun`` and
t_{i+1} != 0 the second-order correction x_{i+1} = x_hat + (t_{i+1} - t_hat)(d + d')/2 with
d' = (x_{i+1} - D(x_{i+1}; t_{i+1})) / t_{i+1}. The last step (to t_N = 0) is always Euler.
S_churn = 0 gives the deterministic ODE sampler (EDM Algorithm 1): the only randomness left is x_0.
``euler`` skips every correction (N network evaluations instead of 2N - 1). Heun with N <= 3
diverges while Euler with N = 3-5 is close to 18-step Heun (notebook 02's accuracy-vs-NFE sweep,
``ddm-nfe-<dataset>``, measures it).

``dpm2m`` is DPM-Solver++(2M) (Lu et al. 2022, Algorithm 2, multistep second order in the data
prediction D), written for EDM's x = y + sigma n parametrisation, where the exponential integrator of
dx/dsigma = (x - D) / sigma is exact for a constant D: with h_i = log(t_i / t_{i+1}) and
r_i = h_{i-1} / h_i,

    D'_i = (1 + 1 / (2 r_i)) D(x_i; t_i) - 1 / (2 r_i) D(x_{i-1}; t_{i-1})   (D'_0 = D(x_0; t_0)),
    x_{i+1} = (t_{i+1} / t_i) x_i + (1 - t_{i+1} / t_i) D'_i,

and the last step (t_N = 0) returns D(x_{N-1}; t_{N-1}): one network evaluation per level, N in
all. It is an ODE solver (S_churn must be 0). On a Gaussian with its exact denoiser it keeps the
spread within 10% from 10-12 evaluations where Heun needs 29 (35 at the default 18 levels;
``bench/variance_sampler_steps.py``).

All randomness is pre-drawn as :class:`SamplerNoise` from an explicit generator, so the same noise
can be reused across several weight draws of a Bayesian denoiser (common random numbers, Eq. 7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, NamedTuple, Optional

import torch

from docirl.dynamics.networks import randn_like_on

DenoiseFn = Callable[[torch.Tensor, float], torch.Tensor]  # (x [B, d], sigma) -> D(x; sigma) [B, d]
SAMPLER_KINDS = ("heun", "euler", "dpm2m")


@dataclass(frozen=True)
class SamplerConfig:
    """Settings of the EDM sampler (EDM Algorithm 2)."""

    kind: str = "euler"
    """``heun`` (2nd order, EDM default), ``euler`` (1st order; better at few steps) or ``dpm2m``
    (DPM-Solver++(2M): 2nd order, one network evaluation per level; deterministic only)."""
    steps: int = 4
    """N, the number of noise levels t_0 > ... > t_{N-1} (t_N = 0 is appended)."""
    sigma_min: float = 0.002
    """Smallest positive noise level t_{N-1}."""
    sigma_max: float = 80.0
    """Largest noise level t_0 (EDM's image default; z-scored states may prefer less)."""
    rho: float = 7.0
    """Schedule curvature; larger spends more steps at small sigma."""
    S_churn: float = 0.0
    """Total stochasticity; 0 gives the deterministic sampler."""
    S_min: float = 0.0
    """Noise is injected only for S_min <= t_i <= S_max."""
    S_max: float = float("inf")
    """See ``S_min``."""
    S_noise: float = 1.0
    """Scale of the injected noise (slightly > 1 compensates denoiser over-smoothing)."""

    def __post_init__(self) -> None:
        if self.kind not in SAMPLER_KINDS:
            raise ValueError(f"SamplerConfig.kind must be one of {SAMPLER_KINDS}, got {self.kind!r}")
        if self.steps < 1:
            raise ValueError(f"SamplerConfig.steps must be >= 1, got {self.steps}")
        if not 0 < self.sigma_min < self.sigma_max:
            raise ValueError(f"SamplerConfig needs 0 < sigma_min < sigma_max, got "
                             f"{self.sigma_min}, {self.sigma_max}")
        if self.S_churn < 0 or self.S_noise < 0:
            raise ValueError("SamplerConfig: S_churn and S_noise must be >= 0")
        if self.kind == "dpm2m" and self.S_churn > 0:
            raise ValueError(f"SamplerConfig: kind 'dpm2m' is a deterministic ODE solver and needs "
                             f"S_churn = 0, got {self.S_churn}")


def edm_schedule(steps: int, sigma_min: float, sigma_max: float, rho: float) -> torch.Tensor:
    """Noise levels ``[N + 1]`` (float64): t_0 = sigma_max, ..., t_{N-1} = sigma_min, t_N = 0."""
    if steps == 1:  # a single Euler step straight from sigma_max to 0
        return torch.tensor([sigma_max, 0.0], dtype=torch.float64)
    i = torch.arange(steps, dtype=torch.float64)
    t = (sigma_max ** (1 / rho) + i / (steps - 1) * (sigma_min ** (1 / rho) - sigma_max ** (1 / rho))) ** rho
    return torch.cat([t, t.new_zeros(1)])


def churn_levels(cfg: SamplerConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """(t [N + 1], t_hat [N]): the schedule and the raised levels t_hat_i = t_i (1 + gamma_i)."""
    t = edm_schedule(cfg.steps, cfg.sigma_min, cfg.sigma_max, cfg.rho)
    gamma = min(cfg.S_churn / cfg.steps, math.sqrt(2) - 1)
    in_range = (t[:-1] >= cfg.S_min) & (t[:-1] <= cfg.S_max)
    return t, t[:-1] * (1 + gamma * in_range.to(t.dtype))


def injected_noise_variance(cfg: SamplerConfig, include_initial: bool = False) -> float:
    """Variance the sampler injects per coordinate: sum_i (t_hat_i^2 - t_i^2) S_noise^2.

    The EDM analogue of the paper's Eq. 6 (U_aleatoric = int g^2 dt): Algorithm 2 adds
    N(0, (t_hat_i^2 - t_i^2) S_noise^2 I) at step i. With ``include_initial`` the prior variance
    t_0^2 of x_0 is added, which matches int g^2 dt of a VE SDE (sigma_max^2 - sigma_min^2) up to
    sigma_min^2. A bound in the paper's sense: the same for every (s, a).
    """
    t, t_hat = churn_levels(cfg)
    total = float(((t_hat ** 2 - t[:-1] ** 2) * cfg.S_noise ** 2).sum())
    return total + (float(t[0]) ** 2 if include_initial else 0.0)


class SamplerNoise(NamedTuple):
    """Every random number one sampler run uses: x_0 direction ``initial`` [B, d], churn ``churn`` [N, B, d]."""

    initial: torch.Tensor
    churn: torch.Tensor


def draw_sampler_noise(shape: tuple[int, int], steps: int, generator: Optional[torch.Generator] = None,
                       device: torch.device | str = "cpu") -> SamplerNoise:
    """Standard normal noise for a run on ``shape = (B, d)`` with ``steps`` levels."""
    like = torch.empty(steps + 1, *shape, device=device)
    z = randn_like_on(like, generator)
    return SamplerNoise(z[0], z[1:])


def edm_sample(denoise: DenoiseFn, shape: tuple[int, int], cfg: SamplerConfig,
               generator: Optional[torch.Generator] = None, noise: Optional[SamplerNoise] = None,
               device: torch.device | str = "cpu", return_trajectory: bool = False):
    """Run EDM Algorithm 2 (``cfg.kind`` heun), its Euler variant or DPM-Solver++(2M); returns x_N [B, d].

    ``denoise(x, sigma)`` is D(x; sigma) for a python float sigma > 0. ``noise`` (else drawn with
    ``generator``) fixes every random number. With ``return_trajectory`` also returns
    ``[N + 1, B, d]``: x_0, ..., x_N.
    """
    if noise is None:
        noise = draw_sampler_noise(shape, cfg.steps, generator, device)
    if noise.initial.shape != torch.Size(shape) or noise.churn.shape != (cfg.steps, *shape):
        raise ValueError(f"edm_sample: noise must be initial {tuple(shape)} and churn "
                         f"{(cfg.steps, *shape)}, got {tuple(noise.initial.shape)} and "
                         f"{tuple(noise.churn.shape)}")
    t, t_hat = churn_levels(cfg)
    t_list, th_list = t.tolist(), t_hat.tolist()
    x = noise.initial.to(device) * t_list[0]  # x_0 = t_0 eps: [B, d]
    traj = [x] if return_trajectory else None
    if cfg.kind == "dpm2m":
        x = _dpm_solver_2m(denoise, x, t_list, traj)
        return (x, torch.stack(traj)) if return_trajectory else x
    for i in range(cfg.steps):
        t_cur, t_up, t_next = t_list[i], th_list[i], t_list[i + 1]
        x_hat = x
        if t_up > t_cur:  # churn: raise the noise level to t_hat
            x_hat = x + math.sqrt(t_up ** 2 - t_cur ** 2) * cfg.S_noise * noise.churn[i].to(x)
        d = (x_hat - denoise(x_hat, t_up)) / t_up  # dx/dt at t_hat
        x = x_hat + (t_next - t_up) * d  # Euler step
        if cfg.kind == "heun" and t_next != 0:  # 2nd-order correction
            d_next = (x - denoise(x, t_next)) / t_next
            x = x_hat + (t_next - t_up) * 0.5 * (d + d_next)
        if traj is not None:
            traj.append(x)
    if return_trajectory:
        return x, torch.stack(traj)
    return x


def _dpm_solver_2m(denoise: DenoiseFn, x: torch.Tensor, t: list[float],
                   traj: Optional[list]) -> torch.Tensor:
    """DPM-Solver++(2M) from x_0 [B, d] over the levels ``t`` (t_N = 0; module docstring)."""
    d_prev, h_prev = None, None
    for i in range(len(t) - 1):
        t_cur, t_next = t[i], t[i + 1]
        d = denoise(x, t_cur)  # D(x_i; t_i)
        if t_next == 0:  # last level: the data prediction itself
            x = d
        else:
            h = math.log(t_cur / t_next)
            d_used = d
            if d_prev is not None:  # second-order multistep correction
                half_over_r = 0.5 * h / h_prev
                d_used = (1 + half_over_r) * d - half_over_r * d_prev
            x = (t_next / t_cur) * x + (1 - t_next / t_cur) * d_used
            d_prev, h_prev = d, h
        if traj is not None:
            traj.append(x)
    return x


def network_evaluations(cfg: SamplerConfig) -> int:
    """Denoiser calls per sample: N for Euler and DPM-Solver++(2M), 2N - 1 for Heun."""
    return 2 * cfg.steps - 1 if cfg.kind == "heun" else cfg.steps
