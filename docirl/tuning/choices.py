"""Tuning runs: hyperparameters are chosen on seeds that no reported number uses.

The reported numbers use a budget's ``seeds`` and ``ablation_seeds`` (0-4). Tuning uses
``TUNING_SEEDS`` (100+); ``check_tuning_seeds`` refuses any overlap, so a tuned value can never
have been chosen on a reported run. Each tuning table (``<results>/<budget>/tuning/*.csv``) records
the variants tried, their seeds and what the learner logged; the docstring of a value chosen from
it (e.g. ``docirl.irl.methods.PENALTY_SHARE``) points to the measurement in docs/measurement-log.md.

``run_penalty_tuning`` runs one method under several penalty variants (``PENALTY_VARIANTS``: the
penalty of Eq. 8 as docirl configured it before the survival-bias guard and the penalty rule,
that plus the guard, and the current rule) on tuning seeds; each variant is an ordinary
``run_experiment`` in its own results root ``<out>/<budget>/tuning/<variant>`` (resumable; the
dynamics model is fitted once per seed in ``<out>`` and shared by all variants)::

    python -m docirl.tuning.choices --method ours --dataset hopper-medium-v2 --budget cpu --seeds 100
"""

from __future__ import annotations

import argparse
import os
from dataclasses import asdict, dataclass, replace
from typing import Callable, Iterable, Optional, Sequence

import numpy as np
import pandas as pd

from docirl.config import Budget, get_budget
from docirl.irl.methods import PENALTY_SHARE
from docirl.paper.methods import method_config
from docirl.irl.penalty import PenaltyConfig
from docirl.utils import atomic_path

TUNING_SEEDS: tuple[int, ...] = (100, 101, 102)
"""Seeds of tuning runs: disjoint from every budget's reported seeds."""


def check_tuning_seeds(seeds: Iterable[int], budget: Budget) -> tuple[int, ...]:
    """``seeds`` as a tuple; ``ValueError`` naming the seeds when any is a reported seed of ``budget``."""
    b, out = budget, tuple(int(s) for s in seeds)
    reported = set(b.seeds) | set(b.ablation_seeds)
    clash = sorted(set(out) & reported)
    if clash:
        raise ValueError(f"tuning seeds {clash} are reported seeds of budget {b.name!r} ({sorted(reported)}); "
                         f"tune on seeds such as {TUNING_SEEDS}")
    if not out:
        raise ValueError("check_tuning_seeds: no seeds given")
    return out


@dataclass(frozen=True)
class TunedValue:
    """One value that was chosen by looking at results, and on which runs."""

    name: str
    """The setting (where it lives in the code)."""
    value: str
    """The value in use."""
    chosen_on: str
    """Datasets, budget and seeds of the runs it was chosen from."""
    seeds: tuple[int, ...]
    """The seeds of those runs."""
    tuning_runs: str
    """Where the runs are recorded (a docstring or a tuning table)."""

    def follows_protocol(self, budget: Budget) -> bool:
        """Whether every seed it was chosen on is a tuning seed (none is reported at ``budget``)."""
        b = budget
        return bool(self.seeds) and not set(self.seeds) & (set(b.seeds) | set(b.ablation_seeds))


TUNED_VALUES: tuple[TunedValue, ...] = (
    TunedValue("SAC BC term of ML-IRL with the DDM (methods.DDM_BC_WEIGHT)", "0.25 (CLARE's weight)",
               "halfcheetah-medium-v2, cpu, true returns of ours with and without it", (0, 1),
               "docirl/irl/methods.py module docstring"),
    TunedValue("non-negative reward output on terminating tasks (methods.reward_output)", "sigmoid",
               "hopper-medium-v2, cpu, mlirl, clamp vs sigmoid", (0,), "methods.reward_output docstring"),
    TunedValue("reward steps per iteration at cpu (ModelIRLConfig.reward_updates_per_iteration)", "1",
               "halfcheetah-medium-v2, cpu, mlirl, 1 vs 10 steps", (0,), "docirl/irl/methods.py module docstring"),
    TunedValue("δ of Eq. 8 (methods.PENALTY_SHARE ρ, δ = ρ·c)", "ρ = 0.1 (δ = 1)",
               "halfcheetah-medium-v2, cpu, ours without BC, δ = 1 / 3 / 10", (0,),
               "docirl/irl/methods.py module docstring; re-checked, not re-chosen, on tuning seed 100: "
               "reports/cpu/tables/tuning-penalty-ours-{hopper,halfcheetah}-medium-v2 (PENALTY_SHARE docstring)"),
)
"""Every value chosen from results so far. Those chosen on reported seeds break the protocol and
are listed as such (``tuning_record``) until re-chosen on ``TUNING_SEEDS``."""


