"""The seed-ensemble variant of the DDM's epistemic term (docirl.dynamics.ddm_seeds)."""

import copy
from dataclasses import replace

import numpy as np
import pytest
import torch

from docirl.data.transitions import Transitions
from docirl.dynamics.ddm import DDM
from docirl.dynamics.ddm_seeds import DDMSeedEnsemble
from tests.dynamics.ddm_helpers import SMALL, linear_data
from docirl.config import get_budget

FEW = replace(SMALL, variance_sampler_steps=6)  # a cheap sampler: the test is about the members


def _member(seed, data):
    m = DDM(2, 1, replace(FEW, seed=seed))
    m.fit(data, steps=150, progress=False)
    return m


@pytest.fixture(scope="module")
def members():
    data = linear_data(1500, 0)
    return [_member(s, data) for s in (0, 1, 2)]


def test_identical_members_have_no_epistemic_spread_and_independent_ones_do(members):
    o, a = linear_data(64, 5).observations, linear_data(64, 5).actions
    g = lambda: torch.Generator().manual_seed(3)  # noqa: E731
    twins = DDMSeedEnsemble.from_members([members[0], copy.deepcopy(members[0])]).uncertainty(o, a, M=4, generator=g())
    assert float(twins["epistemic"].abs().max()) == 0.0 and float(twins["aleatoric"].mean()) > 0
    three = DDMSeedEnsemble.from_members(members).uncertainty(o, a, M=4, generator=g())
    assert all(v.shape == (64,) for v in three.values())
    assert float(three["epistemic"].mean()) > 0
    # independently trained members agree on the data and disagree away from it
    far = DDMSeedEnsemble.from_members(members).uncertainty(5 * o, a, M=4, generator=g())
    assert float(far["epistemic"].mean()) > 3 * float(three["epistemic"].mean())
    with pytest.raises(ValueError, match="M >= 2"):
        DDMSeedEnsemble.from_members(members).uncertainty(o, a, M=1)


def test_samples_come_from_the_members_and_are_reproducible(members):
    ens = DDMSeedEnsemble.from_members(members)
    o, a = linear_data(32, 6).observations, linear_data(32, 6).actions
    x = ens.sample(o, a, n=2, generator=torch.Generator().manual_seed(0))
    y = ens.sample(o, a, n=2, generator=torch.Generator().manual_seed(0))
    assert x.shape == (2, 32, 2) and torch.equal(x, y) and torch.isfinite(x).all()


def test_members_must_share_the_training_split(members):
    with pytest.raises(ValueError, match="at least 2 members"):
        DDMSeedEnsemble.from_members(members[:1])
    other = _member(0, linear_data(1500, 9))
    with pytest.raises(ValueError, match="member 1 was not fit on member 0's training data"):
        DDMSeedEnsemble.from_members([members[0], other])


def test_a_fitted_seed_ensemble_saves_loads_and_is_a_cached_dynamics_kind(tmp_path):
    from docirl.dynamics.ddm_seeds import DDMSeedsConfig
    from docirl.paper.store import load_or_train_dynamics

    data = linear_data(1200, 2)
    cfg = DDMSeedsConfig(members=2, seed=7, member=FEW)
    ens = DDMSeedEnsemble(2, 1, cfg)
    ens.fit(data, steps=60, progress=False)
    assert [m.config.seed for m in ens.members] == [7, 1007] and ens.steps_done == 120
    ens.save(str(tmp_path / "ens"))
    back = DDMSeedEnsemble.load(str(tmp_path / "ens"))
    o, a = data.observations[:16], data.actions[:16]
    g = lambda: torch.Generator().manual_seed(1)  # noqa: E731
    torch.testing.assert_close(back.uncertainty(o, a, M=3, generator=g())["epistemic"],
                               ens.uncertainty(o, a, M=3, generator=g())["epistemic"])
    with pytest.raises(ValueError, match="members must be >= 2"):
        DDMSeedsConfig(members=1)
    # the store fits it once (two smoke-budget members on a by-trajectory split), then loads it
    ends = np.zeros(len(data), bool)
    ends[99::100] = True
    data = Transitions(data.observations, data.actions, data.next_observations, data.rewards, data.terminals, ends)
    d = str(tmp_path / "cached")
    first = load_or_train_dynamics("ddm_seeds", data, get_budget("smoke"), 0, d, overrides={"members": 2}, progress=False)
    again = load_or_train_dynamics("ddm_seeds", data, get_budget("smoke"), 0, d, overrides={"members": 2}, progress=False)
    assert len(again) == 2 and again.steps_done == first.steps_done
    assert [m.config.seed for m in again.members] == [0, 1000] and not again.members[0].config.bayesian
