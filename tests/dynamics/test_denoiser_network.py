"""The Appendix F residual denoiser and its Bayes-by-backprop layers."""

import math

import pytest
import torch

from docirl.dynamics.networks import BayesLinear, ResidualDenoiser, SinusoidalEmbedding


def inputs(b=6, x_dim=3, cond_dim=5):
    g = torch.Generator().manual_seed(0)
    return torch.randn(b, x_dim, generator=g), torch.rand(b, generator=g), torch.randn(b, cond_dim, generator=g)


def test_shapes_and_conditioning_matters():
    torch.manual_seed(0)
    net = ResidualDenoiser(3, 5, hidden=32, emb_dim=8)
    x, t, c = inputs()
    out = net(x, t, c)
    assert out.shape == (6, 3)
    assert not torch.allclose(out, net(x, t, c + 1.0))  # depends on (s, a)
    assert not torch.allclose(out, net(x, t + 0.5, c))  # depends on the noise level
    assert net(x, 0.3, c).shape == (6, 3)  # scalar noise level broadcasts


def test_condition_path_is_injective_for_negative_inputs():
    # Swish straight on raw inputs would map -0.5 and -2.2 to (almost) the same value.
    torch.manual_seed(0)
    net = ResidualDenoiser(1, 1, hidden=16, emb_dim=8)
    x, t = torch.zeros(2, 1), torch.zeros(2)
    out = net(x, t, torch.tensor([[-0.5], [-2.2]]))
    assert float((out[0] - out[1]).abs().detach()) > 1e-3


def test_shape_errors_name_the_argument():
    net = ResidualDenoiser(3, 5, hidden=8, emb_dim=4)
    x, t, c = inputs()
    with pytest.raises(ValueError, match="x must be"):
        net(x[:, :2], t, c)
    with pytest.raises(ValueError, match="cond must be"):
        net(x, t, c[:, :4])
    with pytest.raises(ValueError, match="noise_cond must be"):
        net(x, t[:3], c)
    with pytest.raises(ValueError, match="even"):
        SinusoidalEmbedding(5)


def test_kl_is_nonnegative_and_zero_at_the_prior():
    layer = BayesLinear(4, 3, prior_sigma=0.2, init_sigma=0.05)
    assert float(layer.kl_divergence().detach()) > 0
    with torch.no_grad():
        layer.weight_mu.zero_(), layer.bias_mu.zero_()
        rho = math.log(math.expm1(0.2))
        layer.weight_rho.fill_(rho), layer.bias_rho.fill_(rho)
    assert abs(float(layer.kl_divergence().detach())) < 1e-5
    # KL is a sum over the 4*3 + 3 elements: a per-element value times 15
    with torch.no_grad():
        layer.weight_mu.fill_(0.1), layer.bias_mu.fill_(0.1)
    per_element = 0.1 ** 2 / (2 * 0.2 ** 2)
    assert math.isclose(float(layer.kl_divergence().detach()), 15 * per_element, rel_tol=1e-4)
    assert float(ResidualDenoiser(2, 2, hidden=8, emb_dim=4).kl_divergence().detach()) == 0.0


def test_frozen_mean_and_local_reparameterisation_modes():
    torch.manual_seed(0)
    net = ResidualDenoiser(3, 5, hidden=16, emb_dim=8, bayesian=True, init_sigma=0.05)
    x, t, c = inputs()
    with net.frozen_weights(torch.Generator().manual_seed(1)):
        a1, a2 = net(x, t, c), net(x, t, c)
    with net.frozen_weights(torch.Generator().manual_seed(1)):
        a3 = net(x, t, c)
    with net.frozen_weights(torch.Generator().manual_seed(2)):
        b = net(x, t, c)
    assert torch.equal(a1, a2) and torch.equal(a1, a3) and not torch.allclose(a1, b)
    net.use_mean_weights = True
    assert net.use_mean_weights and torch.equal(net(x, t, c), net(x, t, c))
    net.use_mean_weights = False
    with net.mean_weights():
        m = net(x, t, c)
    assert not net.use_mean_weights
    assert not torch.allclose(net(x, t, c), net(x, t, c))  # training mode: fresh noise per call
    assert not torch.allclose(m, a1)
