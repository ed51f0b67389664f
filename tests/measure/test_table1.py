"""Table I: one-sample and mean-prediction metrics, sample std over seeds, the paper's orderings."""

import numpy as np
import pytest
import torch

from docirl.data.transitions import Transitions
from docirl.dynamics.base import prediction_metrics
from docirl.measure.table1 import (PAPER_TABLE1, TABLE1_MODELS, mean_pm_sample_std, mean_prediction,
                                    ordering_cell, paper_table1_frame, per_seed_frame, table1_frame,
                                    table1_metrics)
from docirl.paper.store import dynamics_factory
from docirl.config import get_budget


def _data(n=300, seed=0):
    r = np.random.default_rng(seed)
    s = r.normal(size=(n, 4)).astype(np.float32)
    a = r.uniform(-1, 1, (n, 2)).astype(np.float32)
    ends = np.zeros(n, bool)
    ends[49::50] = True
    nxt = s + 0.3 * a.sum(1, keepdims=True) + 0.01 * r.normal(size=s.shape).astype(np.float32)
    return Transitions(s, a, nxt, np.zeros(n, np.float32), np.zeros(n, bool), ends)


def _fit(kind, overrides):
    cls, config_for = dynamics_factory(kind)
    data = _data()
    model = cls(data.obs_dim, data.act_dim, config_for(get_budget("smoke"), **overrides))
    model.fit(data, progress=False)
    return model, _data(100, seed=1)


def test_every_table1_model_kind_is_a_cached_dynamics_kind():
    for spec in TABLE1_MODELS.values():
        cls, config_for = dynamics_factory(spec.kind)
        assert all(getattr(config_for(get_budget("smoke"), **spec.overrides), k) == v for k, v in spec.overrides.items())
    assert {"ensemble", "ddm", "ddm-plain", "score-ve", "score-vp", "score-subvp"} <= set(TABLE1_MODELS)


def test_ensemble_mean_prediction_is_the_elite_mean():
    ens, held = _fit("ensemble", {"members": 3, "elites": 2, "hidden": (8, 8), "weight_decays": (1e-5,) * 3,
                                  "max_steps": 20})
    obs, act = torch.as_tensor(held.observations), torch.as_tensor(held.actions)
    means, _ = ens.predict_members(obs, act)
    expected = means[list(ens.elites)].mean(0)
    torch.testing.assert_close(mean_prediction(ens, obs, act, 8, torch.Generator().manual_seed(0)), expected)
    m = table1_metrics(ens, held, seed=0)
    assert m["rmsd_mean"] == pytest.approx(prediction_metrics(expected, obs, torch.as_tensor(held.next_observations))["rmsd"])
    assert set(m) == {f"{k}_{w}" for k in ("rmsd", "pearson", "pearson_delta") for w in ("sample", "mean")}
    # the mean of the elites is closer to the truth than one noisy random-elite draw
    assert m["rmsd_mean"] < m["rmsd_sample"]


def test_ddm_mean_prediction_averages_samples():
    ddm, held = _fit("ddm", {"bayesian": False, "train_steps": 30})
    obs, act = torch.as_tensor(held.observations), torch.as_tensor(held.actions)
    got = mean_prediction(ddm, obs, act, 5, torch.Generator().manual_seed(3))
    want = ddm.sample(obs, act, n=5, generator=torch.Generator().manual_seed(3)).mean(0)
    torch.testing.assert_close(got, want)


def test_score_sde_row_scores():
    model, held = _fit("score_sde", {"sde": "ve", "train_steps": 20, "sampler_steps": 5})
    m = table1_metrics(model, held, rows=50, seed=0, n_mean=2)
    assert all(np.isfinite(v) for v in m.values())


def test_mean_pm_sample_std_uses_ddof_1():
    assert mean_pm_sample_std([1.0, 2.0, 3.0]) == "2.000±1.000"  # population std would be 0.816
    assert mean_pm_sample_std([0.5]) == "0.500 (1 seed)"
    assert mean_pm_sample_std([]) == "n/a"


def _metrics(rmsd, pearson):
    return {"rmsd_sample": rmsd, "pearson_sample": pearson, "pearson_delta_sample": pearson,
            "rmsd_mean": rmsd, "pearson_mean": pearson, "pearson_delta_mean": pearson}


def test_ordering_cell_compares_with_the_paper():
    # walker2d in the paper: DDM better in both metrics
    cell = ordering_cell("walker2d", {"rmsd": 0.3, "pearson": 0.99}, {"rmsd": 0.4, "pearson": 0.98})
    assert cell == "RMSD: paper DDM better, ours DDM better (yes); Pearson: paper DDM better, ours DDM better (yes)"
    # hopper in the paper: ensemble better in RMSD, Pearson tied
    cell = ordering_cell("hopper", {"rmsd": 0.3, "pearson": 0.99}, {"rmsd": 0.4, "pearson": 0.98})
    assert cell.startswith("RMSD: paper Ensemble better, ours DDM better (no)")
    assert "Pearson: paper tie, ours DDM better (no)" in cell
    # ours tie when the gap is within the tolerance (seed noise)
    cell = ordering_cell("hopper", {"rmsd": 0.3, "pearson": 0.99}, {"rmsd": 0.4, "pearson": 0.98},
                         {"rmsd": 0.0, "pearson": 0.02})
    assert "Pearson: paper tie, ours tie (yes)" in cell


def test_table1_frame_rows_paper_columns_and_ordering():
    per_seed = {("ant-medium-v2", "ensemble"): {0: _metrics(0.8, 0.7), 1: _metrics(0.9, 0.72), 2: _metrics(0.85, 0.71)},
                ("ant-medium-v2", "ddm"): {0: _metrics(0.5, 0.9), 1: _metrics(0.4, 0.88), 2: _metrics(0.45, 0.89)},
                ("ant-medium-v2", "score-vp"): {0: _metrics(0.6, 0.8), 1: _metrics(0.6, 0.8), 2: _metrics(0.6, 0.8)}}
    sources = {"ant-medium-v2": "D4RL (ant_medium-v2.hdf5)"}
    t = table1_frame(per_seed, sources)
    assert list(t.index) == [("ant-medium-v2", TABLE1_MODELS[k].label) for k in ("ensemble", "ddm", "score-vp")]
    ddm = t.loc[("ant-medium-v2", TABLE1_MODELS["ddm"].label)]
    assert ddm["RMSD ↓ (1 sample)"] == "0.450±0.050" and ddm["data"].startswith("D4RL")
    paper = PAPER_TABLE1["ant"]["Diffusion"]
    assert ddm["paper RMSD (D4RL)"] == f"{paper[0]:.3f}±{paper[1]:.3f}"
    assert ddm["paper's ordering reproduced (1 sample)"].count("(yes)") == 2
    vp = t.loc[("ant-medium-v2", TABLE1_MODELS["score-vp"].label)]
    assert vp["paper RMSD (D4RL)"] == "—" and vp["paper's ordering reproduced (1 sample)"] == ""
    long = per_seed_frame(per_seed, sources)
    assert len(long) == 9 and set(long["seed"]) == {0, 1, 2}
    assert paper_table1_frame().shape == (2, 4)
