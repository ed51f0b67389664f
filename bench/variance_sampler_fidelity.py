"""Does a cheaper variance sampler measure the same uncertainty as the default on a *trained* DDM?

    python bench/variance_sampler_fidelity.py --dataset hopper-medium-v2 --seed 100   # minutes, one thread

``bench/variance_sampler_steps.py`` holds each sampler to the truth on a Gaussian with its exact
denoiser. A learned denoiser is not that, so this compares the terms of ``DDM.uncertainty``
(aleatoric, epistemic, TSR's Var[s']) under each candidate sampler with the default (Heun, 18 levels,
from sigma_max 20) on the budget's cached Bayesian DDM (``results/<budget>/dynamics/<dataset>/ddm``),
on two input sets of equal size: dataset pairs (s, a), and the same states with uniform random
actions (off the data, where the penalty has to rise).

Per candidate and term it reports the ratio of its mean to the default's, the Spearman correlation
of the per-input values with the default's, and what the penalty sees with ``u_scale="data_mean"``:
the off-data mean over the data mean. The row "another noise draw" is the default with other sampler
noise (and hence other posterior weights): the Monte Carlo noise floor of the comparison at this K and
M. A candidate with the default's initial noise can agree more closely than that on the aleatoric and
TSR terms (the solvers map the same x_0 to nearly the same endpoint). The last columns time one penalty
call at the IRL's settings (K = M = 2 on a rollout batch). Writes
``reports/bench/variance_sampler_fidelity[-<dataset>].{json,md}``. The samplers share the initial noise
(``draw_sampler_noise``), so their aleatoric and TSR terms agree input by input when the solvers agree;
a sampler with another number of levels draws a different amount of noise and hence different
posterior weights afterwards, so its epistemic term is compared at the noise floor ("another noise
draw"), not input by input.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import sys
import time
from dataclasses import replace

import numpy as np
import torch
from scipy.stats import spearmanr

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from docirl.config import get_budget  # noqa: E402
from docirl.dynamics.sampler import network_evaluations  # noqa: E402
from docirl.experiments.models import prepare_models  # noqa: E402
from docirl.experiments.reporting import REPO_ROOT, busy_cores, hardware_description  # noqa: E402
from docirl.utils import atomic_write_json  # noqa: E402

CANDIDATES = (
    ("heun 18 (default)", {}, 0),
    ("heun 18, another noise draw", {}, 1),
    ("dpm2m 18", {"kind": "dpm2m", "steps": 18}, 0),
    ("dpm2m 15", {"kind": "dpm2m", "steps": 15}, 0),
    ("dpm2m 12, sigma_max 10", {"kind": "dpm2m", "steps": 12, "sigma_max": 10.0}, 0),
    ("dpm2m 10, sigma_max 5", {"kind": "dpm2m", "steps": 10, "sigma_max": 5.0}, 0),
)
"""(label, overrides of the DDM's variance sampler config, noise-seed offset)."""
TERMS = ("aleatoric", "epistemic", "tsr_var")


def _terms(ddm, obs, act, sampler, K: int, M: int, seed: int) -> dict[str, np.ndarray]:
    unc = ddm.uncertainty(obs, act, K=K, M=M, generator=torch.Generator().manual_seed(seed), sampler=sampler)
    return {k: unc[k].numpy() for k in TERMS}


def penalty_call_seconds(ddm, obs, act, samplers: list, batch: int, rounds: int = 9) -> list[float]:
    """Median CPU seconds (``time.process_time``: one torch thread, so waiting for a busy core is not
    counted) of one K = M = 2 ``uncertainty`` call on ``batch`` inputs (the IRL's penalty call), per
    sampler, after one untimed warm-up call each; the samplers take turns in each round, in an order
    rotated by one every round, so that no sampler is always first (and no position's bias lands on one)."""
    times = [[] for _ in samplers]
    for sampler in samplers:
        ddm.uncertainty(obs[:batch], act[:batch], K=2, M=2, generator=torch.Generator().manual_seed(0), sampler=sampler)
    for r in range(rounds):
        for j in range(len(samplers)):
            i = (j + r) % len(samplers)
            sampler = samplers[i]
            start = time.process_time()
            ddm.uncertainty(obs[:batch], act[:batch], K=2, M=2, generator=torch.Generator().manual_seed(r),
                            sampler=sampler)
            times[i].append(time.process_time() - start)
    return [float(np.median(t)) for t in times]


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--budget", default="cpu")
    p.add_argument("--dataset", default="hopper-medium-v2")
    p.add_argument("--seed", type=int, default=100, help="the cached DDM's seed (a tuning seed: no reported number)")
    p.add_argument("--inputs", type=int, default=300, help="inputs per set (data, off-data)")
    p.add_argument("--K", type=int, default=8, help="posterior weight draws of the comparison")
    p.add_argument("--M", type=int, default=16, help="sampler-noise draws of the comparison")
    p.add_argument("--batch", type=int, default=117, help="inputs of one timed penalty call (cpu's rollout batch)")
    p.add_argument("--results", default="results")
    p.add_argument("--out", default=os.path.join(REPO_ROOT, "reports", "bench"))
    p.add_argument("--render", metavar="JSON", help="only rewrite the page (and a missing data source) of a saved "
                                                    "measurement")
    a = p.parse_args(argv)
    if a.render:
        return render(a.render)
    torch.set_num_threads(1)
    busy = busy_cores()
    budget = get_budget(a.budget)
    data, _, models = prepare_models(a.dataset, budget, a.seed, ["ddm"], a.results)
    ddm = models["ddm"]
    gen = torch.Generator().manual_seed(a.seed)
    idx = torch.randperm(len(data), generator=gen)[:a.inputs]
    obs = torch.as_tensor(data.observations[idx.numpy()], dtype=torch.float32)
    act = torch.as_tensor(data.actions[idx.numpy()], dtype=torch.float32)
    sets = {"data": (obs, act), "off-data": (obs, torch.rand(act.shape, generator=gen) * 2 - 1)}
    base = ddm.variance_sampler_cfg
    rows, samplers, reference = [], [], {}
    for label, overrides, noise_offset in CANDIDATES:
        sampler = replace(base, **overrides)
        samplers.append(sampler)
        values = {name: _terms(ddm, o, u, sampler, a.K, a.M, a.seed + 7919 * noise_offset)
                  for name, (o, u) in sets.items()}
        if not reference:
            reference = values
        row = {"label": label, "sampler": sampler.kind, "steps": sampler.steps, "sigma_max": sampler.sigma_max,
               "nfe": network_evaluations(sampler), "terms": {}}
        for term in TERMS:
            entry = {}
            for name in sets:
                v, ref = values[name][term], reference[name][term]
                entry[f"{name} mean ratio"] = float(v.mean() / ref.mean()) if ref.mean() > 0 else float("nan")
                entry[f"{name} spearman"] = float(spearmanr(v, ref).statistic) if v.std() > 0 else float("nan")
            data_mean = values["data"][term].mean()
            entry["off-data / data"] = float(values["off-data"][term].mean() / data_mean) if data_mean > 0 else float("nan")
            row["terms"][term] = entry
        rows.append(row)
        print(label, {t: {k: round(v, 3) for k, v in e.items()} for t, e in row["terms"].items()}, flush=True)
    seconds = penalty_call_seconds(ddm, obs, act, samplers, a.batch)
    for row, sec in zip(rows, seconds):
        row["penalty call (s)"], row["cost vs default"] = sec, sec / seconds[0]
    report = {"date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
              "hardware": hardware_description("cpu"), "busy_cores": busy, "budget": a.budget,
              "dataset": a.dataset, "model": f"results/{a.budget}/dynamics/{a.dataset}/ddm/seed{a.seed}",
              "data_source": data.meta.get("description", a.dataset),
              "inputs": a.inputs, "K": a.K, "M": a.M, "batch": a.batch, "rows": rows,
              "command": "python bench/variance_sampler_fidelity.py " + " ".join(sys.argv[1:] if argv is None else argv)}
    stem = "variance_sampler_fidelity" + ("" if a.dataset == "hopper-medium-v2" else f"-{a.dataset}")
    os.makedirs(a.out, exist_ok=True)
    atomic_write_json(report, os.path.join(a.out, stem + ".json"))
    write_report(report, os.path.join(a.out, stem + ".md"))
    return report


def render(json_path: str) -> dict:
    """Rewrite the page of the measurement in ``json_path``; a measurement saved without its data
    source gets the description of the dataset it names (``docirl.paper.data.load_dataset``)."""
    from docirl.paper.data import load_dataset

    with open(json_path) as f:
        report = json.load(f)
    if not report.get("data_source"):
        data = load_dataset(report["dataset"], get_budget(report["budget"]))
        report["data_source"] = data.meta.get("description", report["dataset"])
        atomic_write_json(report, json_path)
    write_report(report, json_path.removesuffix(".json") + ".md")
    return report


def write_report(report: dict, path: str) -> None:
    """The markdown page of one measurement (atomic)."""
    lines = [f"# Variance sampler on a trained DDM: {report['dataset']}, budget {report['budget']}", "",
             f"- {report['date']}; {report['hardware']}; cores busy with other processes before the run: "
             f"{report['busy_cores']:.2f}",
             f"- model: `{report['model']}` (Bayesian DDM; a tuning seed's model, no reported number uses it)",
             f"- data: {report['data_source']}",
             f"- inputs: {report['inputs']} dataset pairs (s, a) and the same states with uniform random actions "
             f"(off-data); K = {report['K']} weight draws, M = {report['M']} noise draws per input",
             f"- command: `{report['command']}`", "",
             "Ratios are a candidate's mean over the default's; Spearman is over the inputs; off/data is the mean on "
             "the off-data set over the mean on the data set (what the penalty sees after `u_scale=\"data_mean\"`). "
             f"The penalty call is one K = M = 2 `uncertainty` call on {report['batch']} inputs: median CPU seconds "
             "of 9 rounds after a warm-up, the samplers taking turns in a rotating order (CPU time, so a busy machine's waits are not counted).", ""]
    for term in TERMS:
        lines += [f"## {term}", "",
                  "| sampler | network evaluations | data: mean ratio | data: Spearman | off-data: mean ratio | "
                  "off-data: Spearman | off/data |", "|---|---|---|---|---|---|---|"]
        for row in report["rows"]:
            e = row["terms"][term]
            lines.append(f"| {row['label']} | {row['nfe']} | {e['data mean ratio']:.3f} | {e['data spearman']:.3f} | "
                         f"{e['off-data mean ratio']:.3f} | {e['off-data spearman']:.3f} | {e['off-data / data']:.2f} |")
        lines.append("")
    lines += ["## Cost", "", "| sampler | network evaluations | penalty call (s) | cost vs default |", "|---|---|---|---|"]
    for row in report["rows"]:
        lines.append(f"| {row['label']} | {row['nfe']} | {row['penalty call (s)']:.3f} | {row['cost vs default']:.2f} |")
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(tmp, path)


if __name__ == "__main__":
    main()