def tuning_record(budget: Budget) -> pd.DataFrame:
    """``TUNED_VALUES`` as a table, with whether each follows the protocol at ``budget``."""
    rows = []
    for t in TUNED_VALUES:
        row = asdict(t)
        row["seeds"] = ", ".join(str(s) for s in t.seeds)
        row["follows_protocol"] = "yes" if t.follows_protocol(budget) else "no: chosen on reported seeds"
        rows.append(row)
    return pd.DataFrame(rows)


def _before(p: PenaltyConfig) -> PenaltyConfig:
    """docirl's earlier Eq. 8 penalty, before the survival-bias guard and the penalty rule: δ = 1 on
    U / mean(U), η = 1 on unscaled Z, no floor (docs/measurement-log.md#penalty-rule)."""
    return replace(p, coef=1.0 if p.coef > 0 else 0.0, tsr_coef=1.0 if p.tsr_coef > 0 else 0.0,
                   z_scale="none", reward_floor=None)


def _before_with_floor(p: PenaltyConfig) -> PenaltyConfig:
    return replace(_before(p), reward_floor=0.0)


def _rule_with_share(share: float) -> Callable[[PenaltyConfig], PenaltyConfig]:
    """The default rule with ρ = ``share`` instead of ``PENALTY_SHARE`` (δ and η scale with ρ)."""
    def variant(p: PenaltyConfig) -> PenaltyConfig:
        scale = share / PENALTY_SHARE
        return replace(p, coef=p.coef * scale, tsr_coef=p.tsr_coef * scale)
    return variant


RULE_SHARES: tuple[float, ...] = (0.0, 0.03, 0.3)
"""The other ρ of the rule tried beside ``PENALTY_SHARE`` (0 = the floor alone, no penalty)."""

PENALTY_VARIANTS: dict[str, tuple[str, Callable[[PenaltyConfig], PenaltyConfig]]] = {
    "before": ("δ = 1 on U/mean(U), η = 1 on unscaled Z, no reward floor (until 2026-12-15)", _before),
    "before+floor": ("as 'before', penalised reward floored at 0 (survival-bias guard)", _before_with_floor),
    "rule": (f"the default: δ = η = ρ·c on U/mean(U) and Z/mean(Z) with ρ = {PENALTY_SHARE}, floor 0 on "
             "terminating tasks", lambda p: p),
    **{f"rule-rho{share:g}": (f"the rule with ρ = {share:g}", _rule_with_share(share)) for share in RULE_SHARES},
}


def penalty_variant(name: str, base: PenaltyConfig) -> PenaltyConfig:
    """The penalty of variant ``name`` derived from the method's default ``base``."""
    if name not in PENALTY_VARIANTS:
        raise KeyError(f"unknown penalty variant {name!r}; expected one of {sorted(PENALTY_VARIANTS)}")
    return PENALTY_VARIANTS[name][1](base)


def summarise_run(variant: str, seed: int, rows: pd.DataFrame, summary: dict) -> dict:
    """One tuning-table row from a run's metrics (``rows``) and summary: the final and peak
    evaluation return, the final's share of the peak, the final episode length, and the learner's
    own survival-bias statistics (share of model transitions whose penalised reward was negative,
    mean penalised model reward) averaged over the run."""
    evals = rows["eval_return_mean"].dropna() if "eval_return_mean" in rows else pd.Series(dtype=float)
    peak = float(evals.max()) if len(evals) else float("nan")
    final = float(summary["final_return_mean"])
    out = {"variant": variant, "seed": int(seed), "final_return": final, "final_return_std":
           float(summary["final_return_std"]), "peak_eval_return": peak,
           "final_over_peak": final / peak if peak > 0 else float("nan"),
           "final_length": float(summary.get("final_length_mean", float("nan")))}
    for col in ("penalized_negative_fraction", "penalized_reward_mean", "model_reward_mean", "penalty_mean"):
        out[f"{col}_run_mean"] = float(rows[col].mean()) if col in rows else float("nan")
    return out


