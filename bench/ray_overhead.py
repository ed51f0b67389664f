"""What the Ray backend costs against the local process pool, on this machine.

    python bench/ray_overhead.py            # about 3 minutes on 2 cores; writes reports/bench/ray_overhead.{md,json}
    python bench/ray_overhead.py --quick    # one repeat, 8 trivial jobs: a check of the script itself

Three measurements, each repeated (``--repeats``) with the two backends alternating:

1. starting and shutting down a local Ray instance (``ray.init(address="local")``, what
   ``run_jobs(backend="ray")`` does when no Ray is running and ``$RAY_ADDRESS`` is unset);
2. a grid of trivial jobs (``dict(a=i)``) through ``docirl.experiments.parallel.run_jobs``: the local pool (one
   worker process per core, started for the grid), Ray with the instance already running (the
   cluster case), and Ray starting its own local instance (the ``make paper BACKEND=ray`` case);
3. the real smoke grid of ``docirl.experiments.runs.run_experiments`` (ML-IRL and CLARE on hopper-medium-v2, seed
   0: one ensemble fit and two IRL runs at the smoke budget, into a fresh results directory each time),
   on each backend.

The numbers depend on the load: the report states the cores other processes kept busy just
before the run. Data: the registry's smoke dataset (the built-in stand-in unless D4RL or Minari
files are present; the report states which).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time

import torch

from docirl.experiments.parallel import default_workers, run_jobs
from docirl.experiments.reporting import busy_cores, hardware_description
from docirl.utils import atomic_write_json
from docirl.config import get_budget

RUNS = [("mlirl", "hopper-medium-v2", 0), ("clare", "hopper-medium-v2", 0)]


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def ray_start_stop() -> tuple[float, float]:
    """(seconds to start, seconds to shut down) a local Ray instance with this machine's CPUs."""
    import logging

    import ray

    t_start = _timed(lambda: ray.init(address="local", num_cpus=os.cpu_count(), include_dashboard=False,
                                      log_to_driver=False, logging_level=logging.WARNING))
    return t_start, _timed(ray.shutdown)


def trivial_grid(n_jobs: int, mode: str) -> float:
    """Seconds for ``n_jobs`` trivial jobs: ``local`` pool, ``ray-warm`` (instance running), ``ray-cold``."""
    jobs = [{"a": i} for i in range(n_jobs)]
    if mode == "local":
        return _timed(lambda: run_jobs(dict, jobs, workers=default_workers(), progress=False, backend="local"))
    if mode == "ray-cold":
        return _timed(lambda: run_jobs(dict, jobs, progress=False, backend="ray"))
    from docirl.experiments.parallel_ray import ray_session

    with ray_session():
        run_jobs(dict, jobs[:1], progress=False, backend="ray")  # warm: the workers are up
        return _timed(lambda: run_jobs(dict, jobs, progress=False, backend="ray"))


def smoke_grid(backend: str) -> tuple[float, dict]:
    """Seconds for the smoke grid ``RUNS`` on ``backend`` into a fresh results directory, and its summaries."""
    from docirl.experiments.runs import run_experiments

    out = tempfile.mkdtemp(prefix=f"ray-overhead-{backend}-")
    try:
        t0 = time.perf_counter()
        summaries = run_experiments(RUNS, "smoke", out, progress=False, backend=backend)
        return time.perf_counter() - t0, summaries
    finally:
        shutil.rmtree(out, ignore_errors=True)


