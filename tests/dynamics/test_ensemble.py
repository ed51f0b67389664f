"""The Gaussian ensemble baseline: accuracy, elites, heuristics over elites, bounds, I/O, batching."""

import numpy as np
import pytest
import torch
from torch import nn

from docirl.data.transitions import Transitions
from docirl.dynamics.ensemble import EnsembleConfig, EnsembleDynamics
from docirl.paper.model_configs import ensemble_config_for
from docirl.uncertainty import ensemble_heuristics
from docirl.config import get_budget

A = np.array([[0.5, -0.3, 0.2], [0.1, 0.4, -0.6], [0.3, 0.2, 0.1]], np.float32)
B = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, -0.5]], np.float32)
NOISE = 0.05


def _data(n, seed):
    """s' = s + tanh(A s + B a) + N(0, 0.05^2): 3-D state, 2-D action."""
    r = np.random.default_rng(seed)
    s = r.normal(size=(n, 3)).astype(np.float32)
    a = r.uniform(-1, 1, size=(n, 2)).astype(np.float32)
    sp = (s + np.tanh(s @ A + a @ B) + NOISE * r.normal(size=(n, 3))).astype(np.float32)
    ends = np.zeros(n, bool)
    ends[49::50] = True
    return Transitions(s, a, sp, np.zeros(n, np.float32), np.zeros(n, bool), ends)


SMALL = EnsembleConfig(hidden=(48, 48), weight_decays=(2.5e-5, 5e-5, 1e-4), max_steps=800)


@pytest.fixture(scope="module")
def trained():
    torch.set_num_threads(1)
    model = EnsembleDynamics(3, 2, SMALL)
    hist = model.fit(_data(2500, 0), _data(300, 1), progress=False)
    return model, hist


def test_defaults_match_ml_irl_and_budget():
    c = EnsembleConfig()
    assert (c.members, c.elites, c.hidden, c.batch_size, c.patience) == (7, 5, (200,) * 4, 256, 5)
    assert (c.init_max_logvar, c.init_min_logvar, c.logvar_bound_coef, c.lr) == (0.5, -10.0, 0.01, 1e-3)
    assert ensemble_config_for(get_budget("smoke")).max_steps == 200
    assert ensemble_config_for(get_budget("cpu"), members=3, elites=2).members == 3


def test_beats_predicting_no_change(trained):
    model, hist = trained
    test = _data(1000, 2)
    means, stds = model.predict_members(test.observations, test.actions)  # [E, B, d]
    assert means.shape == stds.shape == (7, 1000, 3)
    mse = float(((means[model.elites].mean(0) - torch.as_tensor(test.next_observations)) ** 2).mean())
    zero = float(((test.next_observations - test.observations) ** 2).mean())
    assert mse < 0.1 * zero
    assert hist["heldout_rmsd"][-1] < 0.5 * np.sqrt(zero)  # one random-elite sample per input
    assert float(stds[model.elites].mean()) == pytest.approx(NOISE, rel=0.6)  # learned noise level


def test_history_and_step_cap(trained):
    model, hist = trained
    assert model.steps_done <= 800 and hist["step"][-1] == model.steps_done
    assert hist["holdout_mse"][-1] < 0.2 * hist["holdout_mse"][0]
    capped = EnsembleDynamics(3, 2, SMALL)
    capped.fit(_data(600, 0), steps=7, progress=False)
    assert capped.steps_done == 7


def test_early_stopping_triggers():
    cfg = EnsembleConfig(hidden=(16,), weight_decays=(0.0, 0.0), max_steps=100_000, patience=1,
                         improvement=0.5, members=3, elites=2)
    model = EnsembleDynamics(3, 2, cfg)
    hist = model.fit(_data(400, 0), progress=False)
    assert model.steps_done < 100_000 and len(hist["epoch"]) < 50


def test_elites_are_lowest_validation_mse(trained, tmp_path):
    model, _ = trained
    assert model.elites == sorted(np.argsort(model.holdout_mse)[:5].tolist())
    model.save(str(tmp_path / "m"))
    copy = EnsembleDynamics.load(str(tmp_path / "m"))
    with torch.no_grad():  # ruin member 0 and member 3: they must drop out of the elites
        for i in (0, 3):
            copy.net.mlp.layers[-1].bias[i] += 5.0
    elites = copy.select_elites(_data(500, 3))
    assert 0 not in elites and 3 not in elites and len(elites) == 5
    assert np.argmax(copy.holdout_mse) in (0, 3)


def test_heuristics_and_samples_use_elites_only(trained, tmp_path):
    model, _ = trained
    model.save(str(tmp_path / "m"))
    m = EnsembleDynamics.load(str(tmp_path / "m"))
    test = _data(64, 4)
    before = m.uncertainty(test.observations, test.actions)
    outcast = next(i for i in range(7) if i not in m.elites)
    with torch.no_grad():  # a wild non-elite member: huge mean offset and maximal variance
        m.net.mlp.layers[-1].bias[outcast, 0, :3] += 100.0
        m.net.mlp.layers[-1].bias[outcast, 0, 3:] += 100.0
    after = m.uncertainty(test.observations, test.actions)
    for key in ("mopo_max_std", "ensemble_var", "ensemble_std"):
        assert torch.equal(before[key], after[key])
    means, stds = m.predict_members(test.observations, test.actions)
    ref = ensemble_heuristics(means[m.elites], stds[m.elites])
    assert torch.allclose(after["ensemble_var"], ref["ensemble_var"])
    manual = ((stds[m.elites] ** 2).mean(0) + means[m.elites].var(0, unbiased=False)).mean(-1)
    assert torch.allclose(after["ensemble_var"], manual)
    all_members = ensemble_heuristics(means, stds)  # what the public code's bug would give
    assert (all_members["ensemble_var"] > 10 * after["ensemble_var"]).all()
    s = m.sample(test.observations, test.actions, n=50, generator=torch.Generator().manual_seed(0))
    assert s.shape == (50, 64, 3)
    assert float((s - torch.as_tensor(test.observations)).abs().max()) < 50.0  # never the outcast


