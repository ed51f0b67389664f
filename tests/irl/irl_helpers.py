"""Helpers shared by the IRL and runner tests: small real Hopper data, a fake dynamics model and
tiny real dynamics models.

``DriftModel`` is a stand-in implementing the dynamics protocol (``sample``, ``uncertainty``) on
Hopper's dimensions: s' = s + 0.02·[a, 0...] + 0.01·ε, with closed-form uncertainty terms, so
tests of bookkeeping (signs, buffers, resume) run in milliseconds. End-to-end smoke tests use the
real ``EnsembleDynamics`` and ``DDM`` with tiny configs (``tiny_ensemble``, ``tiny_ddm``).
"""

from __future__ import annotations

import numpy as np
import torch

from docirl.data.transitions import Transitions
from docirl.envs import make_env

OBS, ACT = 11, 3


def random_hopper(episodes: int, seed: int, max_steps: int | None = None, scale: float = 1.0) -> Transitions:
    """Uniform-random-action Hopper-v5 episodes with their TRUE rewards."""
    env, rng = make_env("hopper"), np.random.default_rng(seed)
    rows = {k: [] for k in ("o", "a", "n", "r", "t", "to")}
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed * 1000 + ep)
        for step in range(max_steps or 1000):
            a = (scale * rng.uniform(-1, 1, ACT)).astype(np.float32)
            nxt, r, term, trunc, _ = env.step(a)
            last = term or trunc or step + 1 == (max_steps or 1000)
            for k, v in zip(rows, (obs, a, nxt, r, term, last and not term)):
                rows[k].append(v)
            obs = nxt
            if last:
                break
    env.close()
    f32 = lambda k: np.asarray(rows[k], np.float32)  # noqa: E731
    return Transitions(f32("o"), f32("a"), f32("n"), f32("r"), np.asarray(rows["t"], bool),
                       np.asarray(rows["to"], bool), meta={"task": "hopper", "description": f"random seed {seed}"})


class DriftModel:
    """Fake dynamics on Hopper's dims (see module docstring); records how it is called."""

    obs_dim, act_dim = OBS, ACT

    def __init__(self):
        self.device = torch.device("cpu")
        self.calls = 0
        self.unc_calls = 0

    def sample(self, obs, act, n=1, generator=None):
        obs, act = torch.as_tensor(obs), torch.as_tensor(act)
        self.calls += 1
        eps = torch.randn((n,) + tuple(obs.shape), generator=generator)
        drift = torch.zeros_like(obs)
        drift[:, :ACT] = 0.02 * act
        return obs + drift + 0.01 * eps

    def uncertainty(self, obs, act, generator=None, **kwargs):
        act = torch.as_tensor(act)
        self.unc_calls += 1
        u = act.pow(2).sum(-1) + 0.1  # [B]
        return {"mopo_max_sigma": u, "mopo_max_std": u, "ensemble_var": u ** 2, "ensemble_std": u,
                "aleatoric": u, "epistemic": 0.5 * u, "tsr_var": 2 * u,
                "aleatoric_bound": torch.ones_like(u)}

def tiny_ensemble(data: Transitions):
    from docirl.dynamics.ensemble import EnsembleConfig, EnsembleDynamics

    cfg = EnsembleConfig(members=3, elites=2, hidden=(32, 32), weight_decays=(1e-5, 1e-5, 1e-5), max_steps=40)
    model = EnsembleDynamics(OBS, ACT, cfg)
    model.fit(data, progress=False)
    return model


def tiny_ddm(data: Transitions, seed: int = 0, bayesian: bool = True):
    from docirl.dynamics.ddm import DDM, DDMConfig

    cfg = DDMConfig(hidden=32, emb_dim=16, bayesian=bayesian, train_steps=40, sampler_steps=2, ema_decay=0.0,
                    eval_every=1000, seed=seed)
    model = DDM(OBS, ACT, cfg)
    model.fit(data, progress=False)
    return model


def tiny_ddm_seeds(data: Transitions):
    """Two tiny plain DDMs of different seeds as the seed-ensemble variant (``ours-seeds``)."""
    from docirl.dynamics.ddm_seeds import DDMSeedEnsemble

    return DDMSeedEnsemble.from_members([tiny_ddm(data, seed, bayesian=False) for seed in (0, 1000)])