def run(repeats: int, n_jobs: int) -> dict:
    import ray

    from docirl.paper.data import load_dataset

    data = load_dataset(RUNS[0][1], budget=get_budget("smoke"), seed=0)  # generated once, before anything is timed
    result = {
        "date": f"{_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M UTC}",
        "hardware": hardware_description(), "busy_cores_before": busy_cores(2.0),
        "load_average_before": list(os.getloadavg()), "python": platform.python_version(),
        "torch": torch.__version__, "ray": ray.__version__, "repeats": repeats, "trivial_jobs": n_jobs,
        "data": data.meta.get("description", ""), "runs": [list(r) for r in RUNS],
        "ray_start_s": [], "ray_shutdown_s": [],
        "trivial": {m: [] for m in ("local", "ray-warm", "ray-cold")},
        "smoke": {b: [] for b in ("local", "ray")}, "smoke_same_results": True,
    }
    for _ in range(repeats):
        start, stop = ray_start_stop()
        result["ray_start_s"].append(start)
        result["ray_shutdown_s"].append(stop)
        for mode in result["trivial"]:
            result["trivial"][mode].append(trivial_grid(n_jobs, mode))
        seen = {}
        for backend in result["smoke"]:
            seconds, summaries = smoke_grid(backend)
            result["smoke"][backend].append(seconds)
            seen[backend] = {k: {f: v for f, v in s.items() if not f.startswith("total_time")}
                             for k, s in summaries.items()}
        result["smoke_same_results"] &= seen["local"] == seen["ray"]
    result["busy_cores_after"] = busy_cores(2.0)
    return result


def markdown(r: dict) -> str:
    med = statistics.median
    fmt = lambda xs: f"{med(xs):.2f} (" + ", ".join(f"{x:.2f}" for x in xs) + ")"  # noqa: E731
    loc, ray_ = med(r["smoke"]["local"]), med(r["smoke"]["ray"])
    lines = [
        "# Ray backend overhead against the local process pool", "",
        f"- date: {r['date']}",
        f"- hardware: {r['hardware']}; cores used by other processes just before the run: "
        f"{r['busy_cores_before']:.2f} (after: {r['busy_cores_after']:.2f}); load average before "
        f"{', '.join(f'{x:.2f}' for x in r['load_average_before'])}",
        f"- python {r['python']}, torch {r['torch']}, ray {r['ray']}; one torch thread per job; "
        f"{r['repeats']} repeats, backends alternating (median, then each repeat)",
        f"- data: {r['data']}",
        f"- command: `python bench/ray_overhead.py{' --quick' if r['repeats'] == 1 else ''}`", "",
        "| what | seconds |", "|---|---|",
        f"| start a local Ray instance | {fmt(r['ray_start_s'])} |",
        f"| shut it down | {fmt(r['ray_shutdown_s'])} |",
        f"| {r['trivial_jobs']} trivial jobs, local pool ({os.cpu_count()} workers, started for the grid) | "
        f"{fmt(r['trivial']['local'])} |",
        f"| {r['trivial_jobs']} trivial jobs, Ray instance already running | {fmt(r['trivial']['ray-warm'])} |",
        f"| {r['trivial_jobs']} trivial jobs, Ray starting its own instance | {fmt(r['trivial']['ray-cold'])} |",
        f"| smoke grid (1 ensemble fit + {len(r['runs'])} IRL runs), local pool | {fmt(r['smoke']['local'])} |",
        f"| smoke grid, Ray starting its own instance | {fmt(r['smoke']['ray'])} |", "",
        f"Ray adds {ray_ - loc:+.1f} s ({(ray_ / loc - 1) * 100:+.0f}%) to the smoke grid, median over repeats; "
        f"the summaries of both backends are {'identical' if r['smoke_same_results'] else 'NOT identical'} "
        f"(timings aside). Runs: {', '.join(f'{m} {d} seed{s}' for m, d, s in r['runs'])}.", "",
    ]
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="one repeat, 8 trivial jobs (a check of the script)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--jobs", type=int, default=40, help="trivial jobs per grid")
    parser.add_argument("--out", default="reports/bench", help="folder for ray_overhead{,_quick}.{md,json}")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    for name in ("DOCIRL_BACKEND", "RAY_ADDRESS"):  # each measurement names its backend
        os.environ.pop(name, None)
    result = run(1, 8) if args.quick else run(args.repeats, args.jobs)
    stem = "ray_overhead_quick" if args.quick else "ray_overhead"
    os.makedirs(args.out, exist_ok=True)
    atomic_write_json(result, os.path.join(args.out, f"{stem}.json"))
    md_path = os.path.join(args.out, f"{stem}.md")
    with open(md_path + ".tmp", "w") as f:
        f.write(markdown(result))
    os.replace(md_path + ".tmp", md_path)
    print(markdown(result))


if __name__ == "__main__":
    sys.exit(main())
