"""The DDM's noise range, measured on a tuning seed: the sampler's ``sigma_max`` against the training
distribution of noise levels (``P_mean``, ``P_std``).

EDM (Karras et al. 2022) trains the denoiser on ln sigma ~ N(P_mean, P_std^2) (Eq. 4 of the paper,
``docirl.dynamics.edm``) and samples from sigma_max down. With EDM's defaults (P_mean = -1.2,
P_std = 1.2, z-scored targets) only 0.2% of training sees sigma >= 10 and sigma_max = 20 is 3.5 sd
out, so the sampler's first network evaluation is at a noise level training rarely visits. This
module measures whether that costs accuracy:

* for each training distribution (``NoiseCase``), the budget's *plain* DDM is fitted on the split and
  initialisation of a tuning seed (no report uses it);
* each fit is sampled with the budget's rollout sampler (Euler, its steps) from every ``sigma_max`` of
  a sweep, and scored by one-sample held-out RMSD and Pearson of Δs (mean ± sample std over
  ``eval_draws`` evaluation seeds, ``docirl.measure.analysis.heldout_metrics``);
* next to each sigma_max: the fraction of training noise levels at or above it
  (``training_coverage``).

Results go to a resumable JSON (one entry per case, written atomically after each fit) and a
Markdown report next to it; notebook 02 shows the table::

    python -m docirl.tuning.noise_range --dataset hopper-medium-v2 --budget cpu --seed 100 \\
        --out reports/bench/noise_range

``DDMConfig.sigma_max`` and ``DDMConfig.P_mean`` record what this chose.
"""

from __future__ import annotations

from docirl.config import BUDGETS, Budget, get_budget

import argparse
import math
import os
import time
from dataclasses import dataclass
from typing import Iterable, Optional

import numpy as np
import torch

SIGMA_MAX_SWEEP: tuple[float, ...] = (2.0, 5.0, 10.0, 20.0, 80.0)
"""Sampler noise ceilings tried (80 is EDM's image default, 20 docirl's)."""


@dataclass(frozen=True)
class NoiseCase:
    """One training distribution of noise levels."""

    name: str
    """Label in the report (and key in the result file)."""
    P_mean: float
    """Mean of ln sigma during training (``DDMConfig.P_mean``)."""
    P_std: float = 1.2
    """Std of ln sigma during training (``DDMConfig.P_std``)."""


DEFAULT_CASES: tuple[NoiseCase, ...] = (
    NoiseCase("P_mean=-1.2 (EDM's)", -1.2),
    NoiseCase("P_mean=-0.6", -0.6),
    NoiseCase("P_mean=0.0", 0.0),
    NoiseCase("P_mean=0.6", 0.6),
    NoiseCase("P_mean=1.2", 1.2),
)
"""The committed measurement's training distributions (why the last two were added:
docs/measurement-log.md#ddm-noise-range)."""


def training_coverage(sigma: float, p_mean: float, p_std: float) -> float:
    """P(sigma_train >= sigma) for ln sigma_train ~ N(p_mean, p_std^2)."""
    if sigma <= 0 or p_std <= 0:
        raise ValueError(f"training_coverage needs sigma > 0 and p_std > 0, got {sigma}, {p_std}")
    return 0.5 * math.erfc((math.log(sigma) - p_mean) / (p_std * math.sqrt(2.0)))


def sweep_sigma_max(ddm, heldout, sigma_maxes: Iterable[float], rows: int, eval_draws: int) -> dict[str, dict]:
    """One-sample held-out RMSD / Pearson Δs of ``ddm`` with its rollout sampler started from each
    ``sigma_max``: ``{str(sigma_max): {rmsd, rmsd_std, pearson_delta, pearson_delta_std}}`` over
    evaluation seeds 0 .. eval_draws-1. The model's own sampler is restored afterwards."""
    from dataclasses import replace

    from docirl.measure.analysis import heldout_metrics_over_draws

    default = ddm.sampler_cfg
    out = {}
    try:
        for s in sigma_maxes:
            ddm.sampler_cfg = replace(default, sigma_max=float(s))
            out[str(float(s))] = heldout_metrics_over_draws(ddm, heldout, rows, eval_draws,
                                                            keys=("rmsd", "pearson_delta"))
    finally:
        ddm.sampler_cfg = default
    return out


