"""The experiment layer, and the one room the notebooks import (besides ``docirl.plots`` and what a
notebook teaches): the one-line ``setup``, the job grids (dynamics fits, IRL runs), the measurements
and tables, and saving figures and tables with their provenance (``reporting``).

Modules: ``setup`` (budget, seeds, datasets, output dirs), ``models`` (fit a grid of dynamics
models; a dataset with its held-out split and cached models), ``runs`` (IRL runs, resumable, and
their grid), ``parallel`` / ``parallel_ray`` / ``job_grid`` (the job backends), ``report`` (Tables
II-III, learning curves, reward scatters from the runs' files), ``reporting`` (figure and table
files with ``.meta.json`` provenance).
"""

from docirl.data import load_dataset
from docirl.data.registry import expert_demonstrations, parse_dataset_name, train_heldout_split
from docirl.data.stats import behaviour_returns, source_label, state_statistics, summary
from docirl.dynamics.analysis import (POLICY_PROBE, accuracy_vs_nfe, calibration_table, common_target_table,
                                      error_decomposition_table, error_noise_table, heldout_metrics, ood_table,
                                      probe_inputs, probe_uncertainties, spread_bias_ranking_table, tsr_table)
from docirl.experiments import bayes_tuning
from docirl.dynamics.ddm import ddm_config_for
from docirl.dynamics.sampler import SamplerConfig
from docirl.dynamics.table1 import PAPER_TABLE1, TABLE1_MODELS, paper_table1_frame, per_seed_frame, table1_frame, table1_metrics
from docirl.dynamics.store import cached_model, fit_job
from docirl.envs import get_task, normalized_score
from docirl.evaluate import random_policy_return
from docirl import conclusions, provenance
from docirl.experiments import reporting
from docirl.experiments.models import fit_models, prepare_models, seed_ensemble, seed_ensemble_jobs
from docirl.experiments.report import (PAPER_TABLE2, PAPER_TABLE3, TABLE2_METHODS, TABLE3_ROWS, learned_vs_true_reward,
                                       learning_curve, paper_table2, per_seed_values, read_summary, results_table,
                                       select_methods)
from docirl.experiments.report_inputs import (curves_with_final, expert_gap_table, fit_histories, fit_time_table, irl_jobs,
                                              parameter_counts, reference_returns)
from docirl.experiments.runs import run_experiments
from docirl.experiments.setup import Setup, setup
from docirl.irl.statistics import aggregate_comparison, score_matrices, statistics_frame
from docirl.policies import load as behaviour_policy
from docirl.policies.curves import learning_curve as behaviour_curve
from docirl.utils import mean_pm_std

__all__ = [
    "POLICY_PROBE", "PAPER_TABLE2", "PAPER_TABLE1", "TABLE1_MODELS", "bayes_tuning", "ddm_config_for", "paper_table1_frame",
    "per_seed_frame", "table1_frame", "table1_metrics", "PAPER_TABLE3", "TABLE2_METHODS", "TABLE3_ROWS", "SamplerConfig", "Setup", "accuracy_vs_nfe",
    "aggregate_comparison", "behaviour_curve", "behaviour_policy", "behaviour_returns", "cached_model",
    "calibration_table", "common_target_table", "error_decomposition_table", "error_noise_table",
    "spread_bias_ranking_table", "conclusions", "curves_with_final", "expert_demonstrations", "expert_gap_table",
    "fit_histories", "fit_time_table", "irl_jobs", "parameter_counts", "reference_returns", "fit_job", "fit_models", "get_task", "heldout_metrics",
    "learned_vs_true_reward", "learning_curve", "load_dataset", "mean_pm_std", "normalized_score", "ood_table",
    "paper_table2", "parse_dataset_name", "per_seed_values", "prepare_models", "seed_ensemble", "seed_ensemble_jobs", "probe_inputs",
    "probe_uncertainties", "provenance", "random_policy_return", "read_summary", "reporting", "results_table", "run_experiments",
    "score_matrices", "select_methods", "setup", "source_label", "state_statistics", "statistics_frame", "summary",
    "train_heldout_split", "tsr_table",
]
