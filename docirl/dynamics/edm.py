"""EDM preconditioning and training loss (Karras et al. 2022, Table 1; paper Eq. 4-5).

The DDM's denoiser is D(x; sigma | s, a) = c_skip(sigma) x + c_out(sigma) F(c_in(sigma) x,
c_noise(sigma) | s, a), with F the Appendix F ``ResidualDenoiser`` and

    c_skip = sigma_d^2 / (sigma^2 + sigma_d^2)        c_out = sigma sigma_d / sqrt(sigma^2 + sigma_d^2)
    c_in   = 1 / sqrt(sigma^2 + sigma_d^2)            c_noise = ln(sigma) / 4.

Training (Eq. 4, EDM's choice of p(sigma) and lambda): ln sigma ~ N(P_mean, P_std^2),
loss lambda(sigma) ||D(y + n; sigma) - y||^2 with n ~ N(0, sigma^2 I) and lambda = 1/c_out^2.
The score follows from the denoiser as (D(x; sigma) - x) / sigma^2 (Eq. 5).
sigma_d defaults to 1: the DDM z-scores its targets.
"""

from __future__ import annotations

from typing import Optional

import torch
from torch import nn

from docirl.dynamics.networks import ResidualDenoiser, per_sample, randn_like_on
from docirl.nets import check_precision, precision_context


def edm_coefficients(sigma: torch.Tensor, sigma_data: float = 1.0
                     ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(c_skip, c_out, c_in, c_noise) for noise levels ``sigma`` (any shape, > 0)."""
    sd2 = sigma_data ** 2
    s2 = sigma * sigma
    c_skip = sd2 / (s2 + sd2)
    c_out = sigma * sigma_data / (s2 + sd2).sqrt()
    c_in = 1.0 / (s2 + sd2).sqrt()
    c_noise = sigma.log() / 4
    return c_skip, c_out, c_in, c_noise


def loss_weight(sigma: torch.Tensor, sigma_data: float = 1.0) -> torch.Tensor:
    """EDM's lambda(sigma) = (sigma^2 + sigma_d^2) / (sigma sigma_d)^2 = 1 / c_out^2."""
    return (sigma * sigma + sigma_data ** 2) / (sigma * sigma_data) ** 2


class EDMDenoiser(nn.Module):
    """The preconditioned denoiser D(x; sigma | cond) around a raw network F (EDM Table 1)."""

    def __init__(self, net: ResidualDenoiser, sigma_data: float = 1.0, precision: str = "fp32"):
        super().__init__()
        if sigma_data <= 0:
            raise ValueError(f"EDMDenoiser: sigma_data must be > 0, got {sigma_data}")
        check_precision(precision, "EDMDenoiser: precision")
        self.net = net
        self.sigma_data = float(sigma_data)
        self.precision = precision  # of F's matmuls; the preconditioning stays float32

    @property
    def x_dim(self) -> int:
        return self.net.x_dim

    def forward(self, x: torch.Tensor, sigma, cond: torch.Tensor) -> torch.Tensor:
        # x [B, d], sigma [B] or scalar (> 0), cond [B, c] -> D(x; sigma) [B, d]
        sigma = per_sample(sigma, x, "EDMDenoiser: sigma")
        if not (sigma > 0).all():
            raise ValueError("EDMDenoiser: sigma must be > 0 (the sampler never calls D at sigma = 0)")
        c_skip, c_out, c_in, c_noise = edm_coefficients(sigma, self.sigma_data)
        with precision_context(x.device, self.precision):
            f = self.net(c_in[:, None] * x, c_noise, cond).float()  # [B, d]
        return c_skip[:, None] * x + c_out[:, None] * f

    def score(self, x: torch.Tensor, sigma, cond: torch.Tensor) -> torch.Tensor:
        """grad_x log p(x; sigma | cond) = (D(x; sigma) - x) / sigma^2 (paper Eq. 5)."""
        sigma_t = torch.as_tensor(sigma, dtype=x.dtype, device=x.device).reshape(-1, 1)
        return (self(x, sigma, cond) - x) / sigma_t ** 2


def sample_training_sigma(n: int, p_mean: float, p_std: float,
                          generator: Optional[torch.Generator] = None,
                          device: torch.device | str = "cpu") -> torch.Tensor:
    """sigma [n] with ln sigma ~ N(P_mean, P_std^2) (EDM's training distribution)."""
    z = randn_like_on(torch.empty(n, device=device), generator)
    return (p_mean + p_std * z).exp()


def edm_loss(denoiser: EDMDenoiser, y: torch.Tensor, cond: torch.Tensor, p_mean: float = -1.2,
             p_std: float = 1.2, generator: Optional[torch.Generator] = None,
             sigma: Optional[torch.Tensor] = None) -> torch.Tensor:
    """Per-example EDM loss ``[B]``: lambda(sigma) ||D(y + n; sigma) - y||^2 summed over dims.

    ``y`` [B, d] are the (z-scored) targets, ``cond`` [B, c] the condition; ``sigma`` [B] may be
    given (e.g. a fixed grid for held-out evaluation), else it is drawn from p(sigma).
    """
    if y.dim() != 2 or y.shape[1] != denoiser.x_dim:
        raise ValueError(f"edm_loss: y must be [B, {denoiser.x_dim}], got {tuple(y.shape)}")
    if sigma is None:
        sigma = sample_training_sigma(y.shape[0], p_mean, p_std, generator, y.device)
    noise = randn_like_on(y, generator) * sigma[:, None]  # n ~ N(0, sigma^2 I): [B, d]
    d = denoiser(y + noise, sigma, cond)  # [B, d]
    return loss_weight(sigma, denoiser.sigma_data) * ((d - y) ** 2).sum(dim=1)
