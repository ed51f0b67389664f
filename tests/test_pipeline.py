"""The notebook pipeline: percent-source conversion, stripping, Make rules, the index, and the
README / Makefile staying in step."""

import glob
import json
import os
import re
import subprocess
import sys

import nbformat
import pandas as pd
import pytest

from docirl import pipeline
from docirl.experiments import reporting
from docirl.config import ALL_DATASETS, BUDGETS, get_budget

ROOT = reporting.REPO_ROOT


def test_build_converts_percent_source(tmp_path):
    src = tmp_path / "nb.py"
    src.write_text('# %% [markdown]\n# # Title\n# text\n\n# %% tags=["parameters"]\nx = 1\n\n# %%\nprint(x)\n')
    out = pipeline.build(str(src), str(tmp_path / "nb.ipynb"))
    nb = nbformat.read(out, as_version=4)
    assert [c.cell_type for c in nb.cells] == ["markdown", "code", "code"]
    assert nb.cells[0].source == "# Title\ntext"
    assert nb.cells[1].metadata["tags"] == ["parameters"] and nb.cells[1].source == "x = 1"
    assert nb.metadata["kernelspec"]["name"] == "python3"
    assert [c.id for c in nb.cells] == ["cell-00", "cell-01", "cell-02"]  # stable across rebuilds


def test_strip_removes_execution_metadata(tmp_path):
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1")])
    nb.cells[0].metadata["execution"] = {"iopub.execute_input": "2026-01-01"}
    nb.metadata["papermill"] = {"duration": 3.0}
    widget = nbformat.v4.new_output("display_data", data={
        "application/vnd.jupyter.widget-view+json": {"model_id": "ab12", "version_major": 2, "version_minor": 0},
        "text/plain": "progress:   0%|"})
    nb.cells[0].outputs = [widget, nbformat.v4.new_output("execute_result", data={"text/plain": "1"},
                                                          execution_count=1)]
    path = tmp_path / "a.ipynb"
    nbformat.write(nb, str(path))
    pipeline.strip(str(path))
    text = path.read_text()
    assert "papermill" not in text and "iopub" not in text and "widget-view" not in text
    assert nbformat.read(str(path), as_version=4).cells[0].outputs[0]["data"]["text/plain"] == "1"


@pytest.mark.parametrize("path", sorted(
    os.path.join(ROOT, "notebooks", f) for f in os.listdir(os.path.join(ROOT, "notebooks"))
    if f.endswith(".ipynb")))
def test_committed_notebooks_are_clean_and_parameterised(path):
    nb = nbformat.read(path, as_version=4)
    assert "papermill" not in nb.metadata
    params = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(params) == 1, f"{path}: needs exactly one papermill 'parameters' cell"
    for name in ("dataset", "budget", "seeds", "device", "out_dir"):
        assert re.search(rf"^{name}\s*=", params[0].source, re.M), f"{path}: parameter {name!r} missing"
    assert re.search(r'^budget\s*=\s*"smoke"', params[0].source, re.M), "committed default must be smoke"
    for cell in nb.cells:
        assert "execution" not in cell.metadata


def test_every_pipeline_notebook_has_a_source_and_is_in_sync():
    for spec in pipeline.notebook_specs():
        src = os.path.join(ROOT, "notebooks", "src", f"{spec.stem}.py")
        assert os.path.exists(src), f"{spec.stem}: missing percent source {src}"
        built = nbformat.reads(nbformat.writes(nbformat.read(pipeline.source_path(spec.stem), 4)), 4)
        tmp_nb = pipeline.build(src, src + ".check.ipynb")
        try:
            fresh = nbformat.read(tmp_nb, 4)
        finally:
            os.remove(tmp_nb)
        assert [c.source for c in fresh.cells] == [c.source for c in built.cells], (
            f"notebooks/{spec.stem}.ipynb is out of date with notebooks/src/{spec.stem}.py: run "
            f"python -m docirl.pipeline build --execute notebooks/src/{spec.stem}.py")


