"""Tuning the Bayesian DDM (Sec. III-B, Eq. 7) by measurement: posterior initialisation, prediction
rule, KL weight.

A Bayesian DDM must predict as accurately as the plain one (Table I) while its epistemic term still
rises off the data (Eq. 7). This module fits, on a *tuning* seed that no report uses, the plain DDM
and Bayesian DDMs with a few posterior initialisations (``init_sigma``) and KL weights, and scores
each fit with both prediction rules of ``DDMConfig.prediction_weights``:

* held-out RMSD / Pearson of ONE sample per input (``docirl.measure.analysis.heldout_metrics``),
  mean and spread over ``eval_draws`` evaluation seeds (a posterior draw is a random variable);
* the epistemic term on the data and on the off-data probes of notebook 03
  (``docirl.measure.analysis.probe_inputs``: random actions, perturbed states), as medians and
  their ratio to the on-data median;
* the learned posterior's mean std per layer, and the fit's wall time.

Results go to a resumable JSON (one entry per case, written atomically after each fit) and a
Markdown report next to it::

    python -m docirl.tuning.bayes_tuning --dataset hopper-medium-v2 --seed 100 --steps 4000 \\
        --out reports/bench/bayes_tuning

Single-threaded (``--threads 1``) by default. ``ddm_config_for`` records which defaults this chose.
"""

from __future__ import annotations

from docirl.config import BUDGETS, Budget, get_budget

import argparse
import json
import os
import time
from dataclasses import dataclass, replace
from typing import Iterable, Optional

import numpy as np
import torch

PREDICTION_RULES = ("posterior_sample", "posterior_mean")
OFF_DATA_PROBES = ("random_actions", "perturbed_states")


@dataclass(frozen=True)
class TuningCase:
    """One DDM variant to fit and score."""

    name: str
    """Label in the report (and key in the result file)."""
    bayesian: bool
    """Bayes-by-backprop layers or the plain network."""
    init_sigma: float = 0.05
    """Initial posterior std of every Bayesian weight (ignored when not Bayesian)."""
    kl_weight: float = 1.0
    """Multiplier of KL / N in the ELBO (ignored when not Bayesian)."""

    def overrides(self) -> dict:
        """``ddm_config_for`` overrides of this case."""
        if not self.bayesian:
            return {"bayesian": False}
        return {"bayesian": True, "init_sigma": self.init_sigma, "kl_weight": self.kl_weight}


DEFAULT_CASES: tuple[TuningCase, ...] = (
    TuningCase("plain", False),
    TuningCase("bayes init_sigma=0.05", True, 0.05),
    TuningCase("bayes init_sigma=0.01", True, 0.01),
    TuningCase("bayes init_sigma=0.002", True, 0.002),
    TuningCase("bayes init_sigma=0.002 kl_weight=0.01", True, 0.002, 0.01),
)
"""The cases of the committed measurement (0.05 with KL weight 1 was the old default: softplus(-3));
why the KL-weight case was added: docs/measurement-log.md#ddm-posterior."""


def posterior_sigma_summary(ddm) -> dict[str, float]:
    """Mean posterior std of the weights (``weight``) and biases (``bias``) over all Bayesian layers
    of ``ddm``'s predictor, and the largest layer mean (``max_layer``); empty when not Bayesian."""
    layers = ddm.predictor.net.bayes_layers()
    if not layers:
        return {}
    w = [float(layer.sigmas()[0].mean()) for layer in layers]
    b = [float(layer.sigmas()[1].mean()) for layer in layers]
    return {"weight": float(np.mean(w)), "bias": float(np.mean(b)), "max_layer": float(np.max(w))}


def score_prediction(ddm, heldout, rule: str, rows: int, eval_draws: int) -> dict[str, float]:
    """One-sample held-out RMSD / Pearson of ``ddm`` under prediction ``rule``: mean and sample std
    (ddof=1) over ``eval_draws`` evaluation seeds (0 .. eval_draws-1)."""
    from docirl.measure.analysis import heldout_metrics_over_draws

    saved = ddm.config
    try:
        ddm.config = replace(saved, prediction_weights=rule)
        return heldout_metrics_over_draws(ddm, heldout, rows, eval_draws)
    finally:
        ddm.config = saved


def score_epistemic(ddm, probes: dict, K: int, M: int, seed: int = 0) -> dict[str, float]:
    """Median epistemic term (Eq. 7, ``DDM.uncertainty``) per probe and its ratio off-data / on-data."""
    from docirl.measure.analysis import probe_uncertainties

    measured = probe_uncertainties(ddm, probes, seed=seed, K=K, M=M)
    med = {p: float(np.median(measured[p]["terms"]["epistemic"])) for p in measured}
    out = {f"epistemic_{p}": v for p, v in med.items()}
    for p in med:
        if p != "data":
            out[f"epistemic_{p}_ratio"] = med[p] / med["data"] if med["data"] > 0 else float("nan")
    return out


