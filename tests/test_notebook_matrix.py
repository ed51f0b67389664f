"""Every per-dataset notebook on every kind of dataset it can be given, and ``make paper``'s plan
against the paper-to-output map (docs/outputs.md).

The matrix (smoke budget, stand-in data unless said otherwise):

- ``00_datasets`` on all 12 dataset names: notebook 00 is the only one that reads a dataset's
  *behaviour policy* (one for medium / expert, two for medium-expert), so each name is its own case.
- ``03_uncertainty`` then ``04_transition_stability`` on one dataset per task that together cover
  every level: ``hopper-expert``, ``halfcheetah-medium-expert``, ``walker2d-medium``,
  ``ant-medium-expert`` (``hopper-medium`` is nbval's). What differs by dataset in 03/04 is the task
  (observation width, Ant's 27-dim layout, terminating vs not: HalfCheetah never terminates) and the
  level (medium-expert is a concatenation of two rollouts, a different trajectory layout); these four
  cover each task and each level at least once.
- ``00_datasets`` on the other two sources: a medium-expert D4RL-schema hdf5 file and a Minari
  medium + expert pair, written here (synthetic numbers in the real on-disk formats).
- ``02_dynamics_models`` (Table I) on the D4RL-schema file: with D4RL files in
  ``$D4RL_DATASET_DIR`` Table I runs on them and says so.

Each case runs as its own papermill process with one torch thread, two at a time, into a temporary
output folder and temporary data / results caches (nothing in the repository or the home folder).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from unittest import mock

import pytest

from docirl.experiments import reporting
from docirl.config import ALL_DATASETS, get_budget
from docirl.envs import TASKS

ROOT = reporting.REPO_ROOT
from tests.data.data_builders import make_minari, synthetic_arrays, write_d4rl_file

COVER_03_04 = ("hopper-expert-v2", "halfcheetah-medium-expert-v2", "walker2d-medium-v2", "ant-medium-expert-v2")


@dataclass
class Case:
    """One matrix cell: notebooks run one after another on ``dataset`` with ``source``'s files."""

    name: str
    stems: tuple[str, ...]
    dataset: str
    source: str = "standin"
    returncode: int | None = None
    log: str = ""
    env: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)
    """Papermill parameters beyond ``dataset``, ``budget`` and ``out_dir``."""


CASES = ([Case(f"00-{ds}", ("00_datasets",), ds) for ds in ALL_DATASETS]
         + [Case(f"03+04-{ds}", ("03_uncertainty", "04_transition_stability"), ds) for ds in COVER_03_04]
         + [Case("00-d4rl-hopper-medium-expert-v2", ("00_datasets",), "hopper-medium-expert-v2", "d4rl"),
            Case("00-minari-walker2d-medium-expert-v2", ("00_datasets",), "walker2d-medium-expert-v2", "minari"),
            Case("02-d4rl-hopper-medium-expert-v2", ("02_dynamics_models",), "hopper-medium-expert-v2", "d4rl",
                 params={"datasets": ["hopper-medium-expert-v2"]})])


def readme_output_map() -> list[tuple[str, list[str]]]:
    """(notebook stem, [output name patterns]) for each row of the paper-to-output map
    (``docs/outputs.md``); patterns may hold ``<ds>`` (a dataset name) or ``<task>``."""
    with open(os.path.join(ROOT, "docs", "outputs.md")) as f:
        section = f.read()
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[1].startswith("`"):
            stem = re.findall(r"`([^`]+)`", cells[1])[0]
            rows.append((stem, re.findall(r"`([^`]+)`", cells[2])))
    return rows


def expected_outputs(stem: str, dataset: str) -> list[str]:
    """The map's outputs of ``stem`` for ``dataset``, as names (no extension)."""
    task = dataset.split("-", 1)[0]
    return [p.replace("<ds>", dataset).replace("<task>", task)
            for s, patterns in readme_output_map() if s == stem for p in patterns]


