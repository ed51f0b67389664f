"""How far a ledger record moves when it is recomputed with another CPU's kernels: the largest relative
difference between a record and its recomputation (``docirl.verify``) under several kernel
settings of this machine.

    python bench/cross_isa.py --budget cpu --irl 4 --dynamics 4   # minutes; writes reports/bench/cross_isa.{json,md}
    python bench/cross_isa.py --quick                             # seconds: smoke records, one setting

A record made on one CPU and read on another (this project's machines: an Intel Xeon and AMD EPYCs, with
or without AVX-512) is recomputed by different kernels: ATen's vectorised ops dispatch on the CPU
(``ATEN_CPU_CAPABILITY``), oneDNN picks its ISA (``ONEDNN_MAX_CPU_ISA``) and MKL its code path
(``MKL_ENABLE_INSTRUCTIONS``, ``MKL_CBWR``). Each setting of ``SETTINGS`` runs the same records in a
child process with those variables set, one torch thread, and reports per record the values compared
and the largest relative difference (``verify``'s measure). ``native`` is this machine as it runs every
job; ``avx2`` is what an AVX2-only CPU would run; ``mkl-cbwr-*`` pin MKL's code path (its conditional
numerical reproducibility: the same results on every CPU that supports the branch). The same records on a CPU of another family are the
measurement this approximates: run this script there too and compare.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import random
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

SETTINGS: dict[str, dict[str, str]] = {
    "native": {},
    "avx2": {"ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2", "MKL_ENABLE_INSTRUCTIONS": "AVX2"},
    "mkl-cbwr-avx2": {"MKL_CBWR": "AVX2"},
    "mkl-cbwr-compatible": {"MKL_CBWR": "COMPATIBLE"},
}
"""Setting name -> environment variables of the child that recomputes the records."""
KERNEL_VARIABLES = ("ATEN_CPU_CAPABILITY", "ONEDNN_MAX_CPU_ISA", "MKL_ENABLE_INSTRUCTIONS", "MKL_CBWR")


def pick_records(budget: str, n_irl: int, n_dynamics: int, seed: int, ledger_path=None) -> list[str]:
    """Up to ``n_irl`` IRL and ``n_dynamics`` dynamics records of ``budget`` that today's code can
    recompute (``verify.is_current``), drawn in a seeded order; their paths."""
    from docirl import ledger
    from docirl.config import get_budget
    from docirl.verify import is_current

    b = get_budget(budget)
    root = ledger.ledger_root(ledger_path)
    records = [(p, r) for p, r in ledger.iter_records(root, budget) if r["kind"] in ("irl", "dynamics")]
    random.Random(seed).shuffle(records)
    want, out = {"irl": n_irl, "dynamics": n_dynamics}, []
    for path, record in records:
        if want[record["kind"]] > 0 and is_current(record, b):
            want[record["kind"]] -= 1
            out.append(path)
    return out


def data_identity(budget: str, datasets: list[str]) -> list[dict]:
    """What every record's key rests on, per dataset: the stand-in's data and expert fingerprints and
    the reference returns (a random policy's, the expert's: MuJoCo rollouts of policy networks). Equal
    on two machines means equal keys there, so the ledger serves both."""
    from docirl.config import get_budget
    from docirl.experiments.report_inputs import reference_returns
    from docirl.experiments.runs import _load_data

    b, rows = get_budget(budget), []
    for ds in datasets:
        data, expert = _load_data(ds, b, None, None)
        refs = reference_returns(ds, b)
        rows.append({"dataset": ds, "data fingerprint": data.fingerprint(), "expert fingerprint": expert.fingerprint(),
                     **{f"{k} return": None if v is None else round(float(v), 3) for k, v in refs.items()}})
    return rows


def child(paths: list[str], irl_iterations: int, dynamics_steps: int, results: str, out: str) -> None:
    """Recompute ``paths`` under this process's kernel settings; write one JSON row per record to ``out``."""
    import torch

    from docirl.experiments.job_grid import torch_threads
    from docirl.provenance import cpu_label
    from docirl.verify import verify_dynamics, verify_irl
    from docirl.utils import atomic_write_json

    rows = []
    for path in paths:
        with open(path) as f:
            record = json.load(f)
        with torch_threads(1):
            res = (verify_irl(record, irl_iterations, results) if record["kind"] == "irl"
                   else verify_dynamics(record, dynamics_steps))
        rows.append({"record": os.path.relpath(path), "kind": record["kind"],
                     "made on": cpu_label(record["provenance"].get("machine", {})), **res})
    atomic_write_json({"capability": torch.backends.cpu.get_cpu_capability(),
                       "variables": {k: os.environ.get(k) for k in KERNEL_VARIABLES}, "rows": rows}, out)


