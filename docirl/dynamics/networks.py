"""The denoiser network of the DDM (paper Appendix F) and its Bayesian linear layer (Sec. III-B).

``ResidualDenoiser`` is the Appendix F residual MLP:

* condition embedding: ``FC(Swish(FC(concat((s, a), Sinusoidal(t)))))`` -> ``[B, hidden]``. The
  appendix writes ``FC(Swish(concat(...)))``; Swish applied to raw z-scored states is not
  injective (Swish(-0.5) = Swish(-2.2)), and (s, a) enters only through this path, so a learned
  projection comes first;
* MLP block 1 on the noisy sample x: three ``FC -> LayerNorm -> Swish`` layers -> ``[B, hidden]``;
* fusion 1: block-1 output + condition embedding (addition);
* MLP block 2: two ``FC -> Swish -> LayerNorm`` layers, then ``FC(hidden, x_dim)`` -> ``[B, x_dim]``
  (the appendix lists "Activation, Norm" for this block; the last projection is left un-normalised
  because a LayerNorm over the few state dimensions would fix the output's scale). With
  ``block2_norm=False`` block 2 has no LayerNorm: the norms make the output invariant to the scale
  of a far off-data condition embedding, so Bayesian epistemic variance barely grows off-data
  (measured on a 1-D toy, see tests/dynamics/test_ddm.py); without them it grows clearly;
* residual: ``FC(x_dim, x_dim)`` of x, added to the block-2 output.

With ``bayesian=True`` every ``FC`` is a :class:`BayesLinear` (Bayes by backprop, Blundell et al.
2015) with a factorised Gaussian posterior ``N(mu, softplus(rho)^2)`` per weight and a
``N(0, prior_sigma^2)`` prior. Three ways to evaluate it:

* default (training): the local reparameterisation trick (Kingma et al. 2015): the pre-activation
  is sampled per example, ``mean = x mu_W + mu_b``, ``var = x^2 sigma_W^2 + sigma_b^2``;
* ``with net.frozen_weights(generator):`` one weight sample is drawn (with ``generator``) and held
  fixed for every call inside the block: a sampler run then sees one consistent function, so K
  such blocks give K posterior draws phi_k for Eq. 7 with common sampler noise;
* ``net.use_mean_weights = True`` (or ``with net.mean_weights():``): the posterior mean,
  deterministic.
"""

from __future__ import annotations

import contextlib
import math
from typing import Iterator, Optional

import torch
from torch import nn
from torch.nn import functional as F


def randn_like_on(like: torch.Tensor, generator: Optional[torch.Generator]) -> torch.Tensor:
    """Standard normal noise shaped like ``like``, drawn on ``generator``'s device (so a CPU
    generator can drive a CUDA model), then moved to ``like``'s device and dtype."""
    device = generator.device if generator is not None else like.device
    return torch.randn(like.shape, generator=generator, device=device).to(like.device, like.dtype)


def per_sample(value, like: torch.Tensor, name: str) -> torch.Tensor:
    """``value`` (a scalar or ``[B]``) as a ``[B]`` tensor matching ``like [B, ...]``'s dtype and
    device; a clear error naming ``name`` otherwise."""
    t = torch.as_tensor(value, dtype=like.dtype, device=like.device)
    if t.numel() == 1:
        t = t.reshape(1).expand(like.shape[0])
    if t.shape != (like.shape[0],):
        raise ValueError(f"{name} must be a scalar or [{like.shape[0]}], got {tuple(t.shape)}")
    return t


