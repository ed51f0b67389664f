"""EDM sampler (Algorithm 2) checked against an exact Gaussian denoiser."""

import math

import pytest
import torch

from docirl.dynamics.sampler import (SamplerConfig, churn_levels, draw_sampler_noise, edm_sample,
                                     edm_schedule, injected_noise_variance, network_evaluations)
from docirl.config import get_budget

MU, S = 1.5, 0.4  # data N(MU, S^2) per coordinate


def exact_denoiser(x, sigma):
    """E[y | y + n = x] for y ~ N(MU, S^2), n ~ N(0, sigma^2)."""
    return (S ** 2 * x + sigma ** 2 * MU) / (S ** 2 + sigma ** 2)


def test_schedule_endpoints_and_monotone():
    t = edm_schedule(6, 0.002, 80.0, 7.0)
    assert t.shape == (7,) and t[-1] == 0
    assert math.isclose(float(t[0]), 80.0) and math.isclose(float(t[-2]), 0.002, rel_tol=1e-9)
    assert (t[1:] < t[:-1]).all()


@pytest.mark.parametrize("churn", [0.0, 5.0])
def test_heun_recovers_gaussian_mean_and_variance(churn):
    cfg = SamplerConfig(kind="heun", steps=40, sigma_max=80.0, S_churn=churn)
    x = edm_sample(exact_denoiser, (20000, 2), cfg, torch.Generator().manual_seed(0))
    assert abs(float(x.mean()) - MU) < 0.02
    assert abs(float(x.std()) / S - 1) < 0.05


def test_few_step_euler_keeps_the_mean_but_shrinks_the_spread():
    # measured behaviour (EDM's few-step samplers): Euler at 4 steps gets the mean, not the variance
    cfg = SamplerConfig(kind="euler", steps=4, sigma_max=80.0)
    x = edm_sample(exact_denoiser, (20000, 1), cfg, torch.Generator().manual_seed(0))
    assert abs(float(x.mean()) - MU) < 0.02
    assert float(x.std()) < 0.8 * S


def test_deterministic_sampler_reproducible_and_common_noise():
    cfg = SamplerConfig(kind="heun", steps=8, S_churn=0.0)
    a = edm_sample(exact_denoiser, (64, 3), cfg, torch.Generator().manual_seed(3))
    b = edm_sample(exact_denoiser, (64, 3), cfg, torch.Generator().manual_seed(3))
    c = edm_sample(exact_denoiser, (64, 3), cfg, torch.Generator().manual_seed(4))
    assert torch.equal(a, b) and not torch.allclose(a, c)
    noise = draw_sampler_noise((64, 3), 8, torch.Generator().manual_seed(5))
    churned = SamplerConfig(kind="euler", steps=8, S_churn=10.0)
    assert torch.equal(edm_sample(exact_denoiser, (64, 3), churned, noise=noise),
                       edm_sample(exact_denoiser, (64, 3), churned, noise=noise))
    with pytest.raises(ValueError, match="noise must be"):
        edm_sample(exact_denoiser, (64, 2), churned, noise=noise)


def test_trajectory_and_network_evaluations():
    calls = []

    def counting(x, sigma):
        calls.append(sigma)
        return exact_denoiser(x, sigma)

    for kind, steps in (("heun", 5), ("euler", 5), ("dpm2m", 5)):
        calls.clear()
        cfg = SamplerConfig(kind=kind, steps=steps)
        x, traj = edm_sample(counting, (10, 2), cfg, torch.Generator().manual_seed(0),
                             return_trajectory=True)
        assert traj.shape == (steps + 1, 10, 2) and torch.equal(traj[-1], x)
        assert len(calls) == network_evaluations(cfg) and min(calls) > 0
        assert abs(float(traj[0].std()) - 80.0) < 20.0  # x_0 = t_0 eps


def test_injected_noise_variance_matches_algorithm2():
    cfg = SamplerConfig(kind="heun", steps=10, S_churn=4.0, S_min=0.05, S_max=10.0, S_noise=1.003)
    t, t_hat = churn_levels(cfg)
    gamma = min(4.0 / 10, math.sqrt(2) - 1)
    manual = sum(((ti * (1 + gamma)) ** 2 - ti ** 2) * 1.003 ** 2
                 for ti in t[:-1].tolist() if 0.05 <= ti <= 10.0)
    assert math.isclose(injected_noise_variance(cfg), manual, rel_tol=1e-12) and manual > 0
    assert injected_noise_variance(SamplerConfig(S_churn=0.0)) == 0.0
    assert math.isclose(injected_noise_variance(SamplerConfig(S_churn=0.0), include_initial=True), 80.0 ** 2)
    # more churn, more injected variance (until gamma is capped at sqrt(2) - 1)
    lo, hi = SamplerConfig(steps=40, S_churn=2.0), SamplerConfig(steps=40, S_churn=8.0)
    assert injected_noise_variance(hi) > injected_noise_variance(lo) > 0


