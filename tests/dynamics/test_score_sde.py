"""Score SDEs: closed forms (Eq. 6, Theorems 2-4), Monte Carlo of the forward SDE, DSM, samplers,
and the ``ScoreSDEDynamics`` model on a 1-D conditional Gaussian toy."""

import dataclasses
import math

import numpy as np
import pytest
import torch

from docirl.data.transitions import Transitions
from docirl.dynamics.networks import ResidualDenoiser
from docirl.dynamics.score_sde import (SubVPSDE, VESDE, VPSDE, forward_sde_moments, sde_from_config,
                                       theorem_checks)
from docirl.dynamics.score_sde_model import ScoreSDEConfig, ScoreSDEDynamics
from docirl.paper.model_configs import score_sde_config_for
from docirl.dynamics.score_sde_sampling import (dsm_loss, make_score_fn, prior_sample,
                                                probability_flow_sample, reverse_sde_sample)
from docirl.config import get_budget

SDES = [VESDE(), VESDE(0.1, 1.0), VESDE(0.002, 80.0), VPSDE(), VPSDE(0.5, 5.0), VPSDE(1.0, 1.0),
        SubVPSDE(), SubVPSDE(0.5, 5.0), SubVPSDE(2.0, 3.0)]


# ------------------------------------------------------------------------------ closed forms
@pytest.mark.parametrize("sde", SDES, ids=lambda s: str(s.config()))
def test_closed_form_matches_quadrature(sde):
    closed, quad = sde.aleatoric_bound(), sde.aleatoric_bound_quadrature()
    assert closed == pytest.approx(quad, rel=1e-8)
    # and the running integral int_0^t g^2 at an interior time
    from scipy import integrate
    part, _ = integrate.quad(lambda u: float(sde.g2(u)), 0.0, 0.3, epsabs=1e-13, epsrel=1e-11)
    assert float(sde.integral_g2(0.3)) == pytest.approx(part, rel=1e-8)


def test_closed_forms_are_the_papers_expressions():
    assert VESDE(0.01, 50.0).aleatoric_bound() == pytest.approx(50.0 ** 2 - 0.01 ** 2, rel=1e-12)
    assert VPSDE(0.1, 20.0).aleatoric_bound() == pytest.approx((0.1 + 20.0) / 2, rel=1e-12)
    b1 = 0.5 + (5.0 - 0.5) / 2
    assert SubVPSDE(0.5, 5.0).aleatoric_bound() == pytest.approx(b1 - (1 - math.exp(-2 * b1)) / 2, rel=1e-12)


@pytest.mark.parametrize("t", [1e-3, 0.2, 0.7, 1.0])
def test_vp_subvp_kernel_formulas(t):
    b0, b1 = 0.1, 20.0
    m = -t ** 2 * (b1 - b0) / 4 - t * b0 / 2  # VP's mean exponent (Song et al. 2021)
    vp, sub = VPSDE(b0, b1), SubVPSDE(b0, b1)
    for sde in (vp, sub):
        assert float(sde.marginal_mean_coef(t)) == pytest.approx(math.exp(m), rel=1e-10)
    assert float(vp.marginal_std(t)) == pytest.approx(math.sqrt(1 - math.exp(2 * m)), rel=1e-8)
    assert float(sub.marginal_std(t)) == pytest.approx(1 - math.exp(2 * m), rel=1e-8)
    # the kernel std is exactly the std the forward SDE adds to a point mass for VP / sub-VP
    assert float(vp.added_variance(t)) == pytest.approx(float(vp.marginal_std(t)) ** 2, rel=1e-10)
    assert float(sub.added_variance(t)) == pytest.approx(float(sub.marginal_std(t)) ** 2, rel=1e-10)


# ------------------------------------------------------------------------------ Monte Carlo
def test_mc_ve_added_variance_equals_integral_g2():
    sde = VESDE(0.1, 3.0)
    m = forward_sde_moments(sde, 1.5, [0.25, 0.5, 1.0], n_paths=20_000, n_steps=400,
                            generator=torch.Generator().manual_seed(0))
    assert torch.allclose(m["analytic_var"], m["integral_g2"], rtol=1e-12)  # VE: no drift
    assert torch.allclose(m["var"], m["analytic_var"], rtol=0.05)
    assert torch.allclose(m["mean"], torch.full((3,), 1.5, dtype=torch.float64), atol=0.05)


