"""The DDM noise-range measurement (docirl.tuning.noise_range)."""

import json
import math

import numpy as np
import pytest

from docirl.tuning import noise_range as nr
from docirl.config import get_budget


def test_training_coverage_is_the_lognormal_tail():
    assert nr.training_coverage(math.exp(-1.2), -1.2, 1.2) == pytest.approx(0.5)
    assert nr.training_coverage(math.exp(-1.2 + 1.2 * 1.959964), -1.2, 1.2) == pytest.approx(0.025, abs=1e-6)
    # docirl's default: sigma_max = 20 is about 3.5 sd out, 0.02% of training at or above it
    assert nr.training_coverage(20.0, -1.2, 1.2) == pytest.approx(2.3e-4, rel=0.05)
    assert nr.training_coverage(20.0, 0.0, 1.2) > nr.training_coverage(20.0, -1.2, 1.2)
    with pytest.raises(ValueError, match="sigma > 0"):
        nr.training_coverage(0.0, -1.2, 1.2)


def _result(rmsd_by_case):
    cases = {}
    for name, (p_mean, by_sigma) in rmsd_by_case.items():
        cases[name] = {"case": name, "P_mean": p_mean, "P_std": 1.2, "fit_seconds": 1.0, "busy_cores_at_start": 0.0,
                       "sigma_max": {str(float(s)): {"rmsd": v, "rmsd_std": 0.01, "pearson_delta": 0.5,
                                                      "pearson_delta_std": 0.0} for s, v in by_sigma.items()}}
    return {"settings": {"dataset": "hopper-medium-v2", "budget": "smoke", "seed": 100, "steps": 10, "rows": 50,
                         "eval_draws": 2, "sigma_maxes": [5.0, 20.0]},
            "data_source": "stand-in", "hardware": "test", "threads": 1, "cases": cases}


def test_best_setting_and_the_comparison_sentence():
    result = _result({"b": (0.0, {20: 0.22, 5: 0.20}), "a": (-1.2, {5: 0.30, 20: 0.25})})
    assert nr.best_setting(result) == ("b", 5.0)
    sentence = nr.compare_with(result, 0.0, 5.0, reference=(-1.2, 20.0))
    assert sentence == ("P_mean 0 with sigma_max 5: one-sample RMSD 0.2000 ± 0.0100; this dataset's best: b with "
                        "sigma_max 5, 0.2000; P_mean -1.2 with sigma_max 20: 0.2500, so the first setting's RMSD is 0.80x that")
    assert "P_mean -0.6 with sigma_max 20 was not measured" in nr.compare_with(result, -0.6, 20.0)
    grid = nr.rmsd_grid(result)
    assert list(grid.index) == [-1.2, 0.0] and list(grid.columns) == [5.0, 20.0]
    assert grid.loc[-1.2, 20.0] == "0.2500 ± 0.0100"
    table = nr.noise_range_table(result)
    assert list(table.index) == [("a", 5.0), ("a", 20.0), ("b", 5.0), ("b", 20.0)]  # by P_mean, then sigma_max
    assert table.loc[("b", 5.0), "RMSD (1 sample)"] == "0.2000 ± 0.0100"
    with pytest.raises(ValueError, match="no measured case"):
        nr.best_setting(_result({}))


def test_common_best_is_the_lowest_mean_relative_rmsd_over_datasets():
    hopper = _result({"a": (-1.2, {5: 0.30, 20: 0.20}), "b": (0.0, {5: 0.10, 20: 0.12}), "c": (0.6, {5: 0.09})})
    cheetah = _result({"a": (-1.2, {5: 0.80, 20: 0.90}), "b": (0.0, {5: 0.70, 20: 0.60})})
    # c is best on hopper but not measured on halfcheetah; (0.0, 20): 1.2 and 1.0, (0.0, 5): 1.0 and 1.167
    p_mean, sigma_max, relative = nr.common_best({"hopper": hopper, "cheetah": cheetah})
    assert (p_mean, sigma_max) == (0.0, 5.0)
    assert relative == pytest.approx({"hopper": 1.0, "cheetah": 0.70 / 0.60})
    with pytest.raises(ValueError, match="every dataset"):
        nr.common_best({"hopper": _result({"c": (0.6, {5: 0.1})}), "cheetah": _result({"a": (-1.2, {5: 0.1})})})