def measure_case(case: NoiseCase, train, heldout, budget: Budget, seed: int, steps: Optional[int],
                 sigma_maxes: Iterable[float], rows: int, eval_draws: int) -> dict:
    """Fit the budget's plain DDM under ``case``'s training distribution and sweep sigma_max."""
    from docirl.dynamics.ddm import DDM
    from docirl.paper.model_configs import ddm_config_for

    overrides = {"bayesian": False, "seed": seed, "P_mean": case.P_mean, "P_std": case.P_std}
    if steps is not None:
        overrides.update(train_steps=steps, eval_every=steps)
    cfg = ddm_config_for(budget, **overrides)
    ddm = DDM(train.obs_dim, train.act_dim, cfg)
    start = time.perf_counter()
    ddm.fit(train, progress=False)
    return {"case": case.name, "P_mean": case.P_mean, "P_std": case.P_std, "steps": ddm.steps_done,
            "fit_seconds": time.perf_counter() - start, "sampler": ddm.sampler_cfg.kind,
            "sampler_steps": ddm.sampler_cfg.steps,
            "sigma_max": sweep_sigma_max(ddm, heldout, sigma_maxes, rows, eval_draws)}


def load_result(path: str) -> dict:
    """A result file written by ``run_measurement``; a clear error when it is missing or broken."""
    from docirl.tuning.measurement_file import read_measurement

    return read_measurement(path, "noise_range", ("settings", "cases", "data_source"))


def committed_results(bench_dir: str) -> dict[str, dict]:
    """dataset -> result of every ``noise_range*.json`` in ``bench_dir`` (one file per dataset; a
    clear error when there is none or two files measured the same dataset)."""
    import glob

    out: dict[str, dict] = {}
    paths = sorted(glob.glob(os.path.join(bench_dir, "noise_range*.json")))
    if not paths:
        raise FileNotFoundError(f"{bench_dir}: no noise_range*.json; run python -m docirl.tuning.noise_range")
    for path in paths:
        result = load_result(path)
        ds = result["settings"]["dataset"]
        if ds in out:
            raise ValueError(f"{path}: a second noise_range result for {ds}; keep one file per dataset")
        out[ds] = result
    return out


def run_measurement(out_prefix: str, dataset: str = "hopper-medium-v2", budget: Budget = BUDGETS["cpu"], seed: int = 100,
                    steps: Optional[int] = None, cases: Iterable[NoiseCase] = DEFAULT_CASES,
                    sigma_maxes: Iterable[float] = SIGMA_MAX_SWEEP, rows: int = 5000, eval_draws: int = 3) -> dict:
    """Measure every case not yet in ``<out_prefix>.json`` (each finished case is written at once,
    atomically) and write ``<out_prefix>.md``; returns the result dict. A result file of other
    settings is refused; a reported seed is refused."""
    from docirl.paper.data import load_dataset
    from docirl.paper.data import train_heldout_split
    from docirl.data.stats import source_label
    from docirl.tuning.measurement_file import measure_missing_cases
    from docirl.experiments.reporting import hardware_description
    from docirl.tuning.choices import check_tuning_seeds

    b = budget
    check_tuning_seeds([seed], b)
    sigma_maxes = [float(s) for s in sigma_maxes]
    settings = {"dataset": dataset, "budget": b.name, "seed": int(seed), "steps": steps or b.dynamics_train_steps,
                "rows": rows, "eval_draws": eval_draws, "sigma_maxes": sigma_maxes}
    path = f"{out_prefix}.json"
    saved = load_result(path) if os.path.exists(path) else {}
    if saved and saved["settings"] != settings:
        raise ValueError(f"{path}: measured with other settings ({saved['settings']}, requested {settings}); "
                         "delete it or use another --out")
    data = load_dataset(dataset, b, seed=0)
    result = saved or {"settings": settings, "data_source": source_label(data),
                       "hardware": hardware_description("cpu"), "threads": torch.get_num_threads(), "cases": {}}
    train, heldout = train_heldout_split(data, b, seed)
    measure_missing_cases(result, path, cases,
                          lambda case: measure_case(case, train, heldout, b, seed, settings["steps"],
                                                    sigma_maxes, rows, eval_draws),
                          lambda entry: f"fitted in {entry['fit_seconds']:.0f} s")
    write_report(result, f"{out_prefix}.md")
    return result