class BayesLinear(nn.Module):
    """A linear layer with a factorised Gaussian posterior over its weights and biases.

    ``kl_divergence()`` is the closed-form KL(q || p) *summed* over all weight and bias elements
    (the ELBO divides it by the training-set size, see ``docirl.dynamics.ddm``).
    """

    def __init__(self, in_features: int, out_features: int, prior_sigma: float = 0.1,
                 init_sigma: float = 1e-3):
        super().__init__()
        if prior_sigma <= 0 or init_sigma <= 0:
            raise ValueError(f"BayesLinear: prior_sigma and init_sigma must be > 0, got "
                             f"{prior_sigma}, {init_sigma}")
        self.in_features, self.out_features = in_features, out_features
        self.prior_sigma = float(prior_sigma)
        self.weight_mu = nn.Parameter(torch.empty(out_features, in_features))
        self.bias_mu = nn.Parameter(torch.empty(out_features))
        rho0 = math.log(math.expm1(init_sigma))  # softplus^-1(init_sigma)
        self.weight_rho = nn.Parameter(torch.full((out_features, in_features), rho0))
        self.bias_rho = nn.Parameter(torch.full((out_features,), rho0))
        bound = 1.0 / math.sqrt(in_features)  # same scale as nn.Linear
        nn.init.uniform_(self.weight_mu, -bound, bound)
        nn.init.uniform_(self.bias_mu, -bound, bound)
        self.use_mean = False
        self.noise_generator: Optional[torch.Generator] = None  # for the training-time noise
        self._frozen: Optional[tuple[torch.Tensor, torch.Tensor]] = None

    def sigmas(self) -> tuple[torch.Tensor, torch.Tensor]:
        return F.softplus(self.weight_rho), F.softplus(self.bias_rho)

    def sample_weights(self, generator: Optional[torch.Generator] = None):
        """One draw (W [out, in], b [out]) from the posterior, using ``generator``."""
        sw, sb = self.sigmas()
        return (self.weight_mu + sw * randn_like_on(sw, generator),
                self.bias_mu + sb * randn_like_on(sb, generator))

    def freeze(self, generator: Optional[torch.Generator]) -> None:
        self._frozen = self.sample_weights(generator)

    def unfreeze(self) -> None:
        self._frozen = None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # x: [B, in] -> [B, out]
        if self.use_mean:
            return F.linear(x, self.weight_mu, self.bias_mu)
        if self._frozen is not None:
            return F.linear(x, *self._frozen)
        sw, sb = self.sigmas()  # local reparameterisation trick
        mean = F.linear(x, self.weight_mu, self.bias_mu)
        var = F.linear(x * x, sw * sw, sb * sb)
        return mean + var.clamp_min(1e-16).sqrt() * randn_like_on(mean, self.noise_generator)

    def kl_divergence(self) -> torch.Tensor:
        """Sum over elements of KL(N(mu, s^2) || N(0, p^2)) = log(p/s) + (s^2 + mu^2)/(2p^2) - 1/2."""
        p2 = self.prior_sigma ** 2
        total = self.weight_mu.new_zeros(())
        for mu, s in ((self.weight_mu, self.sigmas()[0]), (self.bias_mu, self.sigmas()[1])):
            total = total + (math.log(self.prior_sigma) - torch.log(s)
                             + (s * s + mu * mu) / (2 * p2) - 0.5).sum()
        return total


