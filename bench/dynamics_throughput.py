"""Next-state samples per second of the DDM (by sampler steps, Bayesian or not) and of the
7-member ensemble at a rollout-sized batch, plus the DDM's held-out accuracy against NFE.

    python bench/dynamics_throughput.py            # batch 50k, writes reports/bench/dynamics_throughput.*
    python bench/dynamics_throughput.py --quick    # seconds; a smoke check, numbers not for citing

The models are the ``cpu`` budget's architectures (App. F denoiser 256 wide; ensemble 7 x 4x200).
Throughput does not depend on the weights, so it is measured on briefly fitted models; the accuracy
columns come from models fitted for ``--fit-steps`` steps on the stand-in hopper-medium data and are
only as good as that budget (the notebook 02 table is the accuracy reference).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import datetime
import json
import os
import sys

import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from docirl.paper.data import load_dataset  # noqa: E402
from docirl.paper.data import train_heldout_split  # noqa: E402
from docirl.measure.analysis import heldout_metrics, sampling_throughput  # noqa: E402
from docirl.dynamics.ddm import DDM  # noqa: E402
from docirl.paper.model_configs import ddm_config_for  # noqa: E402
from docirl.dynamics.ensemble import EnsembleDynamics  # noqa: E402
from docirl.paper.model_configs import ensemble_config_for  # noqa: E402
from docirl.dynamics.sampler import network_evaluations  # noqa: E402
from docirl.experiments.reporting import REPO_ROOT, busy_cores, hardware_description  # noqa: E402
from docirl.utils import atomic_write_json  # noqa: E402
from docirl.config import get_budget


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--batch", type=int, default=50_000)
    p.add_argument("--fit-steps", type=int, default=5000)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--out", default=os.path.join(REPO_ROOT, "reports", "bench"))
    p.add_argument("--render", metavar="JSON", help="only rewrite the report from a saved measurement")
    args = p.parse_args(argv)
    if args.render:
        with open(args.render) as f:
            saved = json.load(f)
        write_report(saved, args.out)
        return
    torch.set_num_threads(args.threads)
    busy = busy_cores()
    batch, fit_steps = (2000, 50) if args.quick else (args.batch, args.fit_steps)
    data = load_dataset("hopper-medium-v2", get_budget("smoke" if args.quick else "cpu"))
    train, held = train_heldout_split(data, get_budget("cpu"), 0)
    rows = []
    ens = EnsembleDynamics(data.obs_dim, data.act_dim, ensemble_config_for(get_budget("cpu"), max_steps=fit_steps))
    ens.fit(train, progress=False)
    rows.append({"model": "ensemble 7x4x200", "sampler": "-", "nfe": 1,
                 "samples_per_s": sampling_throughput(ens, data.obs_dim, data.act_dim, batch),
                 **heldout_metrics(ens, held, rows=5000)})
    for bayesian in (False, True):
        ddm = DDM(data.obs_dim, data.act_dim, ddm_config_for(get_budget("cpu"), bayesian=bayesian, train_steps=fit_steps))
        ddm.fit(train, progress=False)
        for kind, steps in (("euler", 1), ("euler", 2), ("euler", 3), ("euler", 4), ("euler", 6), ("heun", 8)):
            ddm.sampler_cfg = replace(ddm.config.sampler_config(), kind=kind, steps=steps)  # the rollout sampler only
            rows.append({"model": f"DDM{' (Bayesian)' if bayesian else ''}", "sampler": f"{kind} {steps}",
                         "nfe": network_evaluations(ddm.sampler_cfg),
                         "samples_per_s": sampling_throughput(ddm, data.obs_dim, data.act_dim, batch),
                         **heldout_metrics(ddm, held, rows=5000)})
    result = {"rows": rows, "batch": batch, "fit_steps": fit_steps, "threads": args.threads, "quick": args.quick,
              "hardware": hardware_description(), "busy_cores_other": busy, "date": str(datetime.date.today()),
              "torch": torch.__version__, "data": f"{data.meta['source']} hopper-medium-v2 ({data.meta['description']})"}
    write_report(result, args.out)


def goal_check(rows: list[dict]) -> str:
    """Which DDM settings meet the issue's goal: at least the ensemble's held-out accuracy (RMSD no
    higher, Pearson Δs no lower) and at least its samples/s."""
    ens = next(r for r in rows if r["model"].startswith("ensemble"))
    ok = [r for r in rows if r["model"].startswith("DDM") and r["rmsd"] <= ens["rmsd"]
          and r["pearson_delta"] >= ens["pearson_delta"] and r["samples_per_s"] >= ens["samples_per_s"]]
    if not ok:
        return "Goal (as accurate as the ensemble and at least as fast): no DDM setting meets it in this run."
    names = ", ".join(f"{r['model']} {r['sampler']} ({r['samples_per_s'] / ens['samples_per_s']:.2f}x the "
                      f"ensemble's samples/s, RMSD {r['rmsd']:.3f} vs {ens['rmsd']:.3f})" for r in ok)
    return f"Goal (as accurate as the ensemble and at least as fast) met by: {names}."


def write_report(result: dict, out: str) -> None:
    """``dynamics_throughput{,_quick}.{md,json}`` in ``out`` from a measurement ``result``."""
    rows, busy = result["rows"], result["busy_cores_other"]
    header = (f"# Dynamics sampling throughput\n\n{result['date']}, {result['hardware']}, torch {result['torch']}, "
              f"{result['threads']} threads, batch {result['batch']}, models fit for {result['fit_steps']} steps on "
              f"{result['data']}. Cores used by other processes just before the run: {busy:.2f}"
              f"{' (machine busy: numbers are pessimistic)' if busy > 0.2 else ''}."
              f"{' QUICK MODE: not for citing.' if result['quick'] else ''}\n\n")
    table = "| model | sampler | NFE | samples/s | RMSD | Pearson s' | Pearson Δs |\n|---|---|---|---|---|---|---|\n"
    table += "\n".join(f"| {r['model']} | {r['sampler']} | {r['nfe']} | {r['samples_per_s']:,.0f} | {r['rmsd']:.4f} | "
                       f"{r['pearson']:.4f} | {r['pearson_delta']:.4f} |" for r in rows)
    text = header + table + "\n\n" + goal_check(rows) + (
        "\n\nRMSD over raw state entries and Pearson over flattened s' and Δs, one sample per input, on 5000 "
        "held-out rows (as notebook 02). "
        "After this short fit the Bayesian DDM is less accurate than the plain one; notebook 02 reports "
        "the accuracy of the budget's models.\n")
    os.makedirs(out, exist_ok=True)
    name = "dynamics_throughput_quick" if result["quick"] else "dynamics_throughput"
    with open(os.path.join(out, f"{name}.md.tmp"), "w") as f:
        f.write(text)
    os.replace(os.path.join(out, f"{name}.md.tmp"), os.path.join(out, f"{name}.md"))
    atomic_write_json(result, os.path.join(out, f"{name}.json"))
    print(text)


if __name__ == "__main__":
    main()