def noise_range_table(result: dict):
    """One row per (training distribution, sigma_max): training coverage, one-sample RMSD and
    Pearson Δs (mean ± sample std over evaluation draws)."""
    import pandas as pd

    rows = []
    for name, entry in sorted(result["cases"].items(), key=lambda kv: kv[1]["P_mean"]):
        for s, m in sorted(entry["sigma_max"].items(), key=lambda kv: float(kv[0])):
            rows.append({"training": name, "sigma_max": float(s),
                         "training share at or above sigma_max":
                             f"{training_coverage(float(s), entry['P_mean'], entry['P_std']):.2%}",
                         "RMSD (1 sample)": f"{m['rmsd']:.4f} ± {m['rmsd_std']:.4f}",
                         "Pearson Δs (1 sample)": f"{m['pearson_delta']:.4f} ± {m['pearson_delta_std']:.4f}",
                         "fit s": round(entry["fit_seconds"], 1)})
    return pd.DataFrame(rows).set_index(["training", "sigma_max"])


def _by_setting(result: dict) -> dict[tuple[float, float], tuple[str, dict]]:
    """(P_mean, sigma_max) -> (case name, its metrics) of every measured setting of ``result``."""
    return {(e["P_mean"], float(s)): (name, m) for name, e in result["cases"].items() for s, m in e["sigma_max"].items()}


def best_setting(result: dict) -> tuple[str, float]:
    """(case, sigma_max) with the lowest mean one-sample RMSD."""
    settings = _by_setting(result)
    if not settings:
        raise ValueError("best_setting: the result has no measured case")
    (_, sigma_max), (name, _) = min(settings.items(), key=lambda kv: kv[1][1]["rmsd"])
    return name, sigma_max


def common_best(results: dict[str, dict]) -> tuple[float, float, dict[str, float]]:
    """(P_mean, sigma_max, {dataset: relative RMSD}) of the setting measured on every dataset of
    ``results`` (dataset -> result) whose one-sample RMSD, divided by the dataset's lowest among those
    common settings, has the smallest mean over the datasets: the rule ``DDMConfig.P_mean`` and
    ``sigma_max`` were chosen by."""
    tables = {ds: {k: m["rmsd"] for k, (_, m) in _by_setting(result).items()} for ds, result in results.items()}
    if not tables:
        raise ValueError("common_best: no result")
    common = set.intersection(*(set(t) for t in tables.values()))
    if not common:
        raise ValueError(f"common_best: no (P_mean, sigma_max) was measured on every dataset ({sorted(tables)})")
    lowest = {ds: min(t[k] for k in common) for ds, t in tables.items()}
    relative = {k: {ds: t[k] / lowest[ds] for ds, t in tables.items()} for k in common}
    best = min(sorted(common), key=lambda k: np.mean(list(relative[k].values())))
    return best[0], best[1], relative[best]


PREVIOUS_SETTING: tuple[float, float] = (-1.2, 20.0)
"""(P_mean, sigma_max) of docirl's DDM before this measurement: EDM's P_mean with sigma_max 20."""


def compare_with(result: dict, p_mean: float, sigma_max: float,
                 reference: tuple[float, float] = PREVIOUS_SETTING) -> str:
    """One sentence: one-sample RMSD of the setting (p_mean, sigma_max), of ``result``'s own best and
    of ``reference``, with the setting's ratio to the reference."""
    settings = _by_setting(result)
    name, s_best = best_setting(result)
    best = result["cases"][name]["sigma_max"][str(s_best)]
    ours = settings.get((p_mean, float(sigma_max)), (None, None))[1]
    ref = settings.get((reference[0], float(reference[1])), (None, None))[1]
    parts = []
    if ours is None:
        parts.append(f"P_mean {p_mean:g} with sigma_max {sigma_max:g} was not measured")
    else:
        parts.append(f"P_mean {p_mean:g} with sigma_max {sigma_max:g}: one-sample RMSD {ours['rmsd']:.4f} ± "
                     f"{ours['rmsd_std']:.4f}")
    parts.append(f"this dataset's best: {name} with sigma_max {s_best:g}, {best['rmsd']:.4f}")
    if ref is not None:
        ratio = f", so the first setting's RMSD is {ours['rmsd'] / ref['rmsd']:.2f}x that" if ours is not None else ""
        parts.append(f"P_mean {reference[0]:g} with sigma_max {reference[1]:g}: {ref['rmsd']:.4f}{ratio}")
    return "; ".join(parts)