class SinusoidalEmbedding(nn.Module):
    """``t [B] -> [B, dim]``: ``[sin(f_k t), cos(f_k t)]`` with f_k geometric in [min_freq, max_freq].

    The DDM feeds EDM's ``c_noise = ln(sigma)/4`` (range about [-1.6, 1.1]); a score SDE may feed
    t in [0, 1]. Frequencies from 1 to 100 rad per unit resolve both ranges.
    """

    def __init__(self, dim: int, min_freq: float = 1.0, max_freq: float = 100.0):
        super().__init__()
        if dim < 2 or dim % 2:
            raise ValueError(f"SinusoidalEmbedding: dim must be an even number >= 2, got {dim}")
        freqs = torch.exp(torch.linspace(math.log(min_freq), math.log(max_freq), dim // 2))
        self.register_buffer("freqs", freqs, persistent=False)

    def forward(self, t: torch.Tensor) -> torch.Tensor:
        arg = t.reshape(-1, 1).to(self.freqs.dtype) * self.freqs  # [B, dim/2]
        return torch.cat([arg.sin(), arg.cos()], dim=-1)  # [B, dim]


class ResidualDenoiser(nn.Module):
    """Appendix F residual MLP ``F(x, noise_cond | cond) -> [B, x_dim]`` (see module docstring)."""

    def __init__(self, x_dim: int, cond_dim: int, hidden: int = 256, emb_dim: int = 64,
                 bayesian: bool = False, prior_sigma: float = 0.1, init_sigma: float = 1e-3,
                 block2_norm: bool = True):
        super().__init__()
        for name, v in (("x_dim", x_dim), ("cond_dim", cond_dim), ("hidden", hidden)):
            if int(v) < 1:
                raise ValueError(f"ResidualDenoiser: {name} must be >= 1, got {v}")
        self.x_dim, self.cond_dim, self.hidden, self.emb_dim = x_dim, cond_dim, hidden, emb_dim
        self.bayesian = bayesian

        def fc(i: int, o: int) -> nn.Module:
            return BayesLinear(i, o, prior_sigma, init_sigma) if bayesian else nn.Linear(i, o)

        self.time_embed = SinusoidalEmbedding(emb_dim)
        self.cond_in = fc(cond_dim + emb_dim, hidden)
        self.cond_fc = fc(hidden, hidden)
        self.block1 = nn.Sequential(
            fc(x_dim, hidden), nn.LayerNorm(hidden), nn.SiLU(),
            fc(hidden, hidden), nn.LayerNorm(hidden), nn.SiLU(),
            fc(hidden, hidden), nn.LayerNorm(hidden), nn.SiLU(),
        )
        norm2 = (lambda: nn.LayerNorm(hidden)) if block2_norm else nn.Identity
        self.block2 = nn.Sequential(
            fc(hidden, hidden), nn.SiLU(), norm2(),
            fc(hidden, hidden), nn.SiLU(), norm2(),
            fc(hidden, x_dim),
        )
        self.residual = fc(x_dim, x_dim)

    # ----------------------------------------------------------------------------- forward
    def forward(self, x: torch.Tensor, noise_cond: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        # x [B, x_dim], noise_cond [B] (or scalar), cond [B, cond_dim] -> [B, x_dim]
        if x.dim() != 2 or x.shape[1] != self.x_dim:
            raise ValueError(f"ResidualDenoiser: x must be [B, {self.x_dim}], got {tuple(x.shape)}")
        if cond.dim() != 2 or cond.shape != (x.shape[0], self.cond_dim):
            raise ValueError(f"ResidualDenoiser: cond must be [{x.shape[0]}, {self.cond_dim}], "
                             f"got {tuple(cond.shape)}")
        noise_cond = per_sample(noise_cond, x, "ResidualDenoiser: noise_cond")
        emb = self.time_embed(noise_cond)  # [B, emb_dim]
        cond_emb = self.cond_fc(F.silu(self.cond_in(torch.cat([cond, emb], dim=-1))))  # [B, hidden]
        h = self.block1(x) + cond_emb  # fusion 1: [B, hidden]
        return self.block2(h) + self.residual(x)  # fusion 2: [B, x_dim]

    # ----------------------------------------------------------------------------- Bayesian
    def bayes_layers(self) -> list[BayesLinear]:
        return [m for m in self.modules() if isinstance(m, BayesLinear)]

    def set_noise_generator(self, generator: Optional[torch.Generator]) -> None:
        """The generator of the local-reparameterisation noise used in training mode."""
        for layer in self.bayes_layers():
            layer.noise_generator = generator

    def kl_divergence(self) -> torch.Tensor:
        """KL(q(phi) || p(phi)) summed over every Bayesian weight; 0 when not Bayesian."""
        layers = self.bayes_layers()
        if not layers:
            return next(self.parameters()).new_zeros(())
        return torch.stack([layer.kl_divergence() for layer in layers]).sum()

    @property
    def use_mean_weights(self) -> bool:
        layers = self.bayes_layers()
        return bool(layers) and all(layer.use_mean for layer in layers)

    @use_mean_weights.setter
    def use_mean_weights(self, value: bool) -> None:
        for layer in self.bayes_layers():
            layer.use_mean = bool(value)

    @contextlib.contextmanager
    def mean_weights(self) -> Iterator[None]:
        """Evaluate with the posterior means inside the block (deterministic predictions)."""
        old = [layer.use_mean for layer in self.bayes_layers()]
        self.use_mean_weights = True
        try:
            yield
        finally:
            for layer, value in zip(self.bayes_layers(), old):
                layer.use_mean = value

    @contextlib.contextmanager
    def frozen_weights(self, generator: Optional[torch.Generator] = None) -> Iterator[None]:
        """Draw one posterior weight sample with ``generator`` and hold it for the whole block.

        A no-op for a deterministic network. Calls inside the block are deterministic functions
        of their inputs, so a sampler run there uses one consistent phi ~ q(phi).
        """
        layers = self.bayes_layers()
        old_mean = [layer.use_mean for layer in layers]
        for layer in layers:
            layer.use_mean = False
            layer.freeze(generator)
        try:
            yield
        finally:
            for layer, value in zip(layers, old_mean):
                layer.unfreeze()
                layer.use_mean = value
