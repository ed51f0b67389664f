"""Fixtures for the dataset tests: isolated data folders, tiny random policies, synthetic files."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

import docirl.policies
from docirl.config import get_budget
from docirl.paper.data import data_sizes
from docirl.data.transitions import Transitions
from docirl.envs import get_task
from docirl.rl.sac import TanhGaussianActor

from tests.data.data_builders import synthetic_arrays


class RandomPolicy:
    """A random-weight tanh-Gaussian actor behind the ``docirl.policies`` interface; counts calls."""

    def __init__(self, task: str, level: str = "medium", weight_seed: int = 0, accepts_rng: bool = True):
        spec = get_task(task)
        gen = torch.Generator().manual_seed(weight_seed)
        self.actor = TanhGaussianActor(spec.obs_dim, spec.act_dim, hidden=(16,))
        with torch.no_grad():
            for p in self.actor.parameters():
                p.copy_(torch.randn(p.shape, generator=gen) * 0.3)
        self.info = {"kind": "random-weights", "task": task, "level": level, "weight_seed": weight_seed,
                     "provisional": True}
        self.calls = 0
        if not accepts_rng:  # the torch-global-RNG variant: act(obs, deterministic) only
            self.act = lambda obs, deterministic=True: RandomPolicy.act(self, obs, deterministic)

    def act(self, obs, deterministic: bool = True, rng: np.random.Generator | None = None):
        """Like ``docirl.policies.BehaviourPolicy.act``: noise from ``rng`` when given."""
        self.calls += 1
        obs_t = torch.as_tensor(np.asarray(obs, np.float32))
        single = obs_t.ndim == 1
        obs_t = obs_t[None] if single else obs_t
        with torch.no_grad():
            mean, log_std = self.actor.distribution(obs_t)
            if not deterministic:
                eps = (torch.randn(mean.shape) if rng is None
                       else torch.from_numpy(rng.standard_normal(mean.shape).astype(np.float32)))
                mean = mean + log_std.exp() * eps
            out = torch.tanh(mean)
        return (out[0] if single else out).numpy()


@pytest.fixture(autouse=True)
def isolated_data_dirs(tmp_path, monkeypatch):
    """Point every data location at empty folders under ``tmp_path`` (never the home folder), and
    run in ``tmp_path`` so MuJoCo's MUJOCO_LOG.TXT warnings land there, not in the repository."""
    monkeypatch.chdir(tmp_path)
    dirs = {name: tmp_path / name for name in ("d4rl", "minari", "cache")}
    for d in dirs.values():
        d.mkdir()
    monkeypatch.setenv("D4RL_DATASET_DIR", str(dirs["d4rl"]))
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(dirs["minari"]))
    monkeypatch.setenv("DOCIRL_DATA", str(dirs["cache"]))
    return dirs


@pytest.fixture
def random_policies(monkeypatch):
    """Replace ``docirl.policies.load`` with random-weight policies; returns {(task, level): policy}."""
    made: dict[tuple[str, str], RandomPolicy] = {}

    def load(task, level):
        key = (task, level)
        if key not in made:
            made[key] = RandomPolicy(task, level, weight_seed={"medium": 1, "expert": 2}[level])
        return made[key]

    monkeypatch.setattr(docirl.policies, "load", load, raising=False)
    return made


@pytest.fixture
def tiny_sizes():
    """The smoke budget's data sizes with 300-transition stand-ins (keeps rollouts well under a second)."""
    return dataclasses.replace(data_sizes(get_budget("smoke")), standin_transitions=300, label="tiny")


def synthetic_transitions(task: str, **kwargs) -> Transitions:
    """``synthetic_arrays`` as ``Transitions`` (docirl's observation width)."""
    return Transitions(**synthetic_arrays(task, **kwargs))


@pytest.fixture
def make_arrays():
    """The ``synthetic_arrays`` builder."""
    return synthetic_arrays


@pytest.fixture
def make_policy():
    """The ``RandomPolicy`` class (a random-weight policy for a task)."""
    return RandomPolicy
