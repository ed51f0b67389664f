"""Collecting IRL runs into Table II / III, learning curves and reward scatters (notebooks 05-06).

Reads only what ``docirl.experiments.runs.run_experiment`` wrote; evaluation-side code, so it may read true
rewards (the learner never does).
"""

from __future__ import annotations

import csv
import os
from typing import Iterable, Optional

import numpy as np

from docirl.irl.methods import TABLE2_METHODS, TABLE3_ROWS  # the table labels live with the methods
from docirl.irl.statistics import per_seed_frame
from docirl.experiments.runs import SUMMARY, run_dir
from docirl.utils import load_torch_state, mean_pm_std, read_json

# Table II of the paper (raw returns on D4RL), keyed by (level, task) then method.
PAPER_TABLE2 = {
    ("medium", "ant"): {"mlirl": "2058.46±358.88", "clare": "1118.39±218.00", "ours": "2330.81±178.01"},
    ("medium", "halfcheetah"): {"mlirl": "7568.51±225.79", "clare": "2028.21±344.06", "ours": "7243.90±497.83"},
    ("medium", "hopper"): {"mlirl": "1592.11±616.00", "clare": "3015.37±474.48", "ours": "2089.00±221.73"},
    ("medium", "walker2d"): {"mlirl": "3870.18±531.32", "clare": "3263.28±160.62", "ours": "4008.65±362.00"},
    ("medium-expert", "ant"): {"mlirl": "3027.22±509.98", "clare": "2494.97±417.53", "ours": "3368.24±223.89"},
    ("medium-expert", "halfcheetah"): {"mlirl": "11129.60±555.35", "clare": "4509.00±433.35", "ours": "11211.83±459.43"},
    ("medium-expert", "hopper"): {"mlirl": "1874.49±625.99", "clare": "2336.08±245.78", "ours": "1949.64±322.17"},
    ("medium-expert", "walker2d"): {"mlirl": "3876.19±745.65", "clare": "2491.64±470.64", "ours": "4004.73±261.80"},
    ("expert", "ant"): {"mlirl": "3718.28±486.13", "clare": "2627.43±257.77", "ours": "4320.35±296.57"},
    ("expert", "halfcheetah"): {"mlirl": "11890.86±428.94", "clare": "4594.58±257.96", "ours": "11280.79±427.37"},
    ("expert", "hopper"): {"mlirl": "3115.11±253.36", "clare": "2773.59±282.11", "ours": "2918.14±440.65"},
    ("expert", "walker2d"): {"mlirl": "3953.80±548.66", "clare": "2360.87±410.09", "ours": "4149.06±218.33"},
}

# Table III of the paper (medium-expert datasets, raw returns), keyed by row then task.
PAPER_TABLE3 = {
    "Ours": {"ant": "3368.24±223.89", "halfcheetah": "11211.83±459.43", "walker2d": "4004.73±261.80"},
    "Off. ML-IRL original": {"ant": "3027.22±509.98", "halfcheetah": "11129.60±555.35", "walker2d": "3876.19±745.75"},
    "Off. ML-IRL+DDM": {"ant": "3256.45±355.92", "halfcheetah": "11198.45±475.22", "walker2d": "3922.34±396.19"},
    "CLARE original": {"ant": "2494.97±417.53", "halfcheetah": "4509.00±433.35", "walker2d": "2491.64±470.64"},
    "CLARE+DDM": {"ant": "2669.87±267.14", "halfcheetah": "6079.41±447.33", "walker2d": "2517.13±390.26"},
    "CLARE+DDM+TSR": {"ant": "2862.96±348.46", "halfcheetah": "7643.55±457.20", "walker2d": "2914.71±385.19"},
}

