"""Budgets: every per-budget size is a field (no code branches on a budget's name), and the
default datasets and seeds of each experiment are decided in one place."""

import dataclasses
import json

import pytest

from docirl.config import BUDGETS, EXPERIMENTS, IRLSizes, get_budget
from docirl.paper.model_configs import ddm_config_for
from docirl.paper.model_configs import ensemble_config_for
from docirl.paper.model_configs import score_sde_config_for
from docirl.irl.methods import METHODS
from docirl.paper.methods import method_config


def _configs(budget):
    out = {"ddm": dataclasses.asdict(ddm_config_for(budget)), "ensemble": dataclasses.asdict(ensemble_config_for(budget)),
           "score_sde": dataclasses.asdict(score_sde_config_for(budget))}
    for m in METHODS:
        for ds in ("hopper-medium-v2", "halfcheetah-medium-v2", "walker2d-medium-expert-v2", "ant-expert-v2"):
            out[m, ds] = method_config(m, ds, budget).to_dict()
    return json.loads(json.dumps({str(k): v for k, v in out.items()}, default=str))


@pytest.mark.parametrize("name", sorted(BUDGETS))
def test_a_renamed_budget_configures_everything_alike(name):
    """The name is only a label: a copy under another name gives every model and method the same config."""
    renamed = dataclasses.replace(get_budget(name), name=f"my-{name}")
    assert _configs(renamed) == _configs(get_budget(name))


def test_budgets_differ_where_their_fields_do():
    assert ddm_config_for(get_budget("smoke")).hidden == get_budget("smoke").ddm_hidden == 64
    assert ddm_config_for(get_budget("cpu")).hidden == 256
    assert ddm_config_for(get_budget("paper")).sampler_steps == 4 and ddm_config_for(get_budget("cpu")).sampler_steps == 3
    assert method_config("mlirl", "hopper-medium-v2", get_budget("smoke")).learner.horizon == 5  # capped at smoke
    assert method_config("mlirl", "hopper-medium-v2", get_budget("cpu")).learner.horizon == 43


def test_rollout_batch_rules():
    up = IRLSizes(1, (8,), 8, (8,), 8, (1, 1), (1, 1), rollout_transitions=5000)
    down = dataclasses.replace(up, rollout_transitions=256, rollout_round_up=False)
    fixed = dataclasses.replace(up, rollout_starts=50_000)
    assert up.rollout_batch(6) == 834 and down.rollout_batch(5) == 51 and fixed.rollout_batch(43) == 50_000
    assert down.rollout_batch(1000) == 1
    assert dataclasses.replace(up, horizon_cap=5).horizon(43) == 5 and up.horizon(43) == 43


def test_default_datasets_and_seeds_per_experiment():
    cpu = get_budget("cpu")
    assert cpu.default_datasets("irl") == cpu.datasets
    assert cpu.default_datasets("dynamics") == cpu.dynamics_datasets
    assert cpu.default_datasets("ablation") == cpu.ablation_datasets
    assert get_budget("smoke").default_datasets("dynamics") == get_budget("smoke").datasets  # none of its own
    assert cpu.default_datasets("comparison") == (cpu.comparison_datasets or cpu.datasets)
    wider = dataclasses.replace(cpu, comparison_datasets=cpu.datasets + ("walker2d-medium-v2",))
    assert wider.default_datasets("comparison")[-1] == "walker2d-medium-v2" and wider.default_datasets("irl") == cpu.datasets
    assert cpu.default_seeds("ablation") == cpu.ablation_seeds and cpu.default_seeds("irl") == cpu.seeds
    assert set(EXPERIMENTS) == {"irl", "dynamics", "ablation", "comparison"}
    with pytest.raises(KeyError, match="unknown experiment 'table9'"):
        cpu.default_datasets("table9")
    with pytest.raises(KeyError, match="unknown experiment"):
        cpu.default_seeds("table9")