def rmsd_grid(result: dict):
    """DataFrame: one row per P_mean, one column per sigma_max, one-sample RMSD 'mean ± std'."""
    import pandas as pd

    rows = {}
    for e in sorted(result["cases"].values(), key=lambda e: e["P_mean"]):
        rows[e["P_mean"]] = {float(s): f"{m['rmsd']:.4f} ± {m['rmsd_std']:.4f}"
                             for s, m in sorted(e["sigma_max"].items(), key=lambda kv: float(kv[0]))}
    grid = pd.DataFrame.from_dict(rows, orient="index")
    grid.index.name, grid.columns.name = "P_mean", "sigma_max"
    return grid


def command(result: dict, out_prefix: str) -> str:
    """The command line that measures ``result`` again into ``out_prefix`` (relative to the repository
    when inside it)."""
    from docirl.provenance import display_path

    s = result["settings"]
    p_means = " ".join(f"{e['P_mean']:g}" for e in sorted(result["cases"].values(), key=lambda e: e["P_mean"]))
    return (f"python -m docirl.tuning.noise_range --dataset {s['dataset']} --budget {s['budget']} "
            f"--seed {s['seed']} --steps {s['steps']} --rows {s['rows']} --eval-draws {s['eval_draws']} "
            f"--p-means {p_means} --out {display_path(out_prefix)}")


def write_report(result: dict, path: str) -> None:
    """The Markdown report of a result (atomically)."""
    from docirl.tuning.measurement_file import busy_cores_sentence, write_markdown
    from docirl.experiments.reporting import markdown_table

    s = result["settings"]
    lines = [
        "# DDM noise range (sampler sigma_max, training P_mean)", "",
        f"`{command(result, path[:-3] if path.endswith('.md') else path)}`", "",
        f"Data: {s['dataset']} ({result['data_source']}), the `{s['budget']}` budget's plain DDM, {s['steps']} "
        f"training steps, tuning seed {s['seed']} (split and initialisation; no report uses it). Held-out metrics "
        f"of one sample per input on {s['rows']} rows with the rollout sampler, mean ± sample std over "
        f"{s['eval_draws']} evaluation draws. Hardware: {result['hardware']}, {result['threads']} torch "
        f"thread(s); {busy_cores_sentence(result)}", "",
        markdown_table(noise_range_table(result).reset_index().set_index("training")), "",
    ]
    if result["cases"]:
        name, s_best = best_setting(result)
        lines += [f"Lowest one-sample RMSD: **{name}**, sigma_max **{s_best:g}**.", ""]
    write_markdown(lines, path)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dataset", default="hopper-medium-v2")
    p.add_argument("--budget", default="cpu")
    p.add_argument("--seed", type=int, default=100)
    p.add_argument("--steps", type=int, default=None, help="training steps (default: the budget's)")
    p.add_argument("--rows", type=int, default=5000)
    p.add_argument("--eval-draws", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--p-means", type=float, nargs="*", default=None,
                   help="measure only the DEFAULT_CASES with these P_mean values (default: all)")
    p.add_argument("--out", default=os.path.join("reports", "bench", "noise_range"))
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    cases = DEFAULT_CASES
    if args.p_means is not None:
        unknown = set(args.p_means) - {c.P_mean for c in DEFAULT_CASES}
        if unknown:
            p.error(f"--p-means {sorted(unknown)}: not a DEFAULT_CASES value ({[c.P_mean for c in DEFAULT_CASES]})")
        cases = tuple(c for c in DEFAULT_CASES if c.P_mean in args.p_means)
    run_measurement(args.out, args.dataset, get_budget(args.budget), args.seed, args.steps, cases=cases, rows=args.rows,
                    eval_draws=args.eval_draws)


if __name__ == "__main__":
    main()
