import math

import numpy as np
import pytest
import torch

from docirl.data.transitions import Transitions
from docirl.measure.diagnostics import policy_diagnostics
from docirl.irl.methods import build_learner
from docirl.paper.methods import method_config
from docirl.config import get_budget


def _visited(data, rows=60, shift=0.0):
    """Transitions like an evaluation's: the first ``rows`` rows of ``data``, actions shifted."""
    sl = slice(0, rows)
    act = np.clip(data.actions[sl] + shift, -1, 1).astype(np.float32)
    timeouts = np.zeros(rows, bool)
    timeouts[[29, rows - 1]] = True
    return Transitions(data.observations[sl], act, data.next_observations[sl], data.rewards[sl],
                       np.zeros(rows, bool), timeouts)


@pytest.mark.parametrize("method", ["mlirl", "ours", "clare"])
def test_diagnostics_report_error_u_and_return_gap(method, hopper_data, hopper_expert, drift_model):
    learner = build_learner(method_config(method, "hopper-medium-v2", get_budget("smoke")), hopper_data, hopper_expert,
                            drift_model, "hopper", seed=0)
    learner.step()
    near, far = (policy_diagnostics(learner, _visited(hopper_data, shift=s)) for s in (0.0, 1.0))
    for d in (near, far):
        assert all(math.isfinite(v) for v in d.values())
        assert d["diag_return_gap"] == pytest.approx(d["diag_learned_return_model"] - d["diag_learned_return_env"])
    # DriftModel's u grows with |a|² and its one-step error does not depend on the action's size
    assert far["diag_u_ratio"] > near["diag_u_ratio"]
    assert ("diag_penalty_policy" in near) == (method != "clare")  # CLARE has no Bellman penalty
    state = torch.get_rng_state()
    policy_diagnostics(learner, _visited(hopper_data))
    assert torch.equal(state, torch.get_rng_state())  # torch's global generator untouched
    with pytest.raises(ValueError, match="no visited"):
        policy_diagnostics(learner, _visited(hopper_data, rows=60).subset(slice(0, 0)))


class _LoudDrift:
    """A model whose error grows with |a| (it adds 5 a to the first state dims) and whose u is
    ``sign`` |a|² (+1: u sees the error, -1: u ranks it backwards)."""

    def __init__(self, base, sign):
        self.base, self.sign = base, sign
        self.obs_dim, self.act_dim, self.device = base.obs_dim, base.act_dim, base.device

    def sample(self, obs, act, n=1, generator=None):
        out = self.base.sample(obs, act, n, generator)
        act = torch.as_tensor(act)
        out[..., :act.shape[-1]] += 5 * act
        return out

    def uncertainty(self, obs, act, generator=None, **kwargs):
        u = self.sign * torch.as_tensor(act).pow(2).sum(-1) + 10.0
        return {"mopo_max_sigma": u, "mopo_max_std": u, "ensemble_std": u, "ensemble_var": u}


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_diagnostics_rank_the_error_on_the_policy_states_by_u(sign, hopper_data, hopper_expert, drift_model):
    learner = build_learner(method_config("mlirl", "hopper-medium-v2", get_budget("smoke")), hopper_data, hopper_expert,
                            _LoudDrift(drift_model, sign), "hopper", seed=0)
    visited = _visited(hopper_data, rows=200)
    ramp = np.linspace(-1, 1, 200, dtype=np.float32)[:, None]  # actions from small to large |a|
    visited = Transitions(visited.observations, np.clip(visited.actions * 0 + ramp, -1, 1), visited.next_observations,
                          visited.rewards, visited.terminals, visited.timeouts)
    d = policy_diagnostics(learner, visited)
    assert sign * d["diag_u_error_spearman_policy"] > 0.5
    assert -1.0 <= d["diag_u_error_spearman_pooled"] <= 1.0