def select_methods(table: dict[str, str], methods: Optional[Iterable[str]] = None) -> dict[str, str]:
    """The rows of ``table`` (label -> docirl method, e.g. ``TABLE2_METHODS``) whose method is in
    ``methods`` (docirl names or aliases; None: all of them), in the table's order. A clear error names
    the argument (``methods``, ``--methods``) when a name is unknown or not in the table."""
    from docirl.irl.methods import canonical_method

    if methods is None:
        return dict(table)
    names = [methods] if isinstance(methods, str) else list(methods)
    try:
        wanted = {canonical_method(m) for m in names}
    except KeyError as exc:
        raise KeyError(f"methods (--methods): {exc.args[0]}") from None
    missing = sorted(wanted - set(table.values()))
    if missing or not wanted:
        raise ValueError(f"methods (--methods): {missing or 'an empty selection'} not among this table's methods "
                         f"{list(table.values())}")
    return {label: m for label, m in table.items() if m in wanted}


def paper_table2(datasets: Iterable[str]):
    """The paper's Table II cells for ``datasets`` (labelled as the paper's, D4RL)."""
    import pandas as pd

    from docirl.data.registry import parse_dataset_name

    rows = {}
    for ds in datasets:
        task, level = parse_dataset_name(ds)
        rows[ds] = {f"{label} (paper, D4RL)": PAPER_TABLE2[(level, task)][key]
                    for label, key in (("Off. ML-IRL", "mlirl"), ("CLARE", "clare"), ("Ours", "ours"))}
    df = pd.DataFrame(rows).T
    df.index.name = "dataset"
    return df


def read_summary(results: str, budget: str, dataset: str, method: str, seed: int) -> Optional[dict]:
    """The run's summary.json, or None when the run has not completed."""
    path = os.path.join(run_dir(results, budget, dataset, method, seed), SUMMARY)
    if not os.path.exists(path):
        return None
    return read_json(path, "a finished IRL run's summary.json")


def cell(values: Iterable[float], digits: int = 1) -> str:
    """'mean±std (n seeds)', std the sample std (ddof = 1), or 'not run' when there are no values."""
    v = [x for x in values if x is not None and np.isfinite(x)]
    if len(v) == 0:
        return "not run"
    return mean_pm_std(v, digits, ddof=1) + ("" if len(v) == 1 else f" ({len(v)} seeds)")


def results_table(results: str, budget: str, datasets: Iterable[str], methods: dict[str, str],
                  seeds: Iterable[int], key: str = "final_return_mean", digits: int = 1):
    """DataFrame: one row per dataset, one column per method label; cells 'mean±std' over seeds."""
    datasets = list(datasets)
    return cells_table(per_seed_values(results, budget, datasets, methods, seeds, key), methods, datasets, digits)


def normalised_return(ret: float, references: dict) -> float:
    """100 (R - R_random) / (R_expert - R_random) (``references``: ``reference_returns``' dict): the
    score of the tuning rule and of Table II's normalised cells on the stand-in."""
    lo, hi = references["random policy"], references["expert"]
    return 100.0 * (ret - lo) / (hi - lo)


def normalised_per_seed(raw, d4rl, references: dict, d4rl_data: dict):
    """Per-seed normalised scores (``per_seed_frame`` form, plus ``scale``): on a stand-in dataset
    100 (R - R_random) / (R_expert - R_random) with the stand-in's own random and expert returns
    (``references[dataset]``, ``docirl.experiments.report_inputs.reference_returns``); on D4RL data
    D4RL's normalised score (``d4rl``, the runs' ``final_normalized_mean``). ``raw``: the raw returns;
    ``d4rl_data[dataset]``: whether the dataset is D4RL's."""
    out = raw.copy()
    d4 = d4rl.set_index(["dataset", "method", "seed"])["value"]
    for i, row in out.iterrows():
        if d4rl_data.get(row["dataset"], False):
            out.at[i, "value"] = d4.get((row["dataset"], row["method"], row["seed"]), float("nan"))
            out.at[i, "scale"] = "D4RL reference scores"
        else:
            ref = references[row["dataset"]]
            out.at[i, "value"] = (normalised_return(row["value"], ref) if ref["expert"] != ref["random policy"]
                                  else float("nan"))
            out.at[i, "scale"] = "the stand-in's own random and expert returns"
    return out