def run_penalty_tuning(method: str, dataset: str, budget: Budget, seeds: Sequence[int],
                       variants: Sequence[str] = tuple(PENALTY_VARIANTS), out_dir: str = "results",
                       device: str = "cpu", progress: bool = True,
                       iterations: Optional[int] = None, report_dir: Optional[str] = None) -> pd.DataFrame:
    """The tuning table of ``method`` on ``dataset``: one row per (variant, seed), written
    atomically to ``<out_dir>/<budget>/tuning/penalty-<method>-<dataset>.csv`` and, when
    ``report_dir`` is given, published as ``<report_dir>/tables/tuning-penalty-<method>-<dataset>``
    (Markdown, LaTeX, CSV and a ``.meta.json`` with budget, data source, seeds, hardware, commit and
    the command that regenerates it). ``iterations`` (tests) shortens every run."""
    from docirl.experiments.runs import METRICS, blind, dynamics_job, run_dir, run_experiment
    from docirl.paper.data import load_dataset
    from docirl.data.stats import source_label
    from docirl.paper.store import load_or_train_dynamics

    b = budget
    seeds = check_tuning_seeds(seeds, b)
    for v in variants:
        penalty_variant(v, PenaltyConfig())  # unknown names fail before any work
    base = method_config(method, dataset, b).learner
    data = load_dataset(dataset, b, seed=0)
    data_source = source_label(data)
    rows = []
    path = os.path.join(out_dir, b.name, "tuning", f"penalty-{method}-{dataset}.csv")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    for seed in seeds:
        job = dynamics_job(method, dataset, b, seed, out_dir=out_dir, device=device)
        # a model or run of another config (a changed default) is set aside and redone, never reused
        model = load_or_train_dynamics(job["kind"], blind(data), b, seed, job["directory"], device,
                                       job["overrides"], progress=progress, replace_stale=True)
        for v in variants:
            overrides = {"penalty": penalty_variant(v, base.penalty)}
            if iterations is not None:
                overrides["iterations"] = int(iterations)
            root = os.path.join(out_dir, b.name, "tuning", v)
            summary = run_experiment(method, dataset, b, seed, root, dynamics=model, device=device,
                                     progress=progress, data=data, overrides=overrides, replace_stale=True)
            metrics = pd.read_csv(os.path.join(run_dir(root, b.name, dataset, method, seed), METRICS))
            rows.append(summarise_run(v, seed, metrics, summary))
            table = pd.DataFrame(rows)  # rewritten after every run: an interrupted tuning keeps its rows
            with atomic_path(path) as tmp:
                table.to_csv(tmp, index=False)
            if report_dir is not None:
                publish_tuning_table(table, method, dataset, b.name, data_source, report_dir, device,
                                     list(dict.fromkeys(table["variant"])), iterations)
    return pd.DataFrame(rows)


def publish_tuning_table(table: pd.DataFrame, method: str, dataset: str, budget: str, data_source: str,
                         report_dir: str, device: str = "cpu", variants: Sequence[str] = (),
                         iterations: Optional[int] = None) -> None:
    """``table`` as the report table ``tuning-penalty-<method>-<dataset>``, one row per (variant,
    seed), with each variant's description in the caption."""
    from docirl.experiments.reporting import provenance, resolve_out_dir, save_table

    seeds = sorted({int(s) for s in table["seed"]})
    command = (f"python -m docirl.tuning.choices --method {method} --dataset {dataset} --budget {budget} "
               f"--seeds {' '.join(map(str, seeds))} --variants {' '.join(variants)} --report {report_dir}")
    described = "; ".join(f"`{v}`: {PENALTY_VARIANTS[v][0]}" for v in variants)
    caption = (f"Penalty tuning of `{method}` on {dataset} (tuning seeds {', '.join(map(str, seeds))}, never "
               f"reported){'' if iterations is None else f', {iterations} iterations per run'}. Variants: "
               f"{described}. Returns are the true returns of the evaluation (the learner never sees them); "
               "`*_run_mean` columns average what the learner logged over the run.")
    meta = provenance(budget, data_source, seeds, device, command=command, datasets=[dataset], method=method)
    resolve_out_dir(report_dir, budget)  # makes its figures/ and tables/
    save_table(table.set_index(["variant", "seed"]), f"tuning-penalty-{method}-{dataset}", report_dir, meta,
               caption)


def main(argv=None) -> None:
    import torch

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--method", default="ours")
    p.add_argument("--dataset", default="hopper-medium-v2")
    p.add_argument("--budget", default="cpu")
    p.add_argument("--seeds", type=int, nargs="+", default=[TUNING_SEEDS[0]])
    p.add_argument("--variants", nargs="+", default=list(PENALTY_VARIANTS))
    p.add_argument("--out", default="results", help="results root")
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    p.add_argument("--report", default=None, help="also publish the table under this reports folder "
                   "(e.g. reports/cpu)")
    a = p.parse_args(argv)
    torch.set_num_threads(a.threads)
    table = run_penalty_tuning(a.method, a.dataset, get_budget(a.budget), a.seeds, a.variants, a.out, report_dir=a.report)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(table.to_string(index=False, float_format=lambda x: f"{x:.3g}" if np.isfinite(x) else "nan"))


if __name__ == "__main__":
    main()
