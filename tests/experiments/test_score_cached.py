"""Scoring the cached Table I models without fitting any (docirl.experiments.score_cached)."""

import os

import pytest

from docirl.paper.data import load_dataset
from docirl.paper.store import cached_model, dynamics_dir
from docirl.measure.table1 import TABLE1_MODELS
from docirl.experiments.score_cached import main, score_cached
from docirl.config import get_budget


def test_scores_what_is_cached_and_lists_the_rest_without_fitting(tmp_path, capsys):
    results, ds = str(tmp_path), "hopper-medium-v2"
    spec = TABLE1_MODELS["ddm-plain"]
    cached_model(spec.kind, ds, load_dataset(ds, get_budget("smoke"), seed=0), get_budget("smoke"), 0, results,
                 overrides=spec.overrides, variant="ddm-plain")
    per_seed, sources, missing = score_cached(get_budget("smoke"), [ds], ["ddm-plain", "ensemble"], [0, 1], results, rows=500)
    assert list(per_seed) == [(ds, "ddm-plain")] and list(per_seed[ds, "ddm-plain"]) == [0]
    assert per_seed[ds, "ddm-plain"][0]["rmsd_sample"] > 0
    assert missing == [(ds, "ensemble", 0), (ds, "ddm-plain", 1), (ds, "ensemble", 1)]
    assert not os.path.exists(dynamics_dir(results, "smoke", ds, "ensemble", 0))  # nothing was fit
    assert "not D4RL" in sources[ds]
    main(["--budget", "smoke", "--datasets", ds, "--models", "ddm-plain", "--seeds", "0", "--results", results])
    out = capsys.readouterr().out
    assert "| hopper-medium-v2 | DDM (EDM, plain) |" in out and "missing (not cached): none" in out


def test_unknown_model_names_are_refused():
    with pytest.raises(KeyError, match="unknown models \\['ddm-huge'\\]"):
        score_cached(get_budget("smoke"), ["hopper-medium-v2"], ["ddm-huge"], [0])