@pytest.mark.parametrize("sde", [VPSDE(), SubVPSDE()], ids=["vp", "subvp"])
def test_mc_vp_subvp_match_marginals_and_stay_below_integral_g2(sde):
    times = [0.05, 0.3, 1.0]
    m = forward_sde_moments(sde, 2.0, times, n_paths=20_000, n_steps=1000,
                            generator=torch.Generator().manual_seed(1))
    assert torch.allclose(m["mean"], m["analytic_mean"], atol=0.03)
    assert torch.allclose(m["var"], m["analytic_var"], rtol=0.05, atol=1e-3)
    std = sde.marginal_std(torch.tensor(times, dtype=torch.float64))
    assert torch.allclose(m["var"].sqrt(), std, rtol=0.03, atol=1e-3)
    # the drift shrinks injected noise: added variance < int g^2 (about 1 vs 10 at t = 1)
    assert (m["analytic_var"] < m["integral_g2"]).all()
    assert float(m["integral_g2"][-1]) > 9 * float(m["var"][-1])


# ------------------------------------------------------------------------------ theorem checks
def test_theorem_checks_numbers_and_claims():
    r = theorem_checks()
    ve, vp, sub = r["ve"], r["vp"], r["subvp"]
    assert ve["closed_form"] == pytest.approx(2499.9999) and ve["abs_error"] < 1e-6
    assert ve["thm2_claim_within_0_1"] is False and ve["thm2_eq21_matches"] is True
    assert ve["sup_g2"] == pytest.approx(2500 * 2 * math.log(5000), rel=1e-6)
    assert vp["closed_form"] == pytest.approx(10.05) and vp["thm3_holds"] is True
    assert vp["added_variance_at_1"] < 1.0 < vp["closed_form"]
    assert sub["closed_form"] == pytest.approx(9.55, abs=1e-6)
    assert sub["thm4_claim_g2_le_1"] is False and sub["thm4_g2_le_beta_max"] is True
    assert all(row["theorem1_holds"] for row in r.values())
    # the checks are not hard-wired: a small VE does satisfy "within [0, 1]"
    assert theorem_checks({"small": VESDE(0.01, 0.9)})["small"]["thm2_claim_within_0_1"] is True


def test_sde_argument_errors():
    with pytest.raises(ValueError, match="sigma_min"):
        VESDE(1.0, 0.5)
    with pytest.raises(ValueError, match="beta_min"):
        SubVPSDE(-1.0, 2.0)
    with pytest.raises(ValueError, match="kind"):
        sde_from_config({"kind": "nope"})
    assert isinstance(sde_from_config(SubVPSDE(0.2, 3.0).config()), SubVPSDE)
    with pytest.raises(ValueError, match="t must be"):
        VPSDE().f(torch.zeros(4, 2), torch.zeros(3))
    with pytest.raises(ValueError, match="times"):
        forward_sde_moments(VPSDE(), 0.0, [1.5])


# ------------------------------------------------------------------------------ samplers, exact score
def _gaussian_score(sde, mu, s):
    """Exact score of p_t when x_0 ~ N(mu, s^2) per dimension."""
    def score(x, t):
        a, std = sde.marginal_mean_coef(t)[:, None], sde.marginal_std(t)[:, None]
        return -(x - a * mu) / (a ** 2 * s ** 2 + std ** 2)
    return score


@pytest.mark.parametrize("sde", [VESDE(0.01, 10.0), VPSDE(), SubVPSDE()], ids=["ve", "vp", "subvp"])
def test_samplers_recover_gaussian_with_exact_score(sde):
    mu, s = 0.7, 0.3
    g = torch.Generator().manual_seed(0)
    score = _gaussian_score(sde, mu, s)
    x1 = prior_sample(sde, (4000, 1), g, dtype=torch.float64)
    for x in (reverse_sde_sample(sde, score, x1, steps=400, generator=g),
              probability_flow_sample(sde, score, x1, steps=100, method="heun")):
        assert float(x.mean()) == pytest.approx(mu, abs=0.03)
        assert float(x.std()) == pytest.approx(s, rel=0.08)
    x, traj = probability_flow_sample(sde, score, x1, steps=5, method="euler", return_trajectory=True)
    assert len(traj) == 6 and traj[-1] is x


