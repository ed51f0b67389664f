"""A budget is resolved once, at the entry point, and handed down as an object: a ``Budget`` that no
name resolves to (here a smoke budget renamed) runs a whole IRL job, fit included, and a notebook's
``setup`` hands it on unchanged. Any function below the entry that looked its budget up again by
name would raise ``KeyError: unknown budget``."""

from dataclasses import replace

import pytest

from docirl.config import get_budget
from docirl.experiments import setup
from docirl.experiments.runs import run_experiments
from docirl.paper.data import load_dataset
from docirl.paper.methods import method_config
from docirl.paper.model_configs import ddm_config_for

CUSTOM = replace(get_budget("smoke"), name="custom-budget", irl_iterations=1, dynamics_train_steps=40,
                 eval_episodes=1)


def test_the_custom_budget_has_no_name_to_resolve():
    with pytest.raises(KeyError, match="unknown budget 'custom-budget'"):
        get_budget("custom-budget")


def test_a_job_grid_at_a_budget_no_name_resolves_to_fits_and_runs(tmp_path):
    out = run_experiments([("mlirl", "hopper-medium-v2", 0)], CUSTOM, out_dir=str(tmp_path), workers=1,
                          progress=False, ledger="")
    summary = out[("mlirl", "hopper-medium-v2", 0)]
    assert summary["budget"] == "custom-budget" and summary["iterations"] == 1
    assert (tmp_path / "custom-budget" / "dynamics" / "hopper-medium-v2" / "ensemble" / "seed0" / "model.json").exists()


def test_setup_hands_the_resolved_budget_down_unchanged(tmp_path):
    s = setup(CUSTOM, out_dir=str(tmp_path / "reports"), results_dir=str(tmp_path / "results"), experiment="irl")
    assert s.budget is CUSTOM
    data = load_dataset("hopper-medium-v2", s.budget)
    assert data.meta["budget"] == "custom-budget" and len(data) == CUSTOM.dataset_transitions
    assert ddm_config_for(s.budget).train_steps == 40
    assert method_config("ours", "hopper-medium-v2", s.budget).learner.iterations == 1


def test_a_budget_name_below_the_entry_points_is_refused_naming_the_function():
    with pytest.raises(TypeError, match="method_config: budget must be a docirl.config.Budget"):
        method_config("ours", "hopper-medium-v2", "smoke")
    with pytest.raises(TypeError, match="ddm_config_for: budget must be a docirl.config.Budget"):
        ddm_config_for("smoke")
