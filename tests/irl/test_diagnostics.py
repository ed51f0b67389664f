import math

import numpy as np
import pytest
import torch

from docirl.data.transitions import Transitions
from docirl.irl.diagnostics import policy_diagnostics
from docirl.irl.methods import build_learner, method_config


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
    learner = build_learner(method_config(method, "hopper-medium-v2", "smoke"), hopper_data, hopper_expert,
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