def test_makefile_rules_cover_every_notebook_and_dataset():
    text = pipeline.makefile("cpu", ["hopper-medium-v2", "halfcheetah-medium-v2"], "cpu")
    outs = text.splitlines()[0].split(":=", 1)[1].split()
    for spec in pipeline.notebook_specs():
        if spec.scope == "dataset":
            assert f"reports/cpu/notebooks/{spec.stem}-hopper-medium-v2.ipynb" in outs
            assert f"reports/cpu/notebooks/{spec.stem}-halfcheetah-medium-v2.ipynb" in outs
        else:
            assert f"reports/cpu/notebooks/{spec.stem}.ipynb" in outs
    assert "$(PKG_SOURCES)" in text and "$(POLICY_ASSETS)" in text
    # a normal (not order-only) prerequisite: a fresh clone's new venv makes its committed reports stale
    assert "| $(VENV_STAMP)" not in text and "$(VENV_STAMP)" in text
    # a non-default selection gives global notebooks their own targets
    custom = pipeline.makefile("cpu", ["hopper-medium-v2"], "cpu").splitlines()[0]
    for spec in pipeline.notebook_specs():
        if spec.scope == "global":
            assert f"reports/cpu/notebooks/{spec.stem}-hopper-medium-v2.ipynb" in custom


def test_ablation_keeps_its_own_datasets_unless_the_user_selects_some():
    ablation = pipeline._spec("06_ablation")
    cpu = get_budget("cpu")
    assert cpu.ablation_datasets != cpu.datasets  # otherwise this test checks nothing
    # make paper's default selection is the budget's datasets: the ablation uses its own
    assert pipeline.notebook_datasets(ablation, "cpu", list(cpu.datasets)) is None
    assert pipeline.notebook_datasets(ablation, "cpu", ["hopper-medium-v2"]) == ["hopper-medium-v2"]
    # so does Table II (notebook 05: Budget.comparison_datasets, which a task joins by the learnability check)
    assert pipeline.notebook_datasets(pipeline._spec("05_irl_comparison"), "cpu", list(cpu.datasets)) is None
    # so does Table I (notebook 02), which covers all four environments at cpu
    dynamics = pipeline._spec("02_dynamics_models")
    assert pipeline.notebook_datasets(dynamics, "cpu", list(cpu.datasets)) is None
    assert {d.split("-")[0] for d in cpu.default_datasets("dynamics")} == {"hopper", "halfcheetah", "walker2d", "ant"}
    # a budget without its own Table I datasets (paper, smoke) runs Table I on its datasets
    for name in ("paper", "smoke"):
        assert get_budget(name).default_datasets("dynamics") == get_budget(name).datasets
    # Table I's mean ± sample std needs >= 3 seeds at cpu; the IRL tables 5, the fewest a bootstrap
    # interval is computed from (docirl.irl.statistics.MIN_SEEDS_FOR_INTERVAL); others use their seeds
    from docirl.irl.statistics import MIN_SEEDS_FOR_INTERVAL

    assert len(cpu.default_seeds("dynamics")) >= 3 and len(cpu.seeds) >= MIN_SEEDS_FOR_INTERVAL
    for name in ("paper", "smoke"):
        assert get_budget(name).default_seeds("dynamics") == get_budget(name).seeds
    # notebook 00 documents those datasets too; the per-dataset analyses stay on the selection
    rules = pipeline.makefile("cpu", list(cpu.datasets), "cpu").splitlines()[0]
    assert "reports/cpu/notebooks/00_datasets-walker2d-medium-v2.ipynb" in rules
    assert "03_uncertainty-walker2d-medium-v2" not in rules
    assert pipeline.used_datasets("cpu", ["hopper-medium-v2"]) == ["hopper-medium-v2"]
    # every other global notebook gets the selection as it is
    bounds = pipeline._spec("01_aleatoric_bounds")
    assert pipeline.notebook_datasets(bounds, "cpu", list(cpu.datasets)) == list(cpu.datasets)