def test_injected_variance_is_what_a_do_nothing_denoiser_accumulates():
    # With D(x; sigma) = x the slope is 0, x never moves except by injected noise: its final
    # variance is t_0^2 (x_0) plus exactly the injected variance.
    cfg = SamplerConfig(kind="euler", steps=6, sigma_max=3.0, S_churn=3.0)
    x = edm_sample(lambda x, s: x, (200000, 1), cfg, torch.Generator().manual_seed(0))
    expected = injected_noise_variance(cfg, include_initial=True)
    assert abs(float(x.var()) / expected - 1) < 0.02


def test_config_validation():
    with pytest.raises(ValueError, match="kind"):
        SamplerConfig(kind="rk4")
    with pytest.raises(ValueError, match="steps"):
        SamplerConfig(steps=0)
    with pytest.raises(ValueError, match="sigma_min < sigma_max"):
        SamplerConfig(sigma_min=1.0, sigma_max=0.5)
    with pytest.raises(ValueError, match="S_churn = 0"):
        SamplerConfig(kind="dpm2m", S_churn=1.0)


def test_dpm_solver_is_exact_for_a_point_mass():
    """With D = MU constant (a point mass) the ODE's solution is x(t) = MU + (t / t_0)(x_0 - MU); the
    exponential integrator step of DPM-Solver++(2M) is exact there, at any number of levels, while
    Heun's and Euler's steps are exact too only because the ODE is linear in t; the multistep
    correction must vanish (D does not change), so every intermediate level lies on the solution."""
    den = lambda x, sigma: torch.full_like(x, MU)  # noqa: E731
    cfg = SamplerConfig(kind="dpm2m", steps=7, sigma_max=20.0)
    x, traj = edm_sample(den, (50, 2), cfg, torch.Generator().manual_seed(2), return_trajectory=True)
    t = edm_schedule(7, cfg.sigma_min, cfg.sigma_max, cfg.rho)
    for i in range(1, 7):
        expected = MU + (float(t[i]) / float(t[0])) * (traj[0] - MU)
        assert torch.allclose(traj[i], expected, atol=1e-5)
    assert torch.allclose(x, torch.full_like(x, MU))


def test_dpm_solver_steps_are_algorithm_2_of_dpm_solver_pp():
    """With a denoiser that depends on sigma only, D = f(sigma), each level's update is checked
    against DPM-Solver++(2M) written out (Lu et al. 2022, Algorithm 2; r_i = h_{i-1} / h_i)."""
    f = lambda sigma: 0.3 + math.sin(sigma)  # noqa: E731
    den = lambda x, sigma: torch.full_like(x, f(sigma))  # noqa: E731
    cfg = SamplerConfig(kind="dpm2m", steps=6, sigma_max=8.0, rho=3.0)
    x, traj = edm_sample(den, (4, 1), cfg, torch.Generator().manual_seed(0), return_trajectory=True)
    t = edm_schedule(6, cfg.sigma_min, cfg.sigma_max, cfg.rho).tolist()
    expected = traj[0].double()
    for i in range(5):
        h = math.log(t[i] / t[i + 1])
        d = f(t[i])
        if i > 0:
            r = math.log(t[i - 1] / t[i]) / h
            d = (1 + 1 / (2 * r)) * f(t[i]) - 1 / (2 * r) * f(t[i - 1])
        expected = (t[i + 1] / t[i]) * expected + (1 - t[i + 1] / t[i]) * d
        assert torch.allclose(traj[i + 1].double(), expected, rtol=1e-5, atol=1e-6), i
    assert torch.allclose(x, torch.full_like(x, f(t[5])))


