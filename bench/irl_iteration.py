"""Wall time per IRL iteration, split into model rollouts, SAC updates and reward updates.

    python bench/irl_iteration.py [--budget cpu] [--dataset hopper-medium-v2] [--iterations 4]
    python bench/irl_iteration.py --seeds 1,5 --precisions fp32,bf16   # + seed-batched variants
    python bench/irl_iteration.py --quick          # a seconds-long check of the script itself

Times ``mlirl`` (Gaussian ensemble) and ``ours-stability`` (Bayesian DDM, δU + ηZ) with the
budget's method configs (``docirl.paper.methods.method_config``) and writes
``reports/bench/irl_iteration{,_quick}.{md,json}`` with the hardware and settings. The dynamics
models are fitted briefly first (``--fit-steps``): timing barely depends on their accuracy, except
through how early Hopper branches terminate. The first iteration also does once-per-run work
(penalty scale) and is reported separately. Data: the registry's dataset when it can be loaded,
else random-action episodes of the task (the report says which).

``--variance-samplers kind:steps:sigma_max,...`` times every method whose penalty is the DDM's
(Eq. 8) once per listed variance sampler of ``DDM.uncertainty`` (``heun:18:20`` is the default;
``dpm2m:12:10`` DPM-Solver++(2M), see ``bench/variance_sampler_fidelity.py``); ``--ratio-to`` names
the method every row's total is divided by (the cost-first target: Ours within 1.3x of ML-IRL + DDM
without a penalty).

Variants: ``--seeds`` S (1: one learner, as today; S > 1: ``docirl.irl.batched.SeedBatchedIRL``, S
learners whose SAC phases run as one batched update; the seeds share the fitted model here, which
changes nothing about the timing) x ``--precisions`` of SAC (fp32, bf16). Times are per seed: an
S-seed iteration's phase times divided by S.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import sys
import time
from typing import Optional

import numpy as np
import torch

from docirl.config import Budget, get_budget
from docirl.data.transitions import Transitions
from docirl.envs import get_task, make_env
from docirl.irl.batched import SeedBatchedIRL
from docirl.paper.store import dynamics_factory
from docirl.irl.methods import build_learner
from docirl.paper.methods import method_config
from docirl.experiments.reporting import REPO_ROOT, busy_cores, hardware_description
from docirl.experiments.runs import blind
from docirl.utils import atomic_write_json

PHASES = ("time_rollout", "time_sac", "time_reward")


def random_data(task: str, n: int, seed: int, max_steps: int = 1000) -> Transitions:
    """``n`` transitions of uniform-random actions (a fallback when no dataset is available)."""
    spec, env, rng = get_task(task), make_env(task), np.random.default_rng(seed)
    rows = {k: [] for k in ("o", "a", "n", "r", "t", "to")}
    obs, _ = env.reset(seed=seed)
    steps = 0
    while len(rows["o"]) < n:
        a = rng.uniform(-1, 1, spec.act_dim).astype(np.float32)
        nxt, r, term, trunc, _ = env.step(a)
        steps += 1
        end = term or trunc or steps >= max_steps or len(rows["o"]) + 1 == n
        for k, v in zip(rows, (obs, a, nxt, r, term, end and not term)):
            rows[k].append(v)
        obs = nxt
        if end:
            obs, _ = env.reset()
            steps = 0
    env.close()
    f = lambda k: np.asarray(rows[k], np.float32)  # noqa: E731
    return Transitions(f("o"), f("a"), f("n"), f("r"), np.asarray(rows["t"], bool), np.asarray(rows["to"], bool),
                       meta={"task": task, "description": f"{n} random-action transitions of {spec.gym_id}"})


def load_data(dataset: str, budget: "Budget", n_fallback: int, n_expert: int, expert_len: int):
    task = dataset.split("-")[0]
    try:
        from docirl.paper.data import expert_demonstrations, load_dataset

        data = load_dataset(dataset, budget=budget, seed=0)
        expert = expert_demonstrations(dataset, budget=budget, seed=0)
        return data, expert, data.meta.get("description", dataset)
    except Exception as exc:  # no behaviour policies / files yet: time on random data
        data = random_data(task, n_fallback, seed=0)
        parts = [random_data(task, expert_len, seed=100 + i, max_steps=expert_len) for i in range(n_expert)]
        return data, Transitions.concatenate(parts), f"{data.meta['description']} (dataset unavailable: {exc})"


def per_seed_rows(batched_rows: list[list[dict]]) -> list[dict]:
    """Rows of an S-seed batched run -> one row per iteration with the seeds' mean times and counts
    (a seed's ``time_sac`` is already its 1/S share of the batched phase)."""
    keys = PHASES + ("time_prepare", "rollout_transitions", "agent_traj_mean_length")
    return [{k: float(np.mean([r.get(k, np.nan) for r in rows])) for k in keys} for rows in batched_rows]


def parse_variance_samplers(text: str) -> list[dict]:
    """``"heun:18:20,dpm2m:12:10"`` -> DDM config overrides, one dict per listed variance sampler."""
    out = []
    for item in filter(None, text.split(",")):
        parts = item.split(":")
        if len(parts) != 3:
            raise ValueError(f"--variance-samplers: expected kind:steps:sigma_max, got {item!r}")
        out.append({"variance_sampler": parts[0], "variance_sampler_steps": int(parts[1]),
                    "variance_sigma_max": float(parts[2])})
    return out


def bench_method(method: str, dataset: str, budget: "Budget", data, expert, iterations: int, fit_steps: int,
                 overrides: dict, variants: list[tuple[int, str]] = ((1, "fp32"),),
                 model_overrides: Optional[dict] = None) -> list[dict]:
    from dataclasses import replace

    mc0 = method_config(method, dataset, budget)
    if overrides:
        mc0 = replace(mc0, learner=replace(mc0.learner, **overrides))
    if model_overrides:
        mc0 = replace(mc0, dynamics_overrides={**mc0.dynamics_overrides, **model_overrides})
    cls, config_for = dynamics_factory(mc0.spec.model_kind)
    model = cls(data.obs_dim, data.act_dim, config_for(budget, seed=0, **mc0.dynamics_overrides))
    t0 = time.perf_counter()
    model.fit(blind(data), steps=fit_steps, progress=False)
    fit_time = time.perf_counter() - t0
    task, bdata, bexpert = dataset.split("-")[0], blind(data), blind(expert)
    results = []
    for seeds, precision in variants:
        mc = replace(mc0, learner=replace(mc0.learner, sac=replace(mc0.learner.sac, precision=precision)))
        if seeds == 1:
            learner = build_learner(mc, bdata, bexpert, model, task, seed=0)
            rows = [learner.step() for _ in range(iterations)]
        else:
            batched = SeedBatchedIRL.build(lambda s: build_learner(mc, bdata, bexpert, model, task, seed=s),
                                           list(range(seeds)))
            rows = per_seed_rows([batched.step() for _ in range(iterations)])
        label = method if not model_overrides else (
            f"{method} [variance sampler {model_overrides['variance_sampler']} "
            f"{model_overrides['variance_sampler_steps']}, sigma_max {model_overrides['variance_sigma_max']:g}]")
        results.append(summarise(label, mc, rows, fit_steps, fit_time, seeds, precision))
    return results


def uses_ddm_penalty(method: str, dataset: str, budget: "Budget") -> bool:
    """Whether ``method``'s penalty calls ``DDM.uncertainty`` (kind ``ddm``, active)."""
    penalty = method_config(method, dataset, budget).learner.penalty
    return penalty.kind == "ddm" and penalty.active


def summarise(method: str, mc, rows: list[dict], fit_steps: int, fit_time: float, seeds: int,
              precision: str) -> dict:
    later = rows[1:] or rows
    out = {"method": method, "model": mc.spec.model_kind, "seeds": seeds, "precision": precision,
           "fit_steps": fit_steps, "fit_seconds": fit_time,
           "first_iteration": {k: rows[0][k] for k in PHASES + ("time_prepare",)},
           "per_iteration": {k: float(np.mean([r[k] for r in later])) for k in PHASES},
           "rollout_transitions": float(np.mean([r["rollout_transitions"] for r in later])),
           "agent_traj_mean_length": float(np.mean([r.get("agent_traj_mean_length", np.nan) for r in later])),
           "settings": {"horizon": mc.learner.horizon, "rollout_batch": mc.learner.rollout_batch,
                        "sac_updates": mc.learner.sac_updates_per_iteration,
                        "sac_hidden": list(mc.learner.sac.hidden),
                        "sac_batch": mc.learner.sac.batch_size, "uncertainty_kwargs": mc.learner.uncertainty_kwargs,
                        "dynamics_overrides": mc.dynamics_overrides}}
    out["per_iteration"]["total"] = sum(out["per_iteration"][k] for k in PHASES)
    return out


def write_report(report: dict, out_dir: str, stem: str) -> None:
    os.makedirs(out_dir, exist_ok=True)
    atomic_write_json(report, os.path.join(out_dir, f"{stem}.json"))
    lines = [f"# IRL iteration wall time ({report['dataset']}, budget {report['budget']})", "",
             f"- date: {report['date']}", f"- hardware: {report['hardware']}; cores used by other processes just before the run: "
             f"{report['busy_cores_other']:.2f}",
             f"- torch {report['torch']}, threads {report['threads']}, python {report['python']}",
             f"- data: {report['data']}", f"- iterations timed: {report['iterations']} (mean over all but the first)",
             *([f"- command: `{report['command']}`"] if "command" in report else []),
             "- times per seed: an S-seed (batched) iteration's times divided by S",
             "", "| method | model | seeds S | SAC precision | rollouts (s) | SAC updates (s) | reward update (s) "
             "| total (s) | model transitions | first-iteration prepare (s) |"
             + (f" total / {report['ratio_to']} |" if report.get("ratio_to") else ""),
             "|---|---|---|---|---|---|---|---|---|---|" + ("---|" if report.get("ratio_to") else "")]
    reference = next((r["per_iteration"]["total"] for r in report["results"]
                      if r["method"] == report.get("ratio_to")), None)
    for r in report["results"]:
        p = r["per_iteration"]
        ratio = f" {p['total'] / reference:.2f} |" if reference else (" — |" if report.get("ratio_to") else "")
        lines.append(f"| {r['method']} | {r['model']} | {r.get('seeds', 1)} | {r.get('precision', 'fp32')} | "
                     f"{p['time_rollout']:.2f} | {p['time_sac']:.2f} | "
                     f"{p['time_reward']:.2f} | {p['total']:.2f} | {r['rollout_transitions']:.0f} | "
                     f"{r['first_iteration']['time_prepare']:.2f} |" + ratio)
    lines += ["", "Settings per method:", ""]
    lines += [f"- {r['method']}: {r['settings']}" for r in report["results"]]
    tmp = os.path.join(out_dir, f"{stem}.md.tmp")
    with open(tmp, "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(tmp, os.path.join(out_dir, f"{stem}.md"))


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--budget", default="cpu")
    p.add_argument("--dataset", default="hopper-medium-v2")
    p.add_argument("--iterations", type=int, default=4)
    p.add_argument("--fit-steps", type=int, default=2000)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--methods", default="mlirl,ours-stability")
    p.add_argument("--seeds", default="1", help="comma-separated seed counts S (S > 1: seed-batched)")
    p.add_argument("--precisions", default="fp32", help="comma-separated SAC precisions (fp32, bf16)")
    p.add_argument("--quick", action="store_true", help="tiny settings: checks the script in seconds")
    p.add_argument("--out", default=os.path.join(REPO_ROOT, "reports", "bench"))
    p.add_argument("--stem", default=None, help="report file name (default irl_iteration[_quick])")
    p.add_argument("--variance-samplers", default="",
                   help="kind:steps:sigma_max,... : time each DDM-penalised method once per variance sampler")
    p.add_argument("--ratio-to", default=None, help="the method each row's total is divided by")
    a = p.parse_args(argv)
    torch.set_num_threads(a.threads)
    busy = busy_cores()
    budget, overrides = a.budget, {}
    if a.quick:
        budget, a.iterations, a.fit_steps = "smoke", 2, 20
        overrides = {"sac_updates_per_iteration": 5}
    b = get_budget(budget)
    data, expert, desc = load_data(a.dataset, b, 2000 if a.quick else b.dataset_transitions,
                                   b.expert_trajectories, b.expert_trajectory_length)
    variants = [(int(s), pr) for s in a.seeds.split(",") for pr in a.precisions.split(",")]
    samplers = parse_variance_samplers(a.variance_samplers)
    results = [r for m in a.methods.split(",")
               for extra in (samplers if samplers and uses_ddm_penalty(m, a.dataset, b) else [None])
               for r in bench_method(m, a.dataset, b, data, expert, a.iterations, a.fit_steps, overrides,
                                     variants, extra)]
    report = {"dataset": a.dataset, "budget": budget, "quick": a.quick, "iterations": a.iterations, "data": desc,
              "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
              "hardware": hardware_description("cpu"), "busy_cores_other": busy, "torch": torch.__version__, "threads": a.threads,
              "python": platform.python_version(), "results": results, "ratio_to": a.ratio_to}
    report["command"] = "python bench/irl_iteration.py " + " ".join(sys.argv[1:] if argv is None else argv)
    write_report(report, a.out, a.stem or ("irl_iteration_quick" if a.quick else "irl_iteration"))
    for r in results:
        print(r["method"], r["seeds"], r["precision"], {k: round(v, 3) for k, v in r["per_iteration"].items()})
    return report


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