def test_dsm_loss_is_minimised_by_the_true_score_and_decreases_in_training():
    sde = VPSDE()
    x0 = torch.randn(4096, 2, generator=torch.Generator().manual_seed(0))  # N(0, I): score of p_t = -x

    @torch.no_grad()
    def eval_loss(net):
        return float(dsm_loss(sde, net, x0, torch.zeros(4096, 1), generator=torch.Generator().manual_seed(5)))

    def true_net(x_in, noise_cond, cond):  # sigma_data = 1 preconditioning: F = 0 is exact for N(0, I)
        return torch.zeros_like(x_in)

    def off_net(x_in, noise_cond, cond):
        return 0.3 * x_in
    assert eval_loss(true_net) < eval_loss(off_net)
    score = make_score_fn(sde, true_net, torch.zeros(5, 1))
    x, t = torch.randn(5, 2), torch.rand(5)
    assert torch.allclose(score(x, t), -x, atol=1e-6)  # VP marginal of N(0, I) data is N(0, I)

    torch.manual_seed(0)
    net = ResidualDenoiser(2, 1, hidden=32, emb_dim=16)
    before = eval_loss(net)
    opt, g = torch.optim.Adam(net.parameters(), 3e-3), torch.Generator().manual_seed(1)
    for _ in range(150):
        idx = torch.randint(4096, (256,), generator=g)
        loss = dsm_loss(sde, net, x0[idx], torch.zeros(256, 1), generator=g)
        opt.zero_grad()
        loss.backward()
        opt.step()
    after = eval_loss(net)
    assert after < 0.6 * before
    assert after < eval_loss(true_net) + 0.25  # close to the optimum


# ------------------------------------------------------------------------------ dynamics model
def _toy(n, seed):
    """s' = s + a + N(0, 0.1^2), s ~ N(0, 1), a ~ U(-1, 1); 1-D state and action."""
    r = np.random.default_rng(seed)
    s = r.normal(size=(n, 1)).astype(np.float32)
    a = r.uniform(-1, 1, size=(n, 1)).astype(np.float32)
    sp = (s + a + 0.1 * r.normal(size=(n, 1))).astype(np.float32)
    ends = np.zeros(n, bool)
    ends[99::100] = True
    return Transitions(s, a, sp, np.zeros(n, np.float32), np.zeros(n, bool), ends)


@pytest.fixture(scope="module")
def toy_model():
    torch.set_num_threads(1)
    cfg = ScoreSDEConfig(sde="vp", hidden=48, emb_dim=32, train_steps=700, lr=2e-3, ema_decay=0.99,
                         eval_every=350, eval_rows=300, sampler_steps=40, uncertainty_M=6)
    model = ScoreSDEDynamics(1, 1, cfg)
    hist = model.fit(_toy(4000, 0), _toy(300, 1), progress=False)
    return model, hist


def test_model_fit_history_and_heldout_metrics(toy_model):
    model, hist = toy_model
    assert hist["step"] == [350, 700] and model.steps_done == 700
    assert hist["train_loss"][-1] < hist["train_loss"][0]
    assert hist["heldout_pearson_delta"][-1] > 0.9
    assert hist["heldout_rmsd"][-1] < 0.2  # predicting s' = s gives about 0.58


@pytest.mark.parametrize("sampler", ["sde", "ode"])
def test_model_samples_conditional_gaussian(toy_model, sampler):
    model, _ = toy_model
    original = model.config
    model.config = dataclasses.replace(original, sampler=sampler)
    try:
        g = torch.Generator().manual_seed(3)
        for s, a in ((0.5, -0.8), (-1.0, 0.3), (0.0, 0.9)):
            obs, act = torch.full((600, 1), s), torch.full((600, 1), a)
            x = model.sample(obs, act, n=1, generator=g)
            assert x.shape == (1, 600, 1)
            assert float(x.mean()) == pytest.approx(s + a, abs=0.1)
            assert 0.04 < float(x.std()) < 0.25
    finally:
        model.config = original