def test_load_result_names_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.json.*noise_range"):
        nr.load_result(str(tmp_path / "missing.json"))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"cases": {}}))
    with pytest.raises(ValueError, match="bad.json.*settings"):
        nr.load_result(str(bad))


def test_sweep_restores_the_models_sampler(hopper_data):
    from docirl.dynamics.ddm import DDM
    from docirl.paper.model_configs import ddm_config_for

    ddm = DDM(hopper_data.obs_dim, hopper_data.act_dim, ddm_config_for(get_budget("smoke"), bayesian=False, train_steps=5))
    ddm.fit(hopper_data, progress=False)
    before = ddm.sampler_cfg
    out = nr.sweep_sigma_max(ddm, hopper_data, (2.0, 20.0), rows=100, eval_draws=2)
    assert ddm.sampler_cfg == before and set(out) == {"2.0", "20.0"}
    assert out["2.0"]["rmsd"] != out["20.0"]["rmsd"]  # the ceiling changes what is sampled
    assert all(np.isfinite(v["rmsd"]) and v["rmsd_std"] >= 0 for v in out.values())


def test_run_measurement_resumes_and_refuses(tmp_path, monkeypatch, hopper_data):
    monkeypatch.setattr("docirl.paper.data.load_dataset", lambda *a, **k: hopper_data)
    cases = nr.DEFAULT_CASES[:2]
    prefix = str(tmp_path / "noise")
    kw = dict(dataset="hopper-medium-v2", budget=get_budget("smoke"), seed=100, steps=5, rows=100, eval_draws=2,
              sigma_maxes=(5.0, 20.0))
    result = nr.run_measurement(prefix, cases=cases, **kw)
    assert list(result["cases"]) == [c.name for c in cases]
    assert [e["P_mean"] for e in result["cases"].values()] == [c.P_mean for c in cases]
    report = open(prefix + ".md").read()
    assert "Lowest one-sample RMSD" in report
    assert "--seed 100 --steps 5 --rows 100 --eval-draws 2 --p-means -1.2 -0.6 --out " in report  # how to redo it
    monkeypatch.setattr(nr, "measure_case", lambda *a, **k: pytest.fail("refit a finished case"))
    assert nr.run_measurement(prefix, cases=cases, **kw)["cases"].keys() == result["cases"].keys()
    with pytest.raises(ValueError, match="other settings"):
        nr.run_measurement(prefix, cases=cases, **{**kw, "steps": 6})
    with pytest.raises(ValueError, match="reported seeds"):
        nr.run_measurement(str(tmp_path / "other"), cases=cases, **{**kw, "seed": 0})


def test_ddm_defaults_are_the_committed_measurements_choice():
    """``DDMConfig``'s P_mean and sigma_max are what the committed measurements' rule chose."""
    import os

    from docirl.paper.model_configs import ddm_config_for
    from docirl.experiments.reporting import REPO_ROOT

    results = nr.committed_results(os.path.join(REPO_ROOT, "reports", "bench"))
    assert len(results) >= 2  # chosen on more than one dataset
    assert all(r["settings"]["seed"] >= 100 for r in results.values())  # on tuning seeds only
    p_mean, sigma_max, _ = nr.common_best(results)
    for budget in ("smoke", "cpu", "paper"):
        cfg = ddm_config_for(get_budget(budget))
        assert (cfg.P_mean, cfg.sigma_max) == (p_mean, sigma_max)