def test_index_lists_outputs_with_provenance(tmp_path, monkeypatch):
    monkeypatch.setattr(pipeline, "REPO_ROOT", str(tmp_path))
    monkeypatch.setattr(pipeline, "report_dir", lambda b: str(tmp_path / "reports" / b))
    out = str(tmp_path / "reports" / "smoke")
    os.makedirs(os.path.join(out, "figures"))
    os.makedirs(os.path.join(out, "tables"))
    meta = reporting.provenance("smoke", "standin", [0, 1])
    reporting.save_table(pd.DataFrame({"a": [1.5]}, index=["row"]), "t1", out, meta, caption="cap")
    index = pipeline.write_index("smoke")
    text = open(index).read()
    assert "t1" in text and "standin" in text and "[0, 1]" in text
    for ext in ("md", "tex", "csv"):
        assert os.path.exists(os.path.join(out, "tables", f"t1.{ext}"))
    assert "index-smoke.md" in open(tmp_path / "reports" / "index.md").read()


def test_budgets_are_consistent():
    assert set(BUDGETS) == {"smoke", "cpu", "paper"}
    assert BUDGETS["paper"].dataset_transitions == 1_000_000
    assert set(BUDGETS["paper"].datasets) == set(ALL_DATASETS) and len(ALL_DATASETS) == 12
    assert BUDGETS["smoke"].dataset_transitions < BUDGETS["cpu"].dataset_transitions
    with pytest.raises(KeyError, match="smoke"):
        get_budget("huge")


def test_an_unknown_backend_stops_the_pipeline_before_any_notebook_runs(monkeypatch):
    from docirl.pipeline import main

    monkeypatch.setenv("DOCIRL_BACKEND", "dask")
    with pytest.raises(SystemExit, match=r"DOCIRL_BACKEND must be one of \('local', 'ray'\), got 'dask'"):
        main(["run", "01_aleatoric_bounds", "--budget", "smoke"])


def test_readme_commands_exist_in_makefile():
    makefile = open(os.path.join(ROOT, "Makefile")).read()
    readme = open(os.path.join(ROOT, "README.md")).read()
    targets = set(re.findall(r"^([a-z][\w-]*):", makefile, re.M))
    # every `make X` the README names, at a line's start or inline in backquotes
    mentioned = set(re.findall(r"^make ([a-z][\w-]*)", readme, re.M)) | set(re.findall(r"`make ([a-z][\w-]*)", readme))
    assert {"paper", "test"} <= mentioned  # the scan reads the README's commands
    for cmd in mentioned:
        assert cmd in targets, f"README mentions 'make {cmd}' but the Makefile has no such target"
    ci = open(os.path.join(ROOT, ".ci", "run")).read()
    assert "make test" in ci


def test_index_with_an_unknown_budget_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(pipeline, "REPO_ROOT", str(tmp_path))
    (tmp_path / "reports").mkdir()
    with pytest.raises(SystemExit, match=r"unknown budget 'nope' \(--budget, make's BUDGET\); expected one of "
                                         r"\['cpu', 'paper', 'smoke'\]"):
        pipeline.main(["index", "--budget", "nope"])
    with pytest.raises(ValueError, match="unknown budget 'nope'"):
        pipeline.write_index("nope")
    assert os.listdir(tmp_path / "reports") == []  # no index-nope.md, no link in index.md


