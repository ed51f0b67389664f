"""The dynamics cache's config key: precision at its fp32 default does not invalidate older models."""

import json
import os

import numpy as np
import pytest

from docirl.data.transitions import Transitions
from docirl.dynamics.store import load_or_train_dynamics

TINY = {"members": 3, "elites": 2, "hidden": (8, 8), "weight_decays": (1e-5, 1e-5, 1e-5), "max_steps": 5}


def _data(n=400, seed=0):
    r = np.random.default_rng(seed)
    s = r.normal(size=(n, 11)).astype(np.float32)
    a = r.uniform(-1, 1, (n, 3)).astype(np.float32)
    ends = np.zeros(n, bool)
    ends[99::100] = True
    return Transitions(s, a, s + 0.1 * a.sum(1, keepdims=True), np.zeros(n, np.float32), np.zeros(n, bool), ends)


def test_model_cached_before_the_precision_option_still_loads_for_fp32(tmp_path):
    d, data = str(tmp_path / "dyn"), _data()
    m1 = load_or_train_dynamics("ensemble", data, "smoke", 0, d, overrides=TINY, progress=False)
    meta_path = os.path.join(d, "model.json")
    with open(meta_path) as f:
        meta = json.load(f)
    assert meta["config"]["precision"] == "fp32"
    del meta["config"]["precision"]  # as a model.json written before the option existed
    with open(meta_path, "w") as f:
        json.dump(meta, f)
    m2 = load_or_train_dynamics("ensemble", data, "smoke", 0, d, overrides=TINY, progress=False)
    assert m2.steps_done == m1.steps_done and m2.config.precision == "fp32"  # loaded, not refit
    with pytest.raises(ValueError, match="different config"):
        load_or_train_dynamics("ensemble", data, "smoke", 0, d, overrides={**TINY, "precision": "bf16"},
                               progress=False)