def run_setting(name: str, paths: list[str], args) -> dict:
    """``child`` in a subprocess with ``SETTINGS[name]``'s variables (and one OpenMP thread)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "rows.json")
        env = {k: v for k, v in os.environ.items() if k not in KERNEL_VARIABLES}
        env.update(SETTINGS[name], OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
        cmd = [sys.executable, os.path.abspath(__file__), "--child", out, "--results", args.results,
               "--irl-iterations", str(args.irl_iterations), "--dynamics-steps", str(args.dynamics_steps), *paths]
        subprocess.run(cmd, check=True, env=env)
        with open(out) as f:
            return json.load(f)


def markdown(report: dict) -> str:
    from docirl.experiments.reporting import markdown_table
    import pandas as pd

    rows = []
    for name, res in report["settings"].items():
        for r in res["rows"]:
            first, sac = r.get("first iteration") or {}, r.get("first iteration, SAC") or {}
            rows.append({"setting": name, "ATen capability": res["capability"], "record": r["record"],
                         "made on": r["made on"], "values compared": r.get("compared"),
                         "largest rel diff": r.get("rel"), "where": r.get("column") or "—",
                         "iteration 1": first.get("rel"), "iteration 1 where": first.get("column") or "—",
                         "iteration 1, SAC only": sac.get("rel"), "verdict": r.get("verdict") or ""})
    worst = {name: max((r.get("rel") or 0.0) for r in res["rows"]) for name, res in report["settings"].items()}
    return "\n".join([
        f"# Recomputing ledger records with other kernels (budget {report['budget']})", "",
        f"- {report['date']}; {report['hardware']}; torch {report['torch']}, one thread",
        f"- command: `{report['command']}`",
        f"- IRL records: first {report['irl_iterations']} iterations; dynamics records: first "
        f"{report['dynamics_steps']} gradient steps (`docirl.verify`)",
        "- settings: " + "; ".join(f"`{k}` = {v or 'this machine as it runs every job'}"
                                   for k, v in SETTINGS.items() if k in report["settings"]), "",
        "Largest relative difference per setting: " + ", ".join(f"{k} {v:.3g}" for k, v in worst.items()), "",
        markdown_table(pd.DataFrame(rows).set_index("setting")), ""])


def data_markdown(report: dict) -> str:
    """``--data``'s report as Markdown (returns with 3 decimals, as compared between machines)."""
    from docirl.experiments.reporting import markdown_table
    import pandas as pd

    frame = pd.DataFrame(report["rows"]).set_index("dataset")
    for col in frame.columns:
        if col.endswith(" return"):
            frame[col] = frame[col].map(lambda v: "—" if v is None or pd.isna(v) else f"{v:.3f}")
    return "\n".join([f"# What the ledger's keys rest on (budget {report['budget']})", "",
                      f"- {report['date']}; {report['hardware']}; torch {report['torch']}",
                      f"- command: `{report['command']}`", "",
                      "Equal fingerprints on two machines mean equal record keys there (`bench/cross_isa.py`).", "",
                      markdown_table(frame), ""])


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--budget", default="cpu")
    p.add_argument("--irl", type=int, default=4, help="IRL records to recompute")
    p.add_argument("--dynamics", type=int, default=4, help="dynamics records to recompute")
    p.add_argument("--seed", type=int, default=0, help="which records are drawn")
    p.add_argument("--settings", default=",".join(SETTINGS))
    p.add_argument("--irl-iterations", type=int, default=2)
    p.add_argument("--dynamics-steps", type=int, default=500)
    p.add_argument("--results", default="results")
    p.add_argument("--out", default=None, help="report folder (default reports/bench)")
    p.add_argument("--records", nargs="+", default=None, help="these record files instead of a seeded draw")
    p.add_argument("--stem", default=None, help="report file name (default cross_isa; --data appends _data)")
    p.add_argument("--quick", action="store_true", help="smoke records, the native setting, a few steps")
    p.add_argument("--data", nargs="+", default=None, metavar="DATASET",
                   help="only the data identity of these datasets (fingerprints, reference returns): <stem>_data.{md,json}")
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    p.add_argument("paths", nargs="*", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.child:
        child(a.paths, a.irl_iterations, a.dynamics_steps, a.results, a.child)
        return {}
    if a.quick:
        a.budget, a.irl, a.dynamics, a.settings, a.irl_iterations, a.dynamics_steps = "smoke", 1, 1, "native", 1, 50
    unknown = [s for s in a.settings.split(",") if s not in SETTINGS]
    if unknown:
        sys.exit(f"cross_isa: unknown --settings {unknown}; expected some of {list(SETTINGS)}")

    import torch

    from docirl.experiments.reporting import REPO_ROOT, hardware_description
    from docirl.utils import atomic_path, atomic_write_json

    if a.data:
        rows = data_identity(a.budget, a.data)
        report = {"budget": a.budget, "hardware": hardware_description(), "torch": torch.__version__,
                  "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                  "command": "python bench/cross_isa.py " + " ".join(argv if argv is not None else sys.argv[1:]),
                  "rows": rows}
        out = a.out or os.path.join(REPO_ROOT, "reports", "bench")
        os.makedirs(out, exist_ok=True)
        stem = (a.stem or "cross_isa") + "_data"
        atomic_write_json(report, os.path.join(out, stem + ".json"))
        text = data_markdown(report)
        with atomic_path(os.path.join(out, stem + ".md")) as tmp, open(tmp, "w") as f:
            f.write(text)
        print(text)
        return report
    paths = a.records or pick_records(a.budget, a.irl, a.dynamics, a.seed)
    if not paths:
        sys.exit(f"cross_isa: the ledger holds no current IRL or dynamics record of budget {a.budget!r}")
    report = {"budget": a.budget, "hardware": hardware_description(), "torch": torch.__version__,
              "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
              "command": "python bench/cross_isa.py " + " ".join(argv if argv is not None else sys.argv[1:]),
              "irl_iterations": a.irl_iterations, "dynamics_steps": a.dynamics_steps, "records": paths,
              "settings": {name: run_setting(name, paths, a) for name in a.settings.split(",")}}
    out = a.out or os.path.join(REPO_ROOT, "reports", "bench")
    stem = a.stem or ("cross_isa_quick" if a.quick else "cross_isa")
    os.makedirs(out, exist_ok=True)
    atomic_write_json(report, os.path.join(out, stem + ".json"))
    with atomic_path(os.path.join(out, stem + ".md")) as tmp, open(tmp, "w") as f:
        f.write(markdown(report))
    print(markdown(report))
    return report


if __name__ == "__main__":
    main()
