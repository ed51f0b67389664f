import json
import os

import pytest
import torch

from docirl.experiments import report_inputs
from docirl.experiments.runs import dynamics_dir, run_dir
from docirl.utils import FileFormatError


def _write_run(results, method, seed, rows, summary=None, dataset="hopper-medium-v2"):
    d = run_dir(results, "smoke", dataset, method, seed)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "metrics.csv"), "w") as f:
        f.write("iteration,eval_return_mean\n")
        for it, v in rows:
            f.write(f"{it},{v}\n")
    if summary is not None:
        with open(os.path.join(d, "summary.json"), "w") as f:
            json.dump(summary, f)


def test_curves_with_final_end_on_the_final_evaluation(tmp_path):
    results = str(tmp_path)
    _write_run(results, "mlirl", 0, [(1, ""), (2, 10.0), (4, 30.0)], {"iterations": 4, "final_return_mean": 33.0})
    _write_run(results, "mlirl", 1, [(2, 12.0), (4, 28.0)])  # not finished: keeps its periodic point
    it, values, seeds = report_inputs.curves_with_final(results, "smoke", "hopper-medium-v2", "mlirl", [0, 1, 2])
    assert seeds == [0, 1] and it.tolist() == [2.0, 4.0]
    assert values.tolist() == [[10.0, 33.0], [12.0, 28.0]]  # seed 0's last point: the summary, not 30
    # a final evaluation past the last logged row is appended
    _write_run(results, "clare", 0, [(2, 5.0)], {"iterations": 3, "final_return_mean": 7.0})
    it, values, _ = report_inputs.curves_with_final(results, "smoke", "hopper-medium-v2", "clare", [0])
    assert it.tolist() == [2.0, 3.0] and values.tolist() == [[5.0, 7.0]]
    it, values, seeds = report_inputs.curves_with_final(results, "smoke", "hopper-medium-v2", "ours", [0])
    assert it.size == 0 and values.size == 0 and seeds == []


def _write_history(results, kind, seed, hist):
    d = dynamics_dir(results, "smoke", "hopper-medium-v2", kind, seed)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "fit_history.json"), "w") as f:
        json.dump(hist, f)


def test_fit_histories_align_seeds_on_common_steps_and_name_bad_files(tmp_path):
    results = str(tmp_path)
    _write_history(results, "ddm", 0, {"step": [10, 20, 30], "heldout_pearson_delta": [0.1, 0.2, 0.3]})
    _write_history(results, "ddm", 1, {"step": [10, 20], "heldout_pearson_delta": [0.15, 0.25]})
    _write_history(results, "ensemble", 0, {"step": [1], "heldout_loss": [3.0]})  # no Pearson: left out
    out = report_inputs.fit_histories(results, "smoke", ["hopper-medium-v2"], ["ddm", "ensemble"], [0, 1, 2])
    steps, values, seeds = out["hopper-medium-v2", "ddm"]
    assert steps.tolist() == [10.0, 20.0] and values.tolist() == [[0.1, 0.2], [0.15, 0.25]] and seeds == [0, 1]
    assert ("hopper-medium-v2", "ensemble") not in out
    _write_history(results, "ddm", 2, {"step": [10, 20], "heldout_pearson_delta": [0.1]})
    with pytest.raises(ValueError, match="seed2.*fit_history.json.*'heldout_pearson_delta' has 1 entries"):
        report_inputs.fit_histories(results, "smoke", ["hopper-medium-v2"], ["ddm"], [2])
    with open(os.path.join(dynamics_dir(results, "smoke", "hopper-medium-v2", "ddm", 2), "fit_history.json"), "w") as f:
        f.write("{\"step\": [1")
    with pytest.raises(FileFormatError, match="fit_history.json.*truncated"):
        report_inputs.fit_histories(results, "smoke", ["hopper-medium-v2"], ["ddm"], [2])


