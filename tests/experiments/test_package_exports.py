"""``docirl.experiments`` imports its re-exported names lazily: running one of its modules with
``python -m`` raises no runpy ``RuntimeWarning``, and every name it re-exported before still imports."""

import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

EXPORTED = (  # every name ``from docirl.experiments import X`` gave when the package imported eagerly
    "POLICY_PROBE", "PAPER_TABLE2", "PAPER_TABLE1", "TABLE1_MODELS", "bayes_tuning", "ddm_config_for",
    "paper_table1_frame", "per_seed_frame", "table1_frame", "table1_metrics", "PAPER_TABLE3", "TABLE2_METHODS",
    "TABLE3_ROWS", "SamplerConfig", "Setup", "accuracy_vs_nfe", "aggregate_comparison", "behaviour_curve",
    "behaviour_policy", "behaviour_returns", "cached_model", "calibration_table", "common_target_table",
    "error_decomposition_table", "error_noise_table", "spread_bias_ranking_table", "conclusions",
    "curves_with_final", "expert_demonstrations", "expert_gap_table", "fit_histories", "fit_time_table", "irl_jobs",
    "parameter_counts", "reference_returns", "fit_job", "fit_models", "get_task", "heldout_metrics",
    "learned_vs_true_reward", "learning_curve", "load_dataset", "mean_pm_std", "normalized_score", "ood_table",
    "paper_table2", "parse_dataset_name", "per_seed_values", "prepare_models", "seed_ensemble",
    "seed_ensemble_jobs", "probe_inputs", "probe_uncertainties", "provenance", "random_policy_return",
    "read_summary", "reporting", "results_table", "run_experiments", "score_matrices", "select_methods", "setup",
    "source_label", "state_statistics", "statistics_frame", "summary", "train_heldout_split", "tsr_table",
)


def _python(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_running_a_module_of_the_package_gives_no_runpy_warning():
    proc = _python("-W", "error::RuntimeWarning", "-m", "docirl.experiments.runs", "--help")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "RuntimeWarning" not in proc.stderr and "usage:" in proc.stdout


def test_every_previously_exported_name_still_imports_and_is_what_its_module_defines():
    code = f"""
import importlib, inspect, types
from docirl.experiments import {", ".join(EXPORTED)}
import docirl.experiments as pkg
assert sorted(pkg.__all__) == sorted({list(EXPORTED)!r}), sorted(set(pkg.__all__) ^ set({list(EXPORTED)!r}))
from docirl.experiments import reporting as r, conclusions as c, provenance as p, bayes_tuning as b
assert r is importlib.import_module("docirl.experiments.reporting") and c is importlib.import_module("docirl.conclusions")
assert p is importlib.import_module("docirl.provenance") and isinstance(b, types.ModuleType)
from docirl.policies import load
from docirl.policies.curves import learning_curve as behaviour_learning_curve
from docirl.experiments.report import learning_curve as report_learning_curve
assert behaviour_policy is load and behaviour_curve is behaviour_learning_curve
assert learning_curve is report_learning_curve
from docirl.experiments.runs import run_experiments as runs_run_experiments
assert run_experiments is runs_run_experiments
import docirl.experiments.setup  # the submodule of the same name does not replace the function
import sys
assert inspect.isfunction(pkg.setup) and inspect.isfunction(setup)
assert pkg.Setup is sys.modules["docirl.experiments.setup"].Setup
from docirl.experiments import run_records  # a submodule that is not re-exported
try:
    pkg.no_such_name
except AttributeError as exc:
    assert "no_such_name" in str(exc)
else:
    raise AssertionError("an unknown name must raise AttributeError")
print("ok")
"""
    proc = _python("-W", "error::RuntimeWarning", "-c", code)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stderr[-3000:]