def _prepare_sources(root) -> dict[str, dict]:
    """Environment of each source: stand-in caches pre-filled here (so parallel notebooks never write
    the same file), a D4RL folder with ``hopper_medium_expert-v2.hdf5``, a Minari store with walker2d's
    medium and expert datasets."""
    from docirl.paper.data import load_dataset

    base = {"DOCIRL_DATA": str(root / "data"), "DOCIRL_RESULTS": str(root / "results"),
            "D4RL_DATASET_DIR": str(root / "no-d4rl"), "MINARI_DATASETS_PATH": str(root / "no-minari"),
            "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    d4rl = {**base, "D4RL_DATASET_DIR": str(root / "d4rl")}
    minari_env = {**base, "MINARI_DATASETS_PATH": str(root / "minari")}
    for d in ("data", "results", "no-d4rl", "no-minari", "d4rl", "minari"):
        (root / d).mkdir()
    with mock.patch.dict(os.environ, base):  # restored on exit
        for ds in ALL_DATASETS:
            load_dataset(ds, get_budget("smoke"), seed=0)
        write_d4rl_file(root / "d4rl" / "hopper_medium_expert-v2.hdf5",
                        synthetic_arrays("hopper", n=400, episode_len=40, seed=3))
        os.environ["MINARI_DATASETS_PATH"] = minari_env["MINARI_DATASETS_PATH"]
        make_minari("walker2d", "medium", [30, 30], [(True, False), (False, True)], seed=1)
        make_minari("walker2d", "expert", [40], [(False, True)], seed=2)
    return {"standin": base, "d4rl": d4rl, "minari": minari_env}


def _run_case(case: Case, out_dir: str) -> Case:
    env = {**os.environ, **case.env}
    for stem in case.stems:
        params = {"dataset": case.dataset, "budget": "smoke", "out_dir": out_dir, **case.params}
        executed = os.path.join(out_dir, "notebooks", f"{stem}-{case.name}.ipynb")
        os.makedirs(os.path.dirname(executed), exist_ok=True)
        proc = subprocess.run(
            [sys.executable, "-m", "papermill", os.path.join(ROOT, "notebooks", f"{stem}.ipynb"), executed,
             "-y", json.dumps(params), "--cwd", os.path.join(ROOT, "notebooks"), "--no-progress-bar",
             "-k", "python3"],
            env=env, capture_output=True, text=True, timeout=900)
        case.returncode = proc.returncode
        case.log += proc.stdout[-3000:] + proc.stderr[-3000:]
        if proc.returncode:
            break
    return case


@pytest.fixture(scope="module")
def matrix(tmp_path_factory):
    """Every case executed (two at a time); {case name: (case, its output folder)}."""
    root = tmp_path_factory.mktemp("matrix")
    envs = _prepare_sources(root)
    jobs = []
    for case in CASES:
        case.env = envs[case.source]
        jobs.append((case, str(root / "out" / case.name)))
    with ThreadPoolExecutor(max_workers=2) as pool:
        done = list(pool.map(lambda job: _run_case(*job), jobs))
    return {case.name: (case, out) for case, (_, out) in zip(done, jobs)}


@pytest.mark.parametrize("name", [c.name for c in CASES])
def test_notebook_runs_and_writes_its_outputs(matrix, name):
    case, out = matrix[name]
    assert case.returncode == 0, f"{case.stems} on {case.dataset} ({case.source}) failed:\n{case.log}"
    for stem in case.stems:
        names = expected_outputs(stem, case.dataset)
        assert names, f"docs/outputs.md lists no output of {stem}"
        for output in names:
            metas = [os.path.join(out, kind, f"{output}.meta.json") for kind in ("figures", "tables")]
            found = [m for m in metas if os.path.exists(m)]
            assert found, f"{stem} on {case.dataset}: docs/outputs.md lists {output}, not written to {out}"
            source = reporting.read_meta(found[0])["data_source"]
            expected = {"standin": "not D4RL", "d4rl": "D4RL (hopper_medium_expert-v2.hdf5)",
                        "minari": "Minari"}[case.source]
            if output.endswith("-paper"):  # the paper's own numbers
                expected = "the paper (D4RL)"
            assert expected in source, f"{output}: data source {source!r}, expected {expected!r}"


def test_table1_on_d4rl_files_says_d4rl(matrix):
    """Notebook 02 on the D4RL-schema file: every Table I row names the D4RL file as its data."""
    import pandas as pd

    case, out = matrix["02-d4rl-hopper-medium-expert-v2"]
    assert case.returncode == 0, case.log
    table = pd.read_csv(os.path.join(out, "tables", "table1-dynamics.csv"))
    assert len(table) >= 6 and (table["data"] == "D4RL (hopper_medium_expert-v2.hdf5)").all()
    with open(os.path.join(out, "tables", "table1-dynamics.md")) as f:
        text = f.read()
    assert "Table I (ours on D4RL (hopper_medium_expert-v2.hdf5)" in text and "stand-in" not in text


def test_readme_map_names_only_outputs_its_notebooks_write():
    """Each output the map lists is saved under that name by the notebook it names (static check of
    the notebook source: ``save_figure`` / ``save_table`` with that name, ``<ds>`` / ``<task>`` as an
    f-string field)."""
    rows = readme_output_map()
    assert {stem for stem, _ in rows} >= {"00_datasets", "01_aleatoric_bounds", "02_dynamics_models",
                                         "03_uncertainty", "04_transition_stability", "05_irl_comparison",
                                         "06_ablation"}
    for stem, patterns in rows:
        with open(os.path.join(ROOT, "notebooks", "src", f"{stem}.py")) as f:
            src = f.read()
        for pattern in patterns:
            regex = re.escape(pattern).replace(re.escape("<ds>"), r"\{\w+\}").replace(re.escape("<task>"), r"\{\w+\}")
            assert re.search(rf"""save_(figure|table)\([^\n]*?f?["']{regex}["']""", src), \
                f"docs/outputs.md maps {pattern} to {stem}, whose source does not save it"


def test_make_paper_at_the_paper_budget_plans_every_mapped_output():
    """``make -n paper BUDGET=paper`` runs every notebook of the map, each per-dataset one on all 12
    datasets, and notebook 00 on every task (its ``behaviour-curve-<task>``)."""
    proc = subprocess.run(["make", "-n", "--no-print-directory", "paper", "BUDGET=paper"], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    planned: dict[str, set] = {}
    for m in re.finditer(r"docirl\.pipeline run (\S+) --budget paper(?: --dataset (\S+))?", proc.stdout):
        planned.setdefault(m.group(1), set()).add(m.group(2))
    budget = get_budget("paper")
    for stem, patterns in readme_output_map():
        assert stem in planned, f"make -n paper BUDGET=paper does not run {stem}"
        if any("<ds>" in p or "<task>" in p for p in patterns) and None not in planned[stem]:
            assert planned[stem] == set(budget.datasets), f"{stem} planned on {sorted(planned[stem])}"
        if any("<task>" in p for p in patterns):
            assert {ds.split("-", 1)[0] for ds in planned[stem]} == set(TASKS)