@pytest.mark.parametrize("sampler", ["sde", "ode"])
def test_model_samples_do_not_diverge(toy_model, sampler):
    """Regression: with a plain -F/std score about 1 sample in 2,500 ran off to |x| ~ 1e3."""
    model, _ = toy_model
    original = model.config
    model.config = dataclasses.replace(original, sampler=sampler, ode_method="euler")
    try:
        data = _toy(4000, 9)
        x = model.sample(data.observations, data.actions, 1, torch.Generator().manual_seed(4))[0]
    finally:
        model.config = original
    err = x.numpy() - data.next_observations
    assert np.abs(err).max() < 1.0  # 10 noise stds
    assert err.std() < 0.2


def test_model_uncertainty_terms(toy_model):
    model, _ = toy_model
    obs, act = torch.tensor([[0.0], [1.0], [-0.5]]), torch.tensor([[0.2], [-0.4], [0.0]])
    u = model.uncertainty(obs, act, generator=torch.Generator().manual_seed(0))
    assert set(u) == {"aleatoric", "epistemic", "aleatoric_bound", "tsr_var"}
    assert all(v.shape == (3,) for v in u.values())
    assert torch.allclose(u["aleatoric_bound"], torch.full((3,), 10.05))
    assert torch.equal(u["epistemic"], torch.zeros(3)) and torch.equal(u["aleatoric"], u["tsr_var"])
    # true conditional variance in z-scored units: 0.01 / Var(Δs) = 0.01 / 0.343, about 0.03
    assert (u["aleatoric"] > 0).all() and (u["aleatoric"] < 0.2).all()
    with pytest.raises(ValueError, match="M >= 2"):
        model.uncertainty(obs, act, M=1)


def test_model_save_load_round_trip(toy_model, tmp_path):
    model, _ = toy_model
    model.save(str(tmp_path / "m"))
    loaded = ScoreSDEDynamics.load(str(tmp_path / "m"))
    obs, act = torch.randn(20, 1), torch.rand(20, 1)
    a = model.sample(obs, act, 2, torch.Generator().manual_seed(7))
    b = loaded.sample(obs, act, 2, torch.Generator().manual_seed(7))
    assert torch.equal(a, b)
    assert loaded.num_parameters() == model.num_parameters() > 0
    assert loaded.steps_done == model.steps_done and loaded.config == model.config


def test_model_input_errors(toy_model):
    model, _ = toy_model
    with pytest.raises(ValueError, match=r"obs must have shape \[B, 1\]"):
        model.sample(torch.zeros(4, 2), torch.zeros(4, 1))
    with pytest.raises(ValueError, match="NaN"):
        model.sample(torch.tensor([[float("nan")]]), torch.zeros(1, 1))
    with pytest.raises(ValueError, match="same batch size"):
        model.sample(torch.zeros(3, 1), torch.zeros(2, 1))
    with pytest.raises(RuntimeError, match="fit"):
        ScoreSDEDynamics(1, 1, ScoreSDEConfig(hidden=8)).sample(torch.zeros(1, 1), torch.zeros(1, 1))
    with pytest.raises(ValueError, match="ScoreSDEConfig.sde"):
        ScoreSDEConfig(sde="ddpm")
    with pytest.raises(ValueError, match="train.observations"):
        ScoreSDEDynamics(2, 1, ScoreSDEConfig(hidden=8)).fit(_toy(200, 0), progress=False)


def test_bayesian_model_has_epistemic_uncertainty_and_budget_config():
    cfg = ScoreSDEConfig(sde="subvp", hidden=16, emb_dim=16, bayesian=True, train_steps=30,
                         sampler_steps=8, eval_every=30)
    model = ScoreSDEDynamics(1, 1, cfg)
    hist = model.fit(_toy(500, 0), progress=False)
    assert hist["kl"][-1] > 0
    obs, act = torch.zeros(4, 1), torch.zeros(4, 1)
    u = model.uncertainty(obs, act, K=3, M=2, generator=torch.Generator().manual_seed(0))
    assert (u["epistemic"] > 0).all()
    assert torch.allclose(u["aleatoric_bound"], torch.full((4,), SubVPSDE().aleatoric_bound()))
    s1 = model.sample(obs, act, 2, torch.Generator().manual_seed(1))
    assert torch.equal(s1, model.sample(obs, act, 2, torch.Generator().manual_seed(1)))
    assert score_sde_config_for(get_budget("smoke")).train_steps == 200
    assert score_sde_config_for(get_budget("cpu"), sde="ve").sde == "ve"
