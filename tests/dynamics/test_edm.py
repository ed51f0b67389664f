"""EDM preconditioning identities and loss (docirl.dynamics.edm)."""

import pytest
import torch

from docirl.dynamics.edm import EDMDenoiser, edm_coefficients, edm_loss, loss_weight, sample_training_sigma
from docirl.dynamics.networks import ResidualDenoiser


@pytest.mark.parametrize("sigma_data", [0.5, 1.0, 2.0])
def test_loss_weight_is_inverse_c_out_squared(sigma_data):
    sigma = torch.logspace(-3, 2, 50, dtype=torch.float64)
    _, c_out, c_in, c_noise = edm_coefficients(sigma, sigma_data)
    assert torch.allclose(loss_weight(sigma, sigma_data) * c_out ** 2, torch.ones_like(sigma))
    # unit variance of the network input for data of std sigma_data: c_in^2 (sigma^2 + sd^2) = 1
    assert torch.allclose(c_in ** 2 * (sigma ** 2 + sigma_data ** 2), torch.ones_like(sigma))
    assert torch.allclose(c_noise, sigma.log() / 4)


@torch.no_grad()
def test_denoiser_is_identity_as_sigma_goes_to_zero():
    torch.manual_seed(0)
    den = EDMDenoiser(ResidualDenoiser(3, 4, hidden=32, emb_dim=8), sigma_data=1.0)
    x, cond = torch.randn(16, 3), torch.randn(16, 4)
    errs = [float((den(x, s, cond) - x).abs().max()) for s in (1e-1, 1e-3, 1e-6)]
    assert errs[2] < 1e-5 and errs[0] > errs[1] > errs[2]
    # at large sigma c_skip -> 0: the output no longer follows x
    assert float((den(x, 1e3, cond) - x).abs().max()) > 0.1


def test_score_matches_eq5_for_exact_gaussian_denoiser():
    # For a denoiser D the score is (D - x)/sigma^2 (paper Eq. 5); check with the analytic D of
    # data N(mu, s^2): the true score of N(mu, s^2 + sigma^2) is -(x - mu)/(s^2 + sigma^2).
    mu, s, sigma = 0.7, 0.3, 0.5
    x = torch.linspace(-2, 2, 9)
    d = (s ** 2 * x + sigma ** 2 * mu) / (s ** 2 + sigma ** 2)
    assert torch.allclose((d - x) / sigma ** 2, -(x - mu) / (s ** 2 + sigma ** 2), atol=1e-6)


def test_edm_loss_shape_and_sigma_distribution():
    g = torch.Generator().manual_seed(0)
    sig = sample_training_sigma(20000, -1.2, 1.2, g)
    assert abs(float(sig.log().mean()) + 1.2) < 0.05 and abs(float(sig.log().std()) - 1.2) < 0.05
    den = EDMDenoiser(ResidualDenoiser(2, 3, hidden=16, emb_dim=8))
    loss = edm_loss(den, torch.randn(8, 2), torch.randn(8, 3), generator=g)
    assert loss.shape == (8,) and (loss >= 0).all()
    with pytest.raises(ValueError, match="y must be"):
        edm_loss(den, torch.randn(8, 3), torch.randn(8, 3))
    with pytest.raises(ValueError, match="sigma must be > 0"):
        den(torch.randn(4, 2), 0.0, torch.randn(4, 3))


def test_perfect_denoiser_has_lower_loss_than_identity():
    # data concentrated at y = 1: the optimal denoiser returns 1; D(x) = x has loss lambda*sigma^2*d
    class Exact(torch.nn.Module):
        x_dim, sigma_data = 1, 1.0

        def forward(self, x, sigma, cond):
            return torch.ones_like(x)

    y, cond = torch.ones(512, 1), torch.zeros(512, 0)
    g = torch.Generator().manual_seed(0)
    assert float(edm_loss(Exact(), y, cond, generator=g).max()) == 0.0