def test_fit_histories_interpolate_seeds_whose_epochs_end_at_different_steps(tmp_path):
    # the ensemble logs once per epoch: 330 vs 320 steps per epoch on two train splits share only step 990/960's
    # neighbour 1000, which before drew the ensemble's mean as a single invisible point in Fig. 3
    results = str(tmp_path)
    _write_history(results, "ensemble", 0, {"step": [330, 660, 990, 1000], "heldout_pearson_delta": [0.3, 0.6, 0.9, 1.0]})
    _write_history(results, "ensemble", 1, {"step": [320, 640, 960, 1000], "heldout_pearson_delta": [0.32, 0.64, 0.96, 1.0]})
    steps, values, seeds = report_inputs.fit_histories(results, "smoke", ["hopper-medium-v2"], ["ensemble"], [0, 1])[
        "hopper-medium-v2", "ensemble"]
    assert steps.tolist() == [330.0, 660.0, 990.0, 1000.0] and seeds == [0, 1]
    assert values[0].tolist() == [0.3, 0.6, 0.9, 1.0]
    assert values[1] == pytest.approx([0.33, 0.66, 0.99, 1.0])  # seed 1 is value = step / 1000 between its points


class _Bayes(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.weight_mu = torch.nn.Parameter(torch.zeros(3, 4))
        self.weight_rho = torch.nn.Parameter(torch.zeros(3, 4))
        self.norm = torch.nn.LayerNorm(4)  # 8 parameters, counted once


class _Model:
    def __init__(self, module):
        self.module = module

    def modules_to_count(self):
        return [self.module]

    def num_parameters(self):
        return sum(p.numel() for p in self.module.parameters())


def test_parameter_counts_separate_the_bayesian_scales():
    models = {("hopper-medium-v2", "ddm", 0): _Model(_Bayes()), ("hopper-medium-v2", "ensemble", 0): _Model(torch.nn.Linear(4, 5))}
    counts = report_inputs.parameter_counts(models, ["hopper-medium-v2"], seed=0)
    assert list(counts.columns) == ["ddm", "ddm_means", "ensemble"]
    assert counts.loc["hopper-medium-v2"].tolist() == [12 + 12 + 8, 12 + 8, 25]


def test_irl_jobs_cover_the_grid():
    jobs = report_inputs.irl_jobs(["mlirl", "ours"], ["a", "b"], [0, 1])
    assert len(jobs) == 8 and jobs[0] == ("mlirl", "a", 0) and jobs[-1] == ("ours", "b", 1)


def test_expert_gap_table_averages_finished_runs(tmp_path):
    results = str(tmp_path)
    _write_run(results, "mlirl", 0, [(1, 1.0)], {"iterations": 1, "final_return_mean": 100.0})
    _write_run(results, "mlirl", 1, [(1, 1.0)], {"iterations": 1, "final_return_mean": 300.0})
    refs = {"hopper-medium-v2": {"random policy": 10.0, "expert": 1000.0}}
    gaps = report_inputs.expert_gap_table(results, "smoke", ["hopper-medium-v2"], {"ML-IRL": "mlirl", "CLARE": "clare"},
                                          [0, 1], refs)
    row = gaps.loc[("hopper-medium-v2", "ML-IRL")]
    assert row["return"] == 200.0 and row["fraction of expert"] == pytest.approx(0.2) and len(gaps) == 1
    assert report_inputs.expert_gap_table(results, "smoke", ["hopper-medium-v2"], {"CLARE": "clare"}, [0], refs).empty


def test_fit_time_table_averages_the_recorded_fits_and_counts_the_missing(tmp_path):
    from docirl.paper.store import FIT_TIME_FILE
    from docirl.measure.table1 import TABLE1_MODELS

    results = str(tmp_path)
    for seed, seconds in ((0, 100.0), (1, 140.0)):
        d = dynamics_dir(results, "smoke", "hopper-medium-v2", "ddm", seed)
        os.makedirs(d)
        with open(os.path.join(d, FIT_TIME_FILE), "w") as f:
            json.dump({"seconds": seconds, "torch_threads": 1, "steps": 200, "device": "cpu"}, f)
    models = {name: TABLE1_MODELS[name] for name in ("ddm", "ensemble")}
    table = report_inputs.fit_time_table(results, "smoke", ["hopper-medium-v2"], models, [0, 1, 2]).set_index("model")
    ddm = table.loc[TABLE1_MODELS["ddm"].label]
    assert ddm["fit seconds"] == "120±28" and ddm["gradient steps"] == "200" and ddm["seeds without a time"] == 1
    assert table.loc[TABLE1_MODELS["ensemble"].label, "fit seconds"] == "—"
