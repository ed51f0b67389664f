"""Can the uncertainty's variance sampler take fewer network evaluations? Its spread against the truth.

    python bench/variance_sampler_steps.py     # about two minutes, one thread

The DDM's ``uncertainty`` (aleatoric term, TSR's Var[s']) runs K x M Heun samplers of
``DDMConfig.variance_sampler_steps`` noise levels (2N - 1 network evaluations each): most of an Ours
iteration's rollout time. A cheaper sampler must still return the spread it measures. This runs the
sampler on a conditional Gaussian y ~ N(0.7, std²) with its exact denoiser (as
``tests/dynamics/test_sampler.py``) for each sampler (Heun, DPM-Solver++(2M)), (sigma_max, rho, steps)
and std, and reports the returned std over the true one; ``reports/bench/variance_sampler_steps.{json,md}``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import sys
from dataclasses import replace

import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from docirl.paper.model_configs import ddm_config_for  # noqa: E402
from docirl.dynamics.sampler import edm_sample, network_evaluations  # noqa: E402
from docirl.experiments.reporting import REPO_ROOT, hardware_description  # noqa: E402
from docirl.utils import atomic_write_json  # noqa: E402
from docirl.config import get_budget

STDS = (0.02, 0.05, 0.1, 0.3, 1.0, 2.0)
SIGMA_MAX = (20.0, 10.0, 5.0)
RHOS = (7.0, 3.0)
STEPS = (18, 15, 12, 10, 8, 6)
KINDS = ("heun", "dpm2m")
TOLERANCE = 0.10
"""The accuracy the variance sampler is held to (returned std within 10% of the truth)."""


def spread_ratio(config, std: float, rows: int, seed: int, mu: float = 0.7) -> float:
    """Returned std / true std of ``config`` on y ~ N(mu, std²) with the exact denoiser."""
    den = lambda x, sigma: mu + std ** 2 / (std ** 2 + sigma ** 2) * (x - mu)  # noqa: E731
    return float(edm_sample(den, (rows, 1), config, torch.Generator().manual_seed(seed)).std()) / std


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rows", type=int, default=40000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default=os.path.join(REPO_ROOT, "reports", "bench"))
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    base = ddm_config_for(get_budget("cpu")).variance_sampler_config()
    rows = []
    for kind in KINDS:
        for smax in SIGMA_MAX:
            for rho in RHOS:
                for steps in STEPS:
                    cfg = replace(base, kind=kind, steps=steps, sigma_max=smax, rho=rho)
                    ratios = [spread_ratio(cfg, s, a.rows, a.seed) for s in STDS]
                    rows.append({"sampler": kind, "sigma_max": smax, "rho": rho, "steps": steps,
                                 "nfe": network_evaluations(cfg), "ratios": ratios,
                                 "max_deviation": max(abs(r - 1) for r in ratios),
                                 "default": cfg == base})
    report = {"date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
              "hardware": hardware_description("cpu"), "rows": a.rows, "seed": a.seed, "stds": list(STDS),
              "tolerance": TOLERANCE, "results": rows,
              "command": "python bench/variance_sampler_steps.py " + " ".join(sys.argv[1:] if argv is None else argv)}
    os.makedirs(a.out, exist_ok=True)
    atomic_write_json(report, os.path.join(a.out, "variance_sampler_steps.json"))
    ok = [r for r in rows if r["max_deviation"] <= TOLERANCE]
    lines = ["# Variance sampler: returned std / true std (exact Gaussian denoiser)", "",
             f"- {report['date']}; {report['hardware']}; {a.rows} samples per cell, seed {a.seed}",
             f"- command: `{report['command']}`", "",
             "| sampler | sigma_max | rho | steps | network evaluations | " + " | ".join(f"std {s}" for s in STDS)
             + " | largest deviation |", "|---|---|---|---|---|" + "---|" * len(STDS) + "---|"]
    for r in rows:
        mark = " (default)" if r["default"] else ""
        lines.append(f"| {r['sampler']} | {r['sigma_max']:g} | {r['rho']:g} | {r['steps']}{mark} | {r['nfe']} | "
                     + " | ".join(f"{x:.3f}" for x in r["ratios"]) + f" | {r['max_deviation']:.3f} |")
    lines += ["", f"Settings within {TOLERANCE:.0%} at every std: {len(ok)} of {len(rows)}."]
    for kind in KINDS:
        within = [r for r in ok if r["sampler"] == kind]
        cheapest = min(within, key=lambda r: (r["nfe"], r["max_deviation"])) if within else None
        lines.append(f"- {kind}: " + (f"the cheapest within takes {cheapest['nfe']} network evaluations (sigma_max "
                                      f"{cheapest['sigma_max']:g}, rho {cheapest['rho']:g}, {cheapest['steps']} steps, "
                                      f"largest deviation {cheapest['max_deviation']:.3f})." if cheapest else "none within."))
    tmp = os.path.join(a.out, "variance_sampler_steps.md.tmp")
    with open(tmp, "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(tmp, os.path.join(a.out, "variance_sampler_steps.md"))
    print("\n".join(lines))
    return report


if __name__ == "__main__":
    main()