def test_dpm_solver_converges_at_second_order_to_the_exact_gaussian_endpoint():
    """On y ~ N(0.7, 0.3^2) the ODE from x_0 = t_0 eps has the closed form x(t) - mu = sqrt(s^2 + t^2) /
    sqrt(s^2 + t_0^2) (x_0 - mu); the endpoint is D(x(sigma_min); sigma_min). Doubling the levels must
    divide DPM-Solver++(2M)'s largest error by about 4 (second order), not 2 (its first-order step alone)."""
    mu, s, smax, smin = 0.7, 0.3, 20.0, 0.002
    den = lambda x, sigma: mu + s ** 2 / (s ** 2 + sigma ** 2) * (x - mu)  # noqa: E731
    errors = []
    for n in (20, 40, 80):
        noise = draw_sampler_noise((500, 1), n, torch.Generator().manual_seed(0))
        noise = noise._replace(initial=noise.initial.double(), churn=noise.churn.double())
        x = edm_sample(den, (500, 1), SamplerConfig(kind="dpm2m", steps=n, sigma_min=smin, sigma_max=smax), noise=noise)
        x0 = noise.initial * smax
        exact = den(mu + math.sqrt(s ** 2 + smin ** 2) / math.sqrt(s ** 2 + smax ** 2) * (x0 - mu), smin)
        errors.append(float((x - exact).abs().max()))
    assert errors[0] / errors[1] > 3.2 and errors[1] / errors[2] > 3.2, errors


def test_dpm_solver_keeps_the_gaussian_spread_with_a_third_of_heuns_evaluations():
    """On y ~ N(0.7, std^2) with its exact denoiser, DPM-Solver++(2M) with 12 levels from sigma_max 10
    (12 network evaluations) returns the std within 10% at every std of the variance sampler's
    range and the mean within a tenth of a std (measured: 0.08, against Heun-18's 0.04, mostly this
    noise draw's own mean); Heun with about as many evaluations (7 levels: 13) misses the std."""
    mu = 0.7
    dpm = SamplerConfig(kind="dpm2m", steps=12, sigma_max=10.0)
    heun = SamplerConfig(kind="heun", steps=7, sigma_max=10.0)
    assert network_evaluations(dpm) == 12 and network_evaluations(heun) == 13
    worst_heun = 0.0
    for std in (0.02, 0.1, 1.0, 2.0):
        den = lambda x, sigma: mu + std ** 2 / (std ** 2 + sigma ** 2) * (x - mu)  # noqa: E731
        y = edm_sample(den, (20000, 1), dpm, torch.Generator().manual_seed(1))
        assert abs(float(y.std()) / std - 1) < 0.10
        assert abs(float(y.mean()) - mu) < 0.1 * std
        h = edm_sample(den, (20000, 1), heun, torch.Generator().manual_seed(1))
        worst_heun = max(worst_heun, abs(float(h.std()) / std - 1))
    assert worst_heun > 0.10


def test_dpm_solver_and_heun_share_the_initial_noise_and_agree_when_converged():
    """Both are solvers of the same ODE from the same x_0: with many levels their endpoints agree."""
    cfg = SamplerConfig(kind="heun", steps=60, sigma_max=20.0)
    noise = draw_sampler_noise((500, 1), 60, torch.Generator().manual_seed(4))
    den = lambda x, sigma: 0.7 + 0.09 / (0.09 + sigma ** 2) * (x - 0.7)  # noqa: E731
    a = edm_sample(den, (500, 1), cfg, noise=noise)
    b = edm_sample(den, (500, 1), SamplerConfig(kind="dpm2m", steps=60, sigma_max=20.0), noise=noise)
    assert torch.allclose(a, b, atol=5e-3)


@pytest.mark.parametrize("std", [0.05, 0.1, 0.3, 1.0])
def test_the_ddm_variance_sampler_keeps_the_spread_and_the_rollout_sampler_does_not(std):
    """Conditional Gaussian y ~ N(0.7, std^2) with its exact denoiser, through the DDM's two sampler
    configurations: ``uncertainty``'s (Heun, 18 steps) must return the std within 10%; the fast
    rollout sampler (Euler, 3 steps, the cpu budget's) shrinks it (documented in ``DDMConfig``)."""
    from docirl.paper.model_configs import ddm_config_for

    mu = 0.7
    den = lambda x, sigma: mu + std ** 2 / (std ** 2 + sigma ** 2) * (x - mu)  # noqa: E731
    cfg = ddm_config_for(get_budget("cpu"))
    variance = edm_sample(den, (20000, 1), cfg.variance_sampler_config(), torch.Generator().manual_seed(1))
    assert abs(float(variance.std()) / std - 1) < 0.10
    assert abs(float(variance.mean()) - mu) < 0.05 * max(std, 0.1)
    fast = edm_sample(den, (20000, 1), cfg.sampler_config(), torch.Generator().manual_seed(1))
    assert float(fast.std()) / std < 0.6