def measure_case(case: TuningCase, train, heldout, probes: Optional[dict], budget: Budget, seed: int,
                 steps: int, rows: int, eval_draws: int, K: int, M: int) -> dict:
    """Fit ``case`` for ``steps`` steps and score it (see the module docstring)."""
    from docirl.dynamics.ddm import DDM
    from docirl.paper.model_configs import ddm_config_for

    cfg = ddm_config_for(budget, seed=seed, train_steps=steps, eval_every=steps, **case.overrides())
    ddm = DDM(train.obs_dim, train.act_dim, cfg)
    start = time.perf_counter()
    ddm.fit(train, progress=False)
    fit_s = time.perf_counter() - start
    result = {"case": case.name, "bayesian": case.bayesian, "init_sigma": case.init_sigma if case.bayesian else None,
              "kl_weight": case.kl_weight if case.bayesian else None, "fit_seconds": fit_s,
              "posterior_sigma": posterior_sigma_summary(ddm), "rules": {}}
    for rule in (PREDICTION_RULES if case.bayesian else ("network",)):
        scores = score_prediction(ddm, heldout, rule if case.bayesian else "posterior_sample", rows, eval_draws)
        result["rules"][rule] = scores
    if case.bayesian and probes is not None:
        result["epistemic"] = score_epistemic(ddm, probes, K, M)
    return result


def _load(path: str) -> dict:
    if not os.path.exists(path):
        return {}
    return load_result(path)


def load_result(path: str) -> dict:
    """A tuning result file written by ``run_tuning``; a clear error when it is missing or broken."""
    from docirl.tuning.measurement_file import read_measurement

    return read_measurement(path, "bayes_tuning", ("settings", "cases", "data_source"))


def describe_settings(result: dict) -> str:
    """One paragraph: what was measured, on which data, seed and machine."""
    s = result["settings"]
    return (f"{s['dataset']} ({result['data_source']}), `{s['budget']}` architecture, {s['steps']} training "
            f"steps, tuning seed {s['seed']}; one-sample held-out RMSD on {s['rows']} rows, mean ± std over "
            f"{s['eval_draws']} evaluation draws; epistemic medians on {s['probe_rows']} rows per probe "
            f"(K={s['K']}, M={s['M']}); {result['hardware']}, {s['threads']} torch thread(s).")


def run_tuning(out_prefix: str, dataset: str = "hopper-medium-v2", budget: Budget = BUDGETS["cpu"], seed: int = 100,
               steps: int = 4000, cases: Iterable[TuningCase] = DEFAULT_CASES, rows: int = 5000,
               eval_draws: int = 3, probe_rows: int = 256, K: int = 8, M: int = 4,
               with_probes: bool = True) -> dict:
    """Measure every case not yet in ``<out_prefix>.json`` (resumable: each finished case is
    written at once, atomically) and write ``<out_prefix>.md``; returns the result dict.

    A result file of other settings (dataset, budget, seed, steps, rows, ...) is refused.
    """
    from docirl.paper.data import load_dataset
    from docirl.data.registry import parse_dataset_name
    from docirl.paper.data import train_heldout_split
    from docirl.data.stats import source_label
    from docirl.measure.analysis import probe_inputs
    from docirl.tuning.measurement_file import measure_missing_cases
    from docirl.experiments.reporting import hardware_description

    if seed in range(5):
        raise ValueError(f"run_tuning: seed {seed} is a reported seed (0-4); tune on another one (e.g. 100)")
    settings = {"dataset": dataset, "budget": budget.name, "seed": seed, "steps": steps, "rows": rows,
                "eval_draws": eval_draws, "probe_rows": probe_rows, "K": K, "M": M,
                "threads": torch.get_num_threads()}
    path = f"{out_prefix}.json"
    saved = _load(path)
    if saved and {k: saved["settings"].get(k) for k in settings if k != "threads"} != \
            {k: v for k, v in settings.items() if k != "threads"}:
        raise ValueError(f"{path}: measured with other settings ({saved['settings']}, requested {settings}); "
                         "delete it or use another --out")
    data = load_dataset(dataset, budget, seed=0)
    result = saved or {"settings": settings, "data_source": source_label(data),
                       "hardware": hardware_description("cpu"), "cases": {}}
    train, heldout = train_heldout_split(data, budget, seed)
    probes = None
    if with_probes:
        task = parse_dataset_name(dataset)[0]
        probes = {k: v for k, v in probe_inputs(data, task, probe_rows, seed=seed).items()}
    measure_missing_cases(result, path, cases,
                          lambda case: measure_case(case, train, heldout, probes, budget, seed, steps, rows,
                                                    eval_draws, K, M),
                          lambda entry: json.dumps(entry["rules"]))
    write_report(result, f"{out_prefix}.md")
    return result


