"""The experiment layer, and the one room the notebooks import (besides ``docirl.plots`` and what a
notebook teaches): the one-line ``setup``, the job grids (dynamics fits, IRL runs), the campaign and
the ledger's records, the tables, and saving figures and tables with their provenance (``reporting``).
It re-exports what the notebooks use from ``docirl.paper`` (budget-sized data, model configs, the
model store), ``docirl.measure`` and ``docirl.tuning``.

Modules: ``setup`` (budget, seeds, datasets, output dirs), ``models`` (fit a grid of dynamics
models; a dataset with its held-out split and cached models), ``runs`` (IRL runs, resumable, and
their grid), ``parallel`` / ``parallel_ray`` / ``job_grid`` (the job backends), ``report`` (Tables
II-III, learning curves, reward scatters from the runs' files), ``reporting`` (figure and table
files with ``.meta.json`` provenance).
"""

import importlib
from typing import Any

# ``setup`` names both a submodule and the function re-exported under its name: imported here, the
# package attribute is the function, whatever imports ``docirl.experiments.setup`` later.
from docirl.experiments.setup import Setup, setup

# Everything else is imported on first use (``__getattr__``): ``python -m docirl.experiments.<module>``
# then does not import that module while importing the package (runpy's RuntimeWarning), and a
# notebook imports only what it uses.
_NAMES_BY_MODULE: dict[str, tuple[str, ...]] = {
    "docirl.paper.data": ("expert_demonstrations", "load_dataset", "train_heldout_split"),
    "docirl.data.registry": ("parse_dataset_name",),
    "docirl.data.stats": ("behaviour_returns", "source_label", "state_statistics", "summary"),
    "docirl.measure.analysis": ("POLICY_PROBE", "accuracy_vs_nfe", "calibration_table", "common_target_table",
        "error_decomposition_table", "error_noise_table", "heldout_metrics", "ood_table", "probe_inputs",
        "probe_uncertainties", "spread_bias_ranking_table", "tsr_table"),
    "docirl.paper.model_configs": ("ddm_config_for",),
    "docirl.dynamics.sampler": ("SamplerConfig",),
    "docirl.measure.table1": ("PAPER_TABLE1", "TABLE1_MODELS", "paper_table1_frame", "per_seed_frame",
        "table1_frame", "table1_metrics"),
    "docirl.paper.store": ("cached_model", "fit_job"),
    "docirl.envs": ("get_task", "normalized_score"),
    "docirl.evaluate": ("random_policy_return",),
    "docirl.experiments.models": ("fit_models", "prepare_models", "seed_ensemble", "seed_ensemble_jobs"),
    "docirl.experiments.report": ("PAPER_TABLE2", "PAPER_TABLE3", "TABLE2_METHODS", "TABLE3_ROWS",
        "learned_vs_true_reward", "learning_curve", "paper_table2", "per_seed_values", "read_summary",
        "results_table", "select_methods"),
    "docirl.experiments.report_inputs": ("curves_with_final", "expert_gap_table", "fit_histories",
        "fit_time_table", "irl_jobs", "parameter_counts", "reference_returns"),
    "docirl.experiments.runs": ("run_experiments",),
    "docirl.irl.statistics": ("aggregate_comparison", "score_matrices", "statistics_frame"),
    "docirl.utils": ("mean_pm_std",),
}
"""Re-exported names, by the module that defines them."""
_ALIASES: dict[str, tuple[str, str]] = {
    "behaviour_policy": ("docirl.policies", "load"),
    "behaviour_curve": ("docirl.policies.curves", "learning_curve"),
}
"""Names re-exported under another name: name -> (module, attribute)."""
_MODULES: dict[str, str] = {
    "bayes_tuning": "docirl.tuning.bayes_tuning",
    "conclusions": "docirl.conclusions",
    "provenance": "docirl.provenance",
    "reporting": "docirl.experiments.reporting",
}
"""Modules re-exported by name (``from docirl.experiments import reporting``)."""
_SOURCE: dict[str, tuple[str, str]] = {**{name: (module, name) for module, names in _NAMES_BY_MODULE.items()
                                           for name in names}, **_ALIASES}


def __getattr__(name: str) -> Any:
    """Import a re-exported name on first access and keep it in the package's namespace."""
    if name in _MODULES:
        value = importlib.import_module(_MODULES[name])
    elif name in _SOURCE:
        module, attribute = _SOURCE[name]
        value = getattr(importlib.import_module(module), attribute)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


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
