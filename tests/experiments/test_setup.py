"""``docirl.experiments.setup``: a notebook's parameters resolved once."""

import os

import pytest

from docirl.config import get_budget
from docirl.experiments import setup


def test_defaults_come_from_the_budget_per_experiment(tmp_path):
    cfg, seeds, datasets, out_dir, results = setup("cpu", out_dir=str(tmp_path / "out"), results_dir=str(tmp_path / "r"),
                                                   experiment="dynamics")
    assert cfg is get_budget("cpu")
    assert seeds == list(cfg.dynamics_seeds) != list(cfg.seeds) and datasets == list(cfg.dynamics_datasets)
    assert os.path.isdir(os.path.join(out_dir, "figures")) and os.path.isdir(os.path.join(out_dir, "tables"))
    assert results == os.path.abspath(str(tmp_path / "r"))
    ablation = setup("cpu", out_dir=str(tmp_path / "out"), experiment="ablation")
    assert ablation.seeds == list(cfg.ablation_seeds) and ablation.datasets == list(cfg.ablation_datasets)


def test_what_is_asked_for_wins(tmp_path):
    s = setup(get_budget("smoke"), seeds=(3, 4), datasets=["walker2d-medium-v2"], out_dir=str(tmp_path))
    assert s.budget.name == "smoke" and s.seeds == [3, 4] and s.datasets == ["walker2d-medium-v2"]
    assert setup("smoke", datasets=[], out_dir=str(tmp_path)).datasets == ["hopper-medium-v2"]  # empty: default


def test_an_unknown_budget_names_the_valid_ones(tmp_path):
    with pytest.raises(KeyError, match="unknown budget 'nope'.*cpu"):
        setup("nope", out_dir=str(tmp_path))
