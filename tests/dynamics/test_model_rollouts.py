"""Termination-free multi-step rollouts of both dynamics models (issue: DDM, tests)."""

import numpy as np
import pytest
import torch

from docirl.data.transitions import Transitions
from docirl.dynamics.ddm import DDM, DDMConfig
from docirl.dynamics.ensemble import EnsembleConfig, EnsembleDynamics


def contracting_data(n, seed):
    """s' = 0.8 s + 0.2 a + 0.02 noise: a stable system, so long rollouts stay bounded."""
    r = np.random.default_rng(seed)
    s = r.normal(size=(n, 3)).astype(np.float32)
    a = r.uniform(-1, 1, (n, 3)).astype(np.float32)
    sp = (0.8 * s + 0.2 * a + 0.02 * r.normal(size=(n, 3))).astype(np.float32)
    z = np.zeros(n, bool)
    return Transitions(s, a, sp, np.zeros(n, np.float32), z, z)


def rollout(model, s0, actions, seed):
    g = torch.Generator().manual_seed(seed)
    states = [torch.as_tensor(s0)]
    for a in actions:  # no termination function: every branch runs the whole horizon
        states.append(model.sample(states[-1], torch.as_tensor(a), n=1, generator=g)[0])
    return torch.stack(states)  # [H + 1, B, d]


@pytest.fixture(scope="module", params=["ddm", "ensemble"])
def model(request):
    train = contracting_data(3000, 0)
    if request.param == "ddm":
        m = DDM(3, 3, DDMConfig(hidden=32, emb_dim=16, batch_size=128, eval_every=400, ema_decay=0.99,
                                sampler="euler", sampler_steps=3))
        m.fit(train, steps=600, progress=False)
    else:
        m = EnsembleDynamics(3, 3, EnsembleConfig(members=3, elites=2, hidden=(32, 32), max_steps=600,
                                                  weight_decays=(1e-5, 1e-5, 1e-5)))
        m.fit(train, progress=False)
    return m


def test_rollouts_stay_finite_bounded_and_reproducible(model):
    rng = np.random.default_rng(3)
    s0 = rng.normal(size=(64, 3)).astype(np.float32)
    actions = rng.uniform(-1, 1, (30, 64, 3)).astype(np.float32)
    traj = rollout(model, s0, actions, seed=5)
    assert traj.shape == (31, 64, 3)
    assert torch.isfinite(traj).all()
    # the true system contracts towards |s| <= 1 (0.2 |a| / (1 - 0.8)); the model must not blow up
    assert float(traj[-1].abs().max()) < 3.0
    torch.testing.assert_close(traj, rollout(model, s0, actions, seed=5))
    # one-step predictions track the true map along the rollout
    true_next = 0.8 * traj[:-1] + 0.2 * torch.as_tensor(actions)
    err = (traj[1:] - true_next).pow(2).mean().sqrt()
    assert float(err) < 0.3, float(err)
