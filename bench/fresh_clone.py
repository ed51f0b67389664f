"""`make paper` on a fresh clone with the committed ledger: how long, what it computed, what it rendered.

    python bench/fresh_clone.py                                   # make paper BUDGET=cpu COMPUTE=none
    python bench/fresh_clone.py --command "make paper BUDGET=smoke"

Clones the repository's HEAD (the committed files only) into a temporary directory, runs the command
there with an empty data cache (``DOCIRL_DATA``) and no ``results/``, as a new machine would (the
venv is built too), and reports: exit status and wall time; what it computed (dynamics weights fitted,
IRL runs trained rather than restored from the ledger); and how its tables compare with the committed
ones, line by line once the provenance lines (date, commit, machine, wall clock) are set aside.
Writes ``reports/bench/fresh_clone-<budget>[-compute-none].{json,md}``; the clone is removed
unless ``--keep``. Not part of ``make bench`` (it contains a whole ``make paper``).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import glob
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from docirl.experiments.reporting import REPO_ROOT, busy_cores, hardware_description  # noqa: E402
from docirl.provenance import git_commit  # noqa: E402
from docirl.utils import atomic_write_json  # noqa: E402

PROVENANCE_MARKERS = ("regenerate: `make paper", "Published numbers:", "Ledger:", "wall clock")
"""Lines of a rendered table that say when, where and from what it was made, not what it holds."""


def _variable(command: str, name: str, default: str) -> str:
    for word in shlex.split(command):
        if word.startswith(f"{name}="):
            return word.split("=", 1)[1]
    return default


def content_lines(path: str) -> list[str]:
    """A table's Markdown without its provenance lines (``PROVENANCE_MARKERS``)."""
    with open(path) as f:
        return [line for line in f.read().splitlines() if not any(m in line for m in PROVENANCE_MARKERS)]


def compare_tables(clone: str, budget: str) -> dict:
    """Each committed table of ``budget`` against the clone's render: identical content, different,
    or not rendered there."""
    same, different, absent = [], [], []
    for committed in sorted(glob.glob(os.path.join(REPO_ROOT, "reports", budget, "tables", "*.md"))):
        name = os.path.basename(committed)
        rendered = os.path.join(clone, "reports", budget, "tables", name)
        if not os.path.exists(rendered):
            absent.append(name)
        elif content_lines(rendered) == content_lines(committed):
            same.append(name)
        else:
            different.append(name)
    return {"identical": same, "different": different, "not_rendered": absent}


def computed(clone: str, budget: str) -> dict:
    """What the clone's render computed: fitted dynamics models (weights files) and IRL runs that
    were trained (a run directory with a summary and no ``ledger.json`` naming its record)."""
    results = os.path.join(clone, "results", budget)
    weights = glob.glob(os.path.join(results, "**", "weights.pt"), recursive=True)
    summaries = glob.glob(os.path.join(results, "**", "summary.json"), recursive=True)
    trained = [s for s in summaries if not os.path.exists(os.path.join(os.path.dirname(s), "ledger.json"))]
    return {"dynamics_fits": len(weights), "irl_runs_restored": len(summaries) - len(trained),
            "irl_runs_trained": len(trained)}


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--command", default="make paper BUDGET=cpu COMPUTE=none")
    p.add_argument("--out", default=os.path.join(REPO_ROOT, "reports", "bench"))
    p.add_argument("--keep", action="store_true", help="keep the clone (its path is printed)")
    a = p.parse_args(argv)
    budget = _variable(a.command, "BUDGET", "cpu")
    mode = _variable(a.command, "COMPUTE", "all")
    stem = f"fresh_clone-{budget}" + ("-compute-none" if mode == "none" else "")
    work = tempfile.mkdtemp(prefix="docirl-fresh-")
    clone, data = os.path.join(work, "docirl"), os.path.join(work, "data")
    os.makedirs(data)
    subprocess.run(["git", "clone", "--quiet", REPO_ROOT, clone], check=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith("DOCIRL_") and k != "PYTHONPATH"}
    env["DOCIRL_DATA"] = data
    other, commit = busy_cores(), git_commit()
    start = time.perf_counter()
    rc = subprocess.call(a.command, shell=True, cwd=clone, env=env)
    wall = time.perf_counter() - start
    report = {"command": a.command, "returncode": rc, "wall_s": round(wall, 1), "hardware": hardware_description("cpu"),
              "busy_cores_other": round(other, 2), "commit": commit,
              "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
              "computed": computed(clone, budget), "tables": compare_tables(clone, budget)}
    if a.keep:
        print(f"clone kept: {clone}")
    else:
        shutil.rmtree(work, ignore_errors=True)
    os.makedirs(a.out, exist_ok=True)
    atomic_write_json(report, os.path.join(a.out, f"{stem}.json"))
    t, c = report["tables"], report["computed"]
    md = (f"# `{a.command}` on a fresh clone\n\n"
          f"- exit status {rc}; wall time {wall:.0f} s (git clone, venv, stand-in data generation and the render)\n"
          f"- hardware: {report['hardware']}; cores other processes kept busy just before: {other:.2f}\n"
          f"- commit {commit}, {report['date']}; empty data cache, no `results/`\n"
          f"- computed: {c['dynamics_fits']} dynamics fits, {c['irl_runs_trained']} IRL runs trained; "
          f"{c['irl_runs_restored']} IRL runs restored from the ledger\n"
          f"- tables against the committed `reports/{budget}/tables/` (provenance lines aside): "
          f"{len(t['identical'])} identical, {len(t['different'])} different, {len(t['not_rendered'])} not rendered\n")
    if t["different"]:
        md += "\nDifferent: " + ", ".join(f"`{n}`" for n in t["different"]) + "\n"
    tmp = os.path.join(a.out, f"{stem}.md.tmp")
    with open(tmp, "w") as f:
        f.write(md)
    os.replace(tmp, os.path.join(a.out, f"{stem}.md"))
    print(md)
    print(json.dumps(report["tables"], indent=1))
    return report


if __name__ == "__main__":
    sys.exit(0 if main()["returncode"] == 0 else 1)
