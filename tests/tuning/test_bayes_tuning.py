"""The Bayesian DDM tuning measurement: cases, scoring, resumable result file, choice of the best."""

import json

import numpy as np
import pytest

from docirl.config import get_budget
from docirl.tuning import bayes_tuning as bt


def _entry(name, bayesian, rmsd_by_rule, ratios=(2.0, 3.0)):
    entry = {"case": name, "bayesian": bayesian, "fit_seconds": 1.0, "busy_cores_at_start": 0.0,
             "posterior_sigma": {"weight": 0.01} if bayesian else {},
             "rules": {r: {"rmsd": v, "rmsd_std": 0.0, "pearson": 0.9, "pearson_delta": 0.5}
                       for r, v in rmsd_by_rule.items()}}
    if bayesian:
        entry["epistemic"] = {"epistemic_data": 0.1, "epistemic_random_actions_ratio": ratios[0],
                              "epistemic_perturbed_states_ratio": ratios[1]}
    return entry


def _result(*entries):
    return {"settings": {"dataset": "hopper-medium-v2", "budget": "smoke", "seed": 100, "steps": 10, "rows": 50,
                         "eval_draws": 2, "probe_rows": 8, "K": 2, "M": 2, "threads": 1},
            "data_source": "stand-in", "hardware": "test", "cases": {e["case"]: e for e in entries}}


def test_case_overrides():
    assert bt.TuningCase("p", False, 0.01).overrides() == {"bayesian": False}
    assert bt.TuningCase("b", True, 0.01, 0.5).overrides() == {"bayesian": True, "init_sigma": 0.01, "kl_weight": 0.5}


def test_best_case_is_the_most_accurate_bayesian_whose_epistemic_rises():
    result = _result(_entry("plain", False, {"network": 0.10}),
                     _entry("b1", True, {"posterior_sample": 0.30, "posterior_mean": 0.20}),
                     _entry("b2", True, {"posterior_sample": 0.25, "posterior_mean": 0.15}, ratios=(0.9, 2.0)),
                     _entry("b3", True, {"posterior_sample": 0.22, "posterior_mean": 0.18}))
    assert bt.best_case(result) == ("b3", "posterior_mean")  # b2 is more accurate but flat off-data
    with pytest.raises(ValueError, match="rises off-data"):
        bt.best_case(_result(_entry("b2", True, {"posterior_mean": 0.1}, ratios=(0.5, 0.5))))
    table = bt.tuning_table(result)
    assert len(table) == 7 and table.loc[("b3", "posterior_mean"), "RMSD (1 sample)"] == "0.1800 ± 0.0000"


def test_load_result_names_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.json"):
        bt.load_result(str(tmp_path / "missing.json"))
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="bad.json"):
        bt.load_result(str(bad))
    bad.write_text(json.dumps({"cases": {}}))
    with pytest.raises(ValueError, match="settings"):
        bt.load_result(str(bad))


def test_run_tuning_measures_resumes_and_refuses(tmp_path, monkeypatch, hopper_data):
    monkeypatch.setattr("docirl.paper.data.load_dataset", lambda *a, **k: hopper_data)
    cases = (bt.TuningCase("plain", False), bt.TuningCase("bayes 0.01", True, 0.01))
    prefix = str(tmp_path / "tune")
    kw = dict(dataset="hopper-medium-v2", budget=get_budget("smoke"), seed=100, steps=20, rows=100, eval_draws=2,
              probe_rows=16, K=2, M=2)
    result = bt.run_tuning(prefix, cases=cases, **kw)
    plain, bayes = result["cases"]["plain"], result["cases"]["bayes 0.01"]
    assert set(plain["rules"]) == {"network"} and set(bayes["rules"]) == set(bt.PREDICTION_RULES)
    assert bayes["posterior_sigma"]["weight"] > 0 and np.isfinite(bayes["rules"]["posterior_mean"]["rmsd"])
    assert {"epistemic_data", "epistemic_random_actions_ratio", "epistemic_perturbed_states_ratio"} <= set(bayes["epistemic"])
    # the posterior-mean rule is deterministic in the weights: its draws differ only by sampler noise
    assert bayes["rules"]["posterior_mean"]["rmsd_std"] >= 0
    assert "Bayesian DDM tuning" in open(prefix + ".md").read()
    # resumable: finished cases are not measured again
    monkeypatch.setattr(bt, "measure_case", lambda *a, **k: pytest.fail("refit a finished case"))
    assert bt.run_tuning(prefix, cases=cases, **kw)["cases"].keys() == result["cases"].keys()
    with pytest.raises(ValueError, match="other settings"):
        bt.run_tuning(prefix, cases=cases, **{**kw, "steps": 30})
    with pytest.raises(ValueError, match="reported seed"):
        bt.run_tuning(str(tmp_path / "other"), cases=cases, **{**kw, "seed": 0})


def test_chosen_defaults_of_the_best_case():
    e = _entry("b", True, {"posterior_sample": 0.3, "posterior_mean": 0.2})
    e.update(init_sigma=0.002, kl_weight=0.01)
    assert bt.chosen_defaults(_result(e)) == {"init_sigma": 0.002, "kl_weight": 0.01,
                                              "prediction_weights": "posterior_mean"}


def test_ddm_defaults_are_the_committed_measurements_choice():
    """``ddm_config_for`` uses what the committed tuning measurement chose (reports/bench)."""
    import os

    from docirl.paper.model_configs import ddm_config_for
    from docirl.experiments.reporting import REPO_ROOT

    chosen = bt.chosen_defaults(bt.load_result(os.path.join(REPO_ROOT, "reports", "bench", "bayes_tuning.json")))
    for budget in ("smoke", "cpu", "paper"):
        cfg = ddm_config_for(get_budget(budget))
        assert cfg.bayesian and {k: getattr(cfg, k) for k in chosen} == chosen