def tuning_table(result: dict):
    """One row per (case, prediction rule): one-sample RMSD (mean ± std over evaluation draws),
    Pearson, the epistemic term's off-data ratios, the mean learned posterior std and fit time."""
    import pandas as pd

    rows = []
    for name, entry in result["cases"].items():
        for rule, s in entry["rules"].items():
            ep = entry.get("epistemic", {})
            rows.append({"model": name, "prediction": rule,
                         "RMSD (1 sample)": f"{s['rmsd']:.4f} ± {s['rmsd_std']:.4f}",
                         "Pearson s'": round(s["pearson"], 4), "Pearson Δs": round(s["pearson_delta"], 4),
                         "epistemic on data": ep.get("epistemic_data", float("nan")),
                         **{f"epistemic {p} / data": ep.get(f"epistemic_{p}_ratio", float("nan"))
                            for p in OFF_DATA_PROBES},
                         "posterior std (weights)": entry["posterior_sigma"].get("weight", float("nan")),
                         "fit s": round(entry["fit_seconds"], 1)})
    return pd.DataFrame(rows).set_index(["model", "prediction"])


def best_case(result: dict, tolerance: float = 0.0) -> tuple[str, str]:
    """(case, prediction rule) of the Bayesian variant with the lowest one-sample RMSD among those
    whose epistemic term rises off-data (every off-data ratio > 1)."""
    best, best_rmsd = None, float("inf")
    for name, entry in result["cases"].items():
        if not entry["bayesian"]:
            continue
        ep = entry.get("epistemic", {})
        if not all(ep.get(f"epistemic_{p}_ratio", 0) > 1 for p in OFF_DATA_PROBES):
            continue
        for rule, s in entry["rules"].items():
            if s["rmsd"] < best_rmsd - tolerance:
                best, best_rmsd = (name, rule), s["rmsd"]
    if best is None:
        raise ValueError("best_case: no Bayesian case whose epistemic term rises off-data")
    return best


def chosen_defaults(result: dict) -> dict:
    """The ``DDMConfig`` fields of ``best_case``: ``init_sigma``, ``kl_weight``, ``prediction_weights``."""
    name, rule = best_case(result)
    entry = result["cases"][name]
    return {"init_sigma": entry["init_sigma"], "kl_weight": entry["kl_weight"], "prediction_weights": rule}


def write_report(result: dict, path: str) -> None:
    """The Markdown report of a tuning result (atomically)."""
    from docirl.tuning.measurement_file import busy_cores_sentence, write_markdown
    from docirl.experiments.reporting import markdown_table

    s = result["settings"]
    table = tuning_table(result)
    lines = [
        "# Bayesian DDM tuning (posterior init, prediction rule)", "",
        f"`python -m docirl.tuning.bayes_tuning --dataset {s['dataset']} --budget {s['budget']} "
        f"--seed {s['seed']} --steps {s['steps']}`", "",
        f"Data: {s['dataset']} ({result['data_source']}), the `{s['budget']}` budget's DDM architecture, "
        f"{s['steps']} training steps, tuning seed {s['seed']} (split and initialisation; no report uses it). "
        f"Held-out RMSD of one sample per input on {s['rows']} rows, mean ± std over {s['eval_draws']} "
        f"evaluation draws; epistemic term (Eq. 7, K={s['K']}, M={s['M']}, variance sampler) as the median "
        f"on {s['probe_rows']} rows per probe of notebook 03, off-data / on-data. Hardware: "
        f"{result['hardware']}, {s['threads']} torch thread(s); {busy_cores_sentence(result)}", "",
        markdown_table(table.reset_index().set_index("model")), "",
    ]
    try:
        case, rule = best_case(result)
        lines += [f"Most accurate Bayesian variant whose epistemic term rises off-data: **{case}**, "
                  f"prediction `{rule}`.", ""]
    except ValueError as e:
        lines += [str(e), ""]
    write_markdown(lines, path)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dataset", default="hopper-medium-v2")
    p.add_argument("--budget", default="cpu")
    p.add_argument("--seed", type=int, default=100)
    p.add_argument("--steps", type=int, default=4000)
    p.add_argument("--rows", type=int, default=5000)
    p.add_argument("--eval-draws", type=int, default=3)
    p.add_argument("--probe-rows", type=int, default=256)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--cases", nargs="*", metavar="NAME=BAYES,INIT_SIGMA,KL",
                   help="extra cases, e.g. 'bayes 0.01 kl0.1=1,0.01,0.1' (default: DEFAULT_CASES)")
    p.add_argument("--out", default=os.path.join("reports", "bench", "bayes_tuning"))
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    cases = list(DEFAULT_CASES)
    for spec in args.cases or ():
        name, values = spec.rsplit("=", 1)
        bayes, sigma, kl = values.split(",")
        cases.append(TuningCase(name, bool(int(bayes)), float(sigma), float(kl)))
    run_tuning(args.out, args.dataset, get_budget(args.budget), args.seed, args.steps, cases, args.rows,
               args.eval_draws, args.probe_rows)


if __name__ == "__main__":
    main()
