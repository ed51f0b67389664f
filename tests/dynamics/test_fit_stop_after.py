"""``fit(stop_after=k)`` is the first k steps of the full fit, schedule included: what verify reruns."""

import pytest

from docirl.paper.store import dynamics_factory
from docirl.config import get_budget


@pytest.mark.parametrize("kind, overrides", [("score_sde", {"sde": "vp"}), ("ddm", {"lr_schedule": "cosine"})])
def test_stop_after_reproduces_the_beginning_of_the_full_fit(kind, overrides, hopper_data):
    cls, config_for = dynamics_factory(kind)
    cfg = config_for(get_budget("smoke"), seed=0, eval_every=20, **overrides)
    train, heldout = hopper_data, hopper_data
    full = cls(train.obs_dim, train.act_dim, cfg).fit(train, heldout, steps=100, progress=False)
    part = cls(train.obs_dim, train.act_dim, cfg).fit(train, heldout, steps=100, progress=False, stop_after=40)
    assert part["step"] == [20, 40]
    for key, values in part.items():
        assert values == full[key][:2], key
    shorter = cls(train.obs_dim, train.act_dim, cfg).fit(train, heldout, steps=40, progress=False)
    assert shorter["train_loss"][1] != full["train_loss"][1]  # a shorter fit is not its beginning