def cells_table(per_seed, methods: dict[str, str], datasets: Iterable[str], digits: int = 1):
    """``results_table``'s layout from a ``per_seed_frame``: one row per dataset, one column per
    method label, cells 'mean±std (n seeds)'."""
    import pandas as pd

    values = per_seed.groupby(["dataset", "method"], sort=False)["value"].apply(list)
    datasets = list(datasets)
    rows = {ds: {label: cell(values.get((ds, label), []), digits) for label in methods} for ds in datasets}
    df = pd.DataFrame(rows).T
    df.index.name = "dataset"
    return df


def per_seed_values(results: str, budget: str, datasets: Iterable[str], methods: dict[str, str],
                    seeds: Iterable[int], key: str = "final_return_mean"):
    """``docirl.irl.statistics.per_seed_frame`` of the finished runs' ``key`` (from each run's
    summary.json); ``methods``: label -> method name; a run that has not finished is NaN."""
    seeds = list(seeds)
    return per_seed_frame({(ds, label): {s: (read_summary(results, budget, ds, m, s) or {}).get(key) for s in seeds}
                           for ds in datasets for label, m in methods.items()})


def learning_curve(results: str, budget: str, dataset: str, method: str, seeds: Iterable[int],
                   key: str = "eval_return_mean"):
    """(iterations [T], per-seed values [S, T]) of ``key`` on the evaluation iterations."""
    curves = []
    for s in seeds:
        path = os.path.join(run_dir(results, budget, dataset, method, s), "metrics.csv")
        if not os.path.exists(path):
            continue
        with open(path) as f:
            rows = [r for r in csv.DictReader(f) if r.get(key) not in (None, "", "nan")]
        curves.append(([int(float(r["iteration"])) for r in rows], [float(r[key]) for r in rows]))
    if not curves:
        return np.zeros(0), np.zeros((0, 0))
    t = min(len(c[0]) for c in curves)
    return np.asarray(curves[0][0][:t]), np.asarray([c[1][:t] for c in curves])


def learned_vs_true_reward(results: str, budget: str, dataset: str, method: str, seed: int, data,
                           rows: Optional[int] = None):
    """(true rewards, learned rewards) on the first rows of ``data`` (the expert demonstrations) for a
    finished run: its ``reward_sample.json`` (``docirl.experiments.run_records``: the learned reward on
    the first ``REWARD_SAMPLE_ROWS`` expert tuples, also what a run restored from the ledger has), or,
    for a run finished before samples were kept, its ``reward.pt`` evaluated there. ``rows`` caps the
    rows (default: the sample's)."""
    from docirl.experiments.run_records import REWARD_SAMPLE_ROWS, read_reward_sample
    from docirl.irl.reward import RewardConfig, RewardNet

    directory = run_dir(results, budget, dataset, method, seed)
    sample = read_reward_sample(directory)
    if sample is not None:
        n = min(rows or sample["rows"], sample["rows"], len(data))
        return data.rewards[:n].astype(np.float64), np.asarray(sample["learned"][:n], np.float64)
    cfg = read_json(os.path.join(directory, "config.json"), "an IRL run's config.json",
                    keys=("method_config",))["method_config"]["learner"]["reward"]
    cfg["hidden"] = tuple(cfg["hidden"])
    net = RewardNet(data.obs_dim, data.act_dim, RewardConfig(**cfg))
    net.load_state_dict(load_torch_state(os.path.join(directory, "reward.pt"), "a reward-net state_dict"))
    n = min(rows or REWARD_SAMPLE_ROWS, len(data))
    return data.rewards[:n].astype(np.float64), net.predict_numpy(data.observations[:n], data.actions[:n])
