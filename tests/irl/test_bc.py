"""Behaviour cloning: it fits the demonstrations' actions, reads no reward, and runs, resumes and is
recorded through the same runner as the IRL methods."""

import os

import numpy as np
import pytest
import torch

from docirl import ledger
from docirl.data.transitions import Transitions
from docirl.experiments.runs import blind, run_dir, run_experiment
from docirl.irl.bc import BCConfig, BehaviourCloning
from docirl.paper.methods import method_config
from docirl.config import get_budget

DATASET = "hopper-medium-v2"
KW = dict(progress=False, overrides={"iterations": 4}, eval_every=2, eval_episodes=1)


def _linear_expert(n=2000, ds=4, da=2, seed=0):
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(n, ds)).astype(np.float32)
    w = rng.normal(size=(ds, da)).astype(np.float32) * 0.5
    act = np.tanh(obs @ w).astype(np.float32)
    done = np.zeros(n, bool)
    done[99::100] = True
    return Transitions(obs, act, obs + 0.01, np.full(n, np.nan, np.float32), np.zeros(n, bool), done), w


def test_bc_fits_the_demonstrated_actions_without_reading_a_reward():
    expert, w = _linear_expert()
    bc = BehaviourCloning(expert, expert, None, "hopper", BCConfig(iterations=3, updates_per_iteration=300,
                                                                   hidden=(64, 64), batch_size=128))
    first = bc.step()["bc_loss"]
    for _ in range(2):
        last = bc.step()["bc_loss"]
    assert last < first and bc.iteration == 3
    err = np.abs(bc.act(expert.observations[:500]) - expert.actions[:500]).mean()
    assert err < 0.1  # rewards are NaN throughout: BC never looks at them


def test_bc_resumes_bit_for_bit():
    expert, _ = _linear_expert()
    cfg = BCConfig(iterations=4, updates_per_iteration=20, hidden=(16,), batch_size=32)
    a = BehaviourCloning(expert, expert, None, "hopper", cfg, seed=3)
    for _ in range(4):
        a.step()
    b = BehaviourCloning(expert, expert, None, "hopper", cfg, seed=3)
    b.step(), b.step()
    state = b.state_dict()
    c = BehaviourCloning(expert, expert, None, "hopper", cfg, seed=99)
    c.load_state_dict(state)
    c.step(), c.step()
    for p, q in zip(a.actor.parameters(), c.actor.parameters()):
        assert torch.equal(p, q)
    with pytest.raises(ValueError, match="not of BC"):
        c.load_state_dict({**state, "name": "mlirl"})


@pytest.mark.parametrize("name", ["iterations", "updates_per_iteration", "batch_size"])
def test_bc_config_refuses_nonpositive_sizes(name):
    with pytest.raises(ValueError, match=f"BCConfig.{name}"):
        BCConfig(**{name: 0})


def test_the_bc_method_gets_the_budgets_actor_and_as_many_steps_as_sac():
    bc, mlirl = method_config("bc", DATASET, get_budget("cpu")), method_config("mlirl", DATASET, get_budget("cpu"))
    assert bc.spec.model_kind == "none"
    assert bc.learner.hidden == mlirl.learner.sac.hidden and bc.learner.batch_size == mlirl.learner.sac.batch_size
    assert bc.learner.iterations * bc.learner.updates_per_iteration == \
        mlirl.learner.iterations * mlirl.learner.sac_updates_per_iteration


def test_bc_runs_through_the_runner_and_is_recorded(tmp_path, data, expert):
    root = str(tmp_path / "ledger")
    s = run_experiment("bc", DATASET, "smoke", 0, str(tmp_path), data=data, expert=expert, ledger=root, **KW)
    d = run_dir(str(tmp_path), "smoke", DATASET, "bc", 0)
    assert s["iterations"] == 4 and np.isfinite(s["final_return_mean"])
    assert os.path.exists(os.path.join(d, "policy.pt")) and not os.path.exists(os.path.join(d, "reward.pt"))
    assert not os.path.exists(os.path.join(str(tmp_path), "smoke", "dynamics"))  # no model is fit
    (_, record), = ledger.iter_records(root)
    assert record["key"]["dynamics"] == {"kind": "none"} and record["result"]["reward_sample"] is None
    # interrupted after 2 iterations and resumed: the same final numbers
    other = str(tmp_path / "resumed")
    assert run_experiment("bc", DATASET, "smoke", 0, other, data=data, expert=expert, ledger="",
                          stop_after_iterations=2, **KW) is None
    resumed = run_experiment("bc", DATASET, "smoke", 0, other, data=data, expert=expert, ledger="", **KW)
    assert resumed["final_return_mean"] == s["final_return_mean"]