def test_run_validates_every_argument_before_a_kernel_starts(tmp_path, monkeypatch):
    import papermill

    def no_kernel(*args, **kwargs):
        raise AssertionError("a kernel was started")

    monkeypatch.setattr(papermill, "execute_notebook", no_kernel)
    monkeypatch.setattr(pipeline, "report_dir", lambda b: str(tmp_path / "reports" / b))
    cases = [
        (["00_datasets", "--budget", "smoke", "--dataset", "foo-v2"], r"unknown dataset 'foo-v2' \(--dataset\)"),
        (["00_datasets", "--budget", "smoke"], "runs per dataset: pass --dataset"),
        (["99_nothing", "--budget", "smoke"], "unknown notebook '99_nothing'"),
        (["01_aleatoric_bounds", "--budget", "smoke", "--datasets", "hopper-medium-v2 bar"],
         r"unknown dataset\(s\) \['bar'\] \(--datasets, make's DATASETS\)"),
        (["01_aleatoric_bounds", "--budget", "smoke", "--device", "gpu"], r"unknown device 'gpu' \(--device"),
        (["01_aleatoric_bounds", "--budget", "smoke", "--methods", "mlirl"], r"--methods applies to \['05_irl_comparison'\]"),
        (["05_irl_comparison", "--budget", "smoke", "--methods", "nope"], r"methods \(--methods\): unknown method 'nope'"),
        (["05_irl_comparison", "--budget", "smoke", "--methods", "ours-literal"], "not among this table's methods"),
    ]
    for argv, message in cases:
        with pytest.raises(SystemExit, match=message):
            pipeline.main(["run", *argv])
    with pytest.raises(ValueError, match="unknown dataset 'foo-v2'"):
        pipeline.run("00_datasets", "smoke", "foo-v2", ["hopper-medium-v2"])
    assert not (tmp_path / "reports").exists()  # no .partial.ipynb, not even the folder


