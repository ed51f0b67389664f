"""The EDM diffusion dynamics model (docirl.dynamics.ddm) on small synthetic dynamics."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from docirl.config import get_budget
from docirl.data.transitions import Transitions
from docirl.dynamics.ddm import DDM, DDMConfig
from docirl.paper.model_configs import ddm_config_for
from docirl.dynamics.base import DynamicsModel
from docirl.dynamics.sampler import SamplerConfig, injected_noise_variance

from tests.dynamics.ddm_helpers import SMALL, linear_data


@pytest.fixture(scope="module")
def fitted():
    train, held = linear_data(3000, 0), linear_data(400, 1)
    model = DDM(2, 1, SMALL)
    history = model.fit(train, held, steps=600, progress=False)
    return model, history, held


def test_fit_beats_predicting_no_change(fitted):
    model, history, held = fitted
    assert history["step"] == [200, 400, 600]
    assert {"train_loss", "kl", "heldout_loss", "heldout_rmsd", "heldout_pearson_delta"} <= set(history)
    assert history["train_loss"][-1] < history["train_loss"][0]
    pred = model.sample(held.observations, held.actions, n=1, generator=torch.Generator().manual_seed(0))[0]
    rmsd = float(((pred.numpy() - held.next_observations) ** 2).mean() ** 0.5)
    no_change = float(((held.observations - held.next_observations) ** 2).mean() ** 0.5)
    assert rmsd < 0.5 * no_change, (rmsd, no_change)
    assert history["heldout_pearson_delta"][-1] > 0.8


def test_sample_shape_reproducibility_and_inputs(fitted):
    model, _, held = fitted
    obs, act = held.observations[:7], held.actions[:7]
    a = model.sample(obs, act, n=3, generator=torch.Generator().manual_seed(5))
    b = model.sample(torch.as_tensor(obs), torch.as_tensor(act), n=3, generator=torch.Generator().manual_seed(5))
    c = model.sample(obs, act, n=3, generator=torch.Generator().manual_seed(6))
    assert a.shape == (3, 7, 2) and torch.equal(a, b) and not torch.equal(a, c)
    with pytest.raises(ValueError, match=r"obs must have shape \[B, 2\]"):
        model.sample(obs[:, :1], act)
    with pytest.raises(ValueError, match="act contains NaN"):
        model.sample(obs, np.full_like(act, np.nan))
    bad = linear_data(10, 2)
    bad.observations[3, 1] = np.nan
    with pytest.raises(ValueError, match="train.observations contains NaN"):
        DDM(2, 1, SMALL).fit(bad, steps=1, progress=False)
    with pytest.raises(RuntimeError, match="call fit"):
        DDM(2, 1, SMALL).sample(obs, act)


def test_uncertainty_terms_deterministic_model(fitted):
    model, _, held = fitted
    u = model.uncertainty(held.observations[:9], held.actions[:9], generator=torch.Generator().manual_seed(0))
    assert set(u) == {"aleatoric", "epistemic", "aleatoric_bound", "tsr_var"}
    assert all(v.shape == (9,) for v in u.values())
    assert torch.equal(u["epistemic"], torch.zeros(9))  # no posterior: no epistemic term
    assert torch.allclose(u["tsr_var"], u["aleatoric"])  # K = 1: one source only
    assert torch.allclose(u["aleatoric_bound"], torch.full((9,), injected_noise_variance(model.sampler_cfg)))
    # the data noise is 0.05 raw; in z-scored Δs units the aleatoric variance is small but > 0
    assert (u["aleatoric"] > 0).all() and float(u["aleatoric"].mean()) < 0.5
    churned = SamplerConfig(kind="heun", steps=18, sigma_max=20.0, S_churn=5.0, S_max=1.0)
    u_h = model.uncertainty(held.observations[:9], held.actions[:9], sampler=churned)
    assert torch.allclose(u_h["aleatoric_bound"], torch.full((9,), injected_noise_variance(churned)))
    assert float(u_h["aleatoric_bound"][0]) > 0 and (u_h["aleatoric"] > 0).all()
    with pytest.raises(ValueError, match="M >= 2"):
        model.uncertainty(held.observations[:9], held.actions[:9], M=1)
    # by default the terms come from the variance sampler, not from the rollout sampler of sample()
    o, a = held.observations[:9], held.actions[:9]
    default = model.uncertainty(o, a, generator=torch.Generator().manual_seed(3))
    explicit = model.uncertainty(o, a, generator=torch.Generator().manual_seed(3),
                                 sampler=model.variance_sampler_cfg)
    rollout = model.uncertainty(o, a, generator=torch.Generator().manual_seed(3), sampler=model.sampler_cfg)
    assert torch.equal(default["aleatoric"], explicit["aleatoric"])
    assert not torch.equal(default["aleatoric"], rollout["aleatoric"])
    assert model.variance_sampler_cfg.kind == "heun" and model.variance_sampler_cfg.steps == 18


def test_save_load_round_trip(fitted, tmp_path):
    model, _, held = fitted
    model.save(str(tmp_path / "ddm"))
    loaded = DDM.load(str(tmp_path / "ddm"))
    assert isinstance(loaded, DynamicsModel) and loaded.config == model.config
    assert loaded.num_parameters() == model.num_parameters() == sum(
        p.numel() for p in model.denoiser.parameters())  # EMA copy not counted
    obs, act = held.observations[:20], held.actions[:20]
    s1 = model.sample(obs, act, n=2, generator=torch.Generator().manual_seed(9))
    s2 = loaded.sample(obs, act, n=2, generator=torch.Generator().manual_seed(9))
    assert torch.equal(s1, s2)


def test_construction_leaves_global_rng_alone():
    state = torch.get_rng_state()
    DDM(2, 1, SMALL)
    assert torch.equal(state, torch.get_rng_state())
    with pytest.raises(ValueError, match="target"):
        DDM(2, 1, DDMConfig(target="residual"))


def test_bayesian_epistemic_grows_off_data():
    """1-D toy: s in [-1, 1]; the posterior variance (Eq. 7) is larger at s = +-4 than on the data.

    Uses ``block2_norm=False``: with App. F's LayerNorms in block 2 the same experiment gives an
    off-data epistemic only 1-2x the on-data one (measured), see docirl.dynamics.networks.
    """
    r = np.random.default_rng(0)
    n = 2000
    s = r.uniform(-1, 1, (n, 1)).astype(np.float32)
    a = r.uniform(-1, 1, (n, 1)).astype(np.float32)
    sp = (0.8 * s + 0.2 * a + 0.05 * r.normal(size=(n, 1))).astype(np.float32)
    z = np.zeros(n, bool)
    cfg = DDMConfig(hidden=32, emb_dim=16, batch_size=128, eval_every=400, ema_decay=0.99,
                    bayesian=True, prior_sigma=0.1, init_sigma=0.05, kl_weight=0.1, block2_norm=False)
    model = DDM(1, 1, cfg)
    history = model.fit(Transitions(s, a, sp, np.zeros(n, np.float32), z, z), steps=800, progress=False)
    assert min(history["kl"]) >= 0 and history["kl"][-1] < history["kl"][0]
    on = np.array([[0.0], [0.5], [-0.5], [0.9], [-0.9]], np.float32)
    off = np.array([[4.0], [-4.0]], np.float32)
    g = torch.Generator().manual_seed(1)
    u_on = model.uncertainty(on, np.zeros_like(on), K=16, M=4, generator=g)
    u_off = model.uncertainty(off, np.zeros_like(off), K=16, M=4, generator=g)
    assert float(u_off["epistemic"].min()) > 2 * float(u_on["epistemic"].max()), (u_on, u_off)
    assert (u_on["epistemic"] > 0).all()
    # pooled variance over the K x M grid contains both sources
    assert (u_on["tsr_var"] > 0.5 * u_on["epistemic"]).all()


def test_ddm_config_for_budgets():
    smoke, cpu = ddm_config_for(get_budget("smoke")), ddm_config_for(get_budget("cpu"))
    assert smoke.train_steps == 200 and smoke.hidden == 64
    assert cpu.train_steps == get_budget("cpu").dynamics_train_steps and cpu.hidden == 256
    assert ddm_config_for(get_budget("cpu"), bayesian=True).bayesian
    with pytest.raises(TypeError, match="ddm_config_for: budget must be a docirl.config.Budget"):
        ddm_config_for("cpu")  # a name is resolved at the entry point, not here


def test_posterior_mean_prediction_keeps_weight_noise_out_of_samples():
    from dataclasses import replace

    train = linear_data(500, 0)
    bayes = DDM(2, 1, replace(SMALL, bayesian=True, uncertainty_K=2, uncertainty_M=2))
    bayes.fit(train, steps=30, progress=False)
    o, a = train.observations[:64], train.actions[:64]
    g = lambda: torch.Generator().manual_seed(5)  # noqa: E731
    drawn = bayes.sample(o, a, generator=g())[0]
    bayes.config = replace(bayes.config, prediction_weights="posterior_mean")
    mean = bayes.sample(o, a, generator=g())[0]
    torch.testing.assert_close(mean, bayes.predict_mean_weights(o, a, generator=g()))
    assert not torch.allclose(mean, drawn)
    # the epistemic term still comes from posterior draws
    assert float(bayes.uncertainty(o, a, generator=g())["epistemic"].mean()) > 0
    with pytest.raises(ValueError, match="prediction_weights"):
        DDM(2, 1, replace(SMALL, prediction_weights="map"))


def test_bf16_denoiser_keeps_fp32_weights_and_tracks_fp32():
    """bf16 autocast changes the denoiser's output slightly; weights and output stay float32."""
    with pytest.raises(ValueError, match="DDMConfig.precision must be one of"):
        DDMConfig(precision="int8")
    train = linear_data(800, 4)
    models = {p: DDM(2, 1, replace(SMALL, precision=p)) for p in ("fp32", "bf16")}
    for m in models.values():
        m.fit(train, steps=40, progress=False)
    assert all(p.dtype == torch.float32 for p in models["bf16"].denoiser.parameters())
    assert models["bf16"].ema.precision == "bf16"  # the EMA copy predicts in bf16 too
    g = torch.Generator().manual_seed(0)
    x, cond = torch.randn(256, 2, generator=g), torch.randn(256, 3, generator=g)
    d32 = models["fp32"].denoiser(x, 0.5, cond)
    d16 = models["bf16"].denoiser(x, 0.5, cond)
    assert d16.dtype == torch.float32 and not torch.equal(d32, d16)
    assert (d16 - d32).abs().mean() < 0.05 * d32.abs().mean()


def test_cosine_lr_schedule_anneals_to_zero_and_constant_keeps_the_rate():
    with pytest.raises(ValueError, match="DDMConfig.lr_schedule must be"):
        DDMConfig(lr_schedule="step")
    train = linear_data(400, 1)
    rates = {}
    for schedule in ("constant", "cosine"):
        m = DDM(2, 1, replace(SMALL, lr_schedule=schedule))
        m.fit(train, steps=20, progress=False)
        rates[schedule] = m._opt.param_groups[0]["lr"]
    assert rates["constant"] == SMALL.lr
    assert rates["cosine"] < 1e-6 * SMALL.lr