def test_log_variance_stays_within_learned_bounds(trained):
    model, _ = trained
    net = model.net
    lo, hi = net.min_logvar.detach(), net.max_logvar.detach()
    # the soft clamp's exact range: [min, max + log(1 + e^{min - max})], about [min, max + 6e-5]
    upper = hi + torch.log1p(torch.exp(lo - hi)) + 1e-5  # + float32 rounding
    x = 1e3 * torch.randn(256, 5, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        _, logvar = net(x)
        assert (logvar >= lo).all() and (logvar <= upper).all()
        bias = net.mlp.layers[-1].bias  # [E, 1, 2d]: push raw log-variances to +-1e4
        saved = bias.clone()
        bias[:, 0, 3:] = torch.tensor([1e4, -1e4, 0.0])
        _, logvar = net(torch.zeros(1, 5))
        bias.copy_(saved)
    assert torch.allclose(logvar[:, 0, 0], hi[0].expand(7), atol=1e-4)
    assert torch.allclose(logvar[:, 0, 1], lo[1].expand(7), atol=1e-4)
    assert (hi > lo).all() and (hi < 0.5).all()  # the bound penalty pulled max below its init


def test_batched_members_equal_separate_networks(trained):
    model, _ = trained
    x = torch.randn(32, 5, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        batched = model.net.mlp(x)  # [E, 32, 2d]
        for i in range(7):
            layers = []
            for j, vl in enumerate(model.net.mlp.layers):
                lin = nn.Linear(vl.in_features, vl.out_features)
                lin.weight.copy_(vl.weight[i].T)
                lin.bias.copy_(vl.bias[i, 0])
                layers += [lin] + ([nn.SiLU()] if j < len(model.net.mlp.layers) - 1 else [])
            assert torch.allclose(nn.Sequential(*layers)(x), batched[i], atol=1e-5)
    assert model.num_parameters() == 7 * ((5 + 1) * 48 + 49 * 48 + 49 * 6) + 2 * 3


def test_save_load_round_trip(trained, tmp_path):
    model, _ = trained
    model.save(str(tmp_path / "e"))
    loaded = EnsembleDynamics.load(str(tmp_path / "e"))
    test = _data(40, 5)
    for a, b in zip(model.predict_members(test.observations, test.actions),
                    loaded.predict_members(test.observations, test.actions)):
        assert torch.equal(a, b)
    assert loaded.elites == model.elites and loaded.config == model.config
    g1, g2 = torch.Generator().manual_seed(9), torch.Generator().manual_seed(9)
    assert torch.equal(model.sample(test.observations, test.actions, 3, g1),
                       loaded.sample(test.observations, test.actions, 3, g2))


def test_clear_errors(trained):
    model, _ = trained
    with pytest.raises(ValueError, match=r"obs must have shape \[B, 3\]"):
        model.sample(np.zeros((4, 2)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"act must have shape \[B, 2\]"):
        model.uncertainty(np.zeros((4, 3)), np.zeros((4,)))
    with pytest.raises(ValueError, match="NaN"):
        model.predict_members(np.full((1, 3), np.nan), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="elites"):
        EnsembleConfig(members=3, elites=4)
    with pytest.raises(ValueError, match="weight_decays"):
        EnsembleConfig(hidden=(8, 8))
    with pytest.raises(RuntimeError, match="fit"):
        EnsembleDynamics(3, 2, SMALL).sample(np.zeros((1, 3)), np.zeros((1, 2)))
    d = _data(100, 0)
    wrong = Transitions(d.observations, np.zeros((100, 1), np.float32), d.next_observations,
                        d.rewards, d.terminals, d.timeouts)
    with pytest.raises(ValueError, match="train.actions must have 2 columns"):
        EnsembleDynamics(3, 2, SMALL).fit(wrong, progress=False)
    with pytest.raises(TypeError, match="no options"):
        model.uncertainty(np.zeros((1, 3)), np.zeros((1, 2)), K=3)


def test_bf16_ensemble_keeps_fp32_weights_and_tracks_fp32():
    """bf16 autocast is really on (other numbers) yet close to fp32 after a short fit; weights and
    outputs stay float32."""
    with pytest.raises(ValueError, match="EnsembleConfig.precision must be one of"):
        EnsembleConfig(precision="fp16")
    train = _data(600, 3)
    models = {}
    for precision in ("fp32", "bf16"):
        cfg = EnsembleConfig(hidden=(32, 32), weight_decays=(2.5e-5, 5e-5, 1e-4), max_steps=60,
                             members=3, elites=2, precision=precision)
        models[precision] = EnsembleDynamics(3, 2, cfg)
        models[precision].fit(train, progress=False)
    assert all(p.dtype == torch.float32 for p in models["bf16"].net.parameters())
    s, a = train.observations[:200], train.actions[:200]
    m32, sd32 = models["fp32"].predict_members(s, a)
    m16, sd16 = models["bf16"].predict_members(s, a)
    assert m16.dtype == torch.float32 and not torch.equal(m32, m16)
    step = (m32 - torch.as_tensor(s)).abs().mean()  # the size of a predicted change
    assert (m16 - m32).abs().mean() < 0.1 * step
    torch.testing.assert_close(sd16, sd32, rtol=0.1, atol=1e-3)