def test_make_paper_with_a_bad_budget_ends_with_the_reason_and_leaves_no_tmp():
    """Run with this interpreter and without the venv stamp, so make never (re)builds the venv."""
    build = os.path.join(ROOT, ".build")
    before = set(os.listdir(build)) if os.path.isdir(build) else set()
    out = subprocess.run(["make", "--no-print-directory", "VENV_STAMP=", f"PY={sys.executable}", "paper",
                          "BUDGET=nope"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    last = out.stderr.strip().splitlines()[-1]
    assert out.returncode != 0
    assert re.search(r"\*\*\* make paper: .*unknown budget 'nope' \(--budget, make's BUDGET\); expected one of "
                     r"\['cpu', 'paper', 'smoke'\]", last), out.stderr
    after = set(os.listdir(build))
    assert not [f for f in after - before if "nope" in f], after - before  # no .mk.tmp, no .mk


def test_strip_moves_stale_cache_notices_out_of_the_notebook(tmp_path, capsys):
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1")])
    notice = nbformat.v4.new_output("stream", name="stderr", text=(
        "docirl/paper/store.py:107: StaleResultWarning: results/cpu/dynamics/x: holds a model fit on "
        "other data; moved to results/cpu/dynamics/x.stale-1 and recomputing\n"))
    other = nbformat.v4.new_output("stream", name="stderr", text="a real problem\n")
    nb.cells[0].outputs = [notice, other]
    path = tmp_path / "a.ipynb"
    nbformat.write(nb, str(path))
    pipeline.strip(str(path))
    outputs = nbformat.read(str(path), as_version=4).cells[0].outputs
    assert [o["text"] for o in outputs] == ["a real problem\n"]
    assert "moved to results/cpu/dynamics/x.stale-1" in capsys.readouterr().err  # told to whoever ran make


def test_run_passes_a_relative_out_dir_and_the_provenance_environment(tmp_path, monkeypatch):
    import papermill

    from docirl import provenance

    seen = {}

    def fake_execute(source, out, parameters, **kwargs):
        seen.update(parameters=parameters, env={k: os.environ.get(k) for k in
                                                (provenance.ENV_NOTEBOOK, provenance.ENV_COMMAND)})
        nbformat.write(nbformat.v4.new_notebook(), out)

    monkeypatch.setattr(papermill, "execute_notebook", fake_execute)
    monkeypatch.setattr(pipeline, "report_dir", lambda b: os.path.join(ROOT, "reports", "interactive", "pipeline-test"))
    monkeypatch.delenv(provenance.ENV_COMMAND, raising=False)
    out = pipeline.run("01_aleatoric_bounds", "smoke", None, ["hopper-medium-v2"])
    try:
        assert not os.path.isabs(seen["parameters"]["out_dir"])  # no machine's path in the notebook
        assert os.path.normpath(os.path.join(ROOT, "notebooks", seen["parameters"]["out_dir"])) == \
            os.path.dirname(os.path.dirname(out))
        assert seen["env"][provenance.ENV_COMMAND] == "make paper BUDGET=smoke"
        assert seen["env"][provenance.ENV_NOTEBOOK].endswith("notebooks/01_aleatoric_bounds.ipynb")
        assert provenance.ENV_COMMAND not in os.environ  # restored after the run
    finally:
        os.remove(out)
    pipeline.run("01_aleatoric_bounds", "smoke", None, ["walker2d-medium-v2"])
    assert seen["env"][provenance.ENV_COMMAND] == 'make paper BUDGET=smoke DATASETS="walker2d-medium-v2"'
    out = pipeline.run("05_irl_comparison", "smoke", None, ["walker2d-medium-v2"], methods=["mlirl", "ours"])
    try:  # a method selection: the parameter reaches the notebook and the command says how to repeat it
        assert seen["parameters"]["methods"] == ["mlirl", "ours"]
        assert seen["env"][provenance.ENV_COMMAND] == ('python -m docirl.pipeline run 05_irl_comparison --budget smoke '
                                                       '--datasets "walker2d-medium-v2" --device cpu --methods "mlirl ours"')
    finally:
        os.remove(out)


def test_index_rows_carry_commit_and_command_and_the_top_index_links_claims_and_benchmarks(tmp_path, monkeypatch):
    monkeypatch.setattr(pipeline, "REPO_ROOT", str(tmp_path))
    monkeypatch.setattr(pipeline, "report_dir", lambda b: str(tmp_path / "reports" / b))
    out = str(tmp_path / "reports" / "cpu")
    os.makedirs(os.path.join(out, "tables"))
    os.makedirs(tmp_path / "reports" / "bench")
    (tmp_path / "reports" / "bench" / "sac_throughput.md").write_text("x\n")
    meta = reporting.provenance("cpu", "standin", [0, 1])
    reporting.save_table(pd.DataFrame({"a": [1.5]}, index=["row"]), "t1", out, {**meta, "commit": "abc1234"})
    reporting.save_table(pd.DataFrame({"a": ["1"]}, index=["row"]), "t1-paper", out,
                         {**meta, "data_source": "the paper (D4RL)"})
    text = open(pipeline.write_index("cpu")).read()
    assert "| abc1234 |" in text and "`make paper BUDGET=cpu`" in text
    assert "[Claims of the paper, checked](cpu/claims.md)" in text and os.path.exists(os.path.join(out, "claims.md"))
    paper_row = next(line for line in text.splitlines() if line.startswith("| [t1-paper]"))
    assert "| published | published |" in paper_row
    top = open(tmp_path / "reports" / "index.md").read()
    assert top.index("cpu/claims.md") < top.index("index-cpu.md") < top.index("bench/sac_throughput.md")


@pytest.mark.parametrize("path", sorted(glob.glob(os.path.join(ROOT, "reports", "smoke", "notebooks", "*.ipynb"))))
def test_committed_smoke_notebooks_carry_no_absolute_paths_or_warnings(path):
    text = open(path).read()
    for marker in (ROOT, "/work/", "/home/", "/tmp/", "Warning:"):
        assert marker not in text, f"{path}: contains {marker!r}"


def test_behaviour_training_state_is_written_outside_git():
    """``make behaviour-policies`` trains in ``BEHAVIOUR_RUNS``: git must ignore it (a re-selection
    commits the selected policies only), while the committed resume state stays tracked."""
    with open(os.path.join(ROOT, "Makefile")) as f:
        default = re.search(r"^BEHAVIOUR_RUNS \?= (\S+)$", f.read(), re.M).group(1)
    probe = f"{default}/hopper/checkpoint.pt"
    ignored = subprocess.run(["git", "check-ignore", "-q", probe], cwd=ROOT)
    tracked = subprocess.run(["git", "ls-files", "--error-unmatch", "behaviour_runs/hopper/checkpoint.pt"],
                             cwd=ROOT, capture_output=True)
    assert ignored.returncode == 0, f"{probe} (make's BEHAVIOUR_RUNS default) is not ignored by git"
    assert tracked.returncode == 0
