"""Provenance: the commit (also without git), the fields every meta.json gets, the published marker,
staleness against the code, and repo-relative paths in messages."""

import os
import subprocess

import pytest

from docirl import provenance
from docirl.provenance import NOT_RECORDED, PAPER_SOURCE, PUBLISHED


def _git(root, *args):
    subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True)


@pytest.fixture()
def repo(tmp_path):
    """A tiny repository with docirl/ code, a notebook and a reports/ folder, one commit."""
    (tmp_path / "docirl").mkdir()
    (tmp_path / "docirl" / "m.py").write_text("x = 1\n")
    (tmp_path / "notebooks").mkdir()
    (tmp_path / "notebooks" / "05_irl_comparison.ipynb").write_text("{}\n")
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / "t.csv").write_text("a\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "c")
    return tmp_path


def test_commit_is_the_short_sha_and_dirty_only_for_code_changes(repo):
    sha = provenance.git_commit(str(repo))
    assert sha != NOT_RECORDED and not sha.endswith("-dirty") and 4 <= len(sha) <= 12
    (repo / "reports" / "t.csv").write_text("b\n")  # outputs being written: not a code change
    assert provenance.git_commit(str(repo)) == sha
    (repo / "docirl" / "m.py").write_text("x = 2\n")
    assert provenance.git_commit(str(repo)) == f"{sha}-dirty"


def test_commit_is_not_recorded_without_a_repository_or_without_git(tmp_path, monkeypatch):
    assert provenance.git_commit(str(tmp_path)) == NOT_RECORDED  # a tarball: no .git

    def no_git(*args, **kwargs):
        raise FileNotFoundError("git")

    monkeypatch.setattr(subprocess, "run", no_git)
    assert provenance.git_commit(provenance.REPO_ROOT) == NOT_RECORDED
    assert provenance.stale_reason({"commit": "abc1234"}, None).startswith("unknown")


def test_complete_adds_commit_notebook_command_and_wall_clock_and_keeps_given_fields(monkeypatch):
    monkeypatch.setenv(provenance.ENV_NOTEBOOK, "reports/smoke/notebooks/01_aleatoric_bounds.ipynb")
    monkeypatch.setenv(provenance.ENV_COMMAND, "make paper BUDGET=smoke")
    monkeypatch.setenv(provenance.ENV_STARTED, "0")
    meta = provenance.complete({"budget": "smoke", "data_source": "x", "seeds": [0], "hardware": "h", "commit": "k"})
    assert meta["commit"] == "k" and meta["notebook"].endswith("01_aleatoric_bounds.ipynb")
    assert meta["command"] == "make paper BUDGET=smoke" and meta["wall_clock_s"] > 1e9 and meta["seeds"] == [0]
    monkeypatch.delenv(provenance.ENV_COMMAND)
    assert provenance.complete({"budget": "cpu"})["command"] == "make paper BUDGET=cpu"


def test_the_papers_tables_carry_published_instead_of_our_seeds_and_hardware():
    meta = provenance.complete(provenance.published({"budget": "cpu", "seeds": [0, 1], "hardware": "Xeon",
                                                     "datasets": ["halfcheetah-medium-v2"]},
                                                    ["ant-medium-expert-v2", "walker2d-medium-expert-v2"]))
    assert meta["data_source"] == PAPER_SOURCE and meta["seeds"] == PUBLISHED and meta["hardware"] == PUBLISHED
    assert meta["datasets"] == ["ant-medium-expert-v2", "walker2d-medium-expert-v2"]
    assert "wall_clock_s" not in meta


def test_make_command_and_seeds_phrase():
    assert provenance.make_command("cpu") == "make paper BUDGET=cpu"
    assert provenance.make_command("smoke", ["a-v2", "b-v2"]) == 'make paper BUDGET=smoke DATASETS="a-v2 b-v2"'
    assert provenance.seeds_phrase([0]) == "one seed (0), no std"
    assert provenance.seeds_phrase([0, 1]) == "mean ± sample std over 2 seeds (0, 1)"


def test_stale_reason_names_the_changed_code_since_the_recorded_commit(repo):
    sha = provenance.git_commit(str(repo))
    nb = "notebooks/05_irl_comparison.ipynb"
    assert provenance.stale_reason({"commit": sha}, nb, root=str(repo)) is None
    assert provenance.stale_reason({}, nb, root=str(repo)) == "unknown: commit not recorded"
    assert "not in this repository" in provenance.stale_reason({"commit": "0123abc"}, nb, root=str(repo))
    (repo / "notebooks" / "05_irl_comparison.ipynb").write_text('{"cells": []}\n')
    assert provenance.stale_reason({"commit": sha}, nb, root=str(repo)) == \
        f"stale: notebooks/05_irl_comparison.ipynb changed since {sha}"
    assert provenance.stale_reason({"commit": sha}, None, root=str(repo)) is None  # not its notebook


def test_display_path_is_repo_relative_inside_the_repo_only(tmp_path):
    root = provenance.REPO_ROOT
    assert provenance.display_path(os.path.join(root, "results", "cpu", "x")) == os.path.join("results", "cpu", "x")
    assert provenance.display_path(str(tmp_path / "x")) == str(tmp_path / "x")


def test_a_change_to_docstrings_or_comments_alone_leaves_outputs_up_to_date(repo):
    sha = provenance.git_commit(str(repo))
    nb = "notebooks/05_irl_comparison.ipynb"
    (repo / "docirl" / "m.py").write_text('"""What m computes (Eq. 8)."""\n# a comment\nx = 1  # the same value\n')
    assert provenance.stale_reason({"commit": sha}, nb, root=str(repo)) is None
    (repo / "docirl" / "m.py").write_text('"""What m computes."""\nx = 2\n')  # the value changed
    assert provenance.stale_reason({"commit": sha}, nb, root=str(repo)) == f"stale: docirl/m.py changed since {sha}"
    (repo / "docirl" / "m.py").write_text("x = 1\n")
    (repo / "docirl" / "new.py").write_text('"""Only a docstring, but a new file."""\n')
    assert "docirl/new.py" not in (provenance.stale_reason({"commit": sha}, nb, root=str(repo)) or "")  # untracked
    assert provenance.code_fingerprint("def f():\n    '''doc'''\n    return 1\n") == \
        provenance.code_fingerprint("def f():\n    return 1  # why\n")
    assert provenance.code_fingerprint("def f():\n    return 1\n") != provenance.code_fingerprint("def f():\n    return 2\n")


ZEN3 = {"cpu": "AMD EPYC", "family_model": "25/1", "isa": "AVX2"}
ZEN4 = {"cpu": "AMD EPYC", "family_model": "25/17", "isa": "AVX512"}


def test_two_cpus_sharing_a_model_name_are_told_apart_by_family_model_and_isa():
    assert provenance.same_cpu(ZEN3, dict(ZEN3)) is True
    assert provenance.same_cpu(ZEN4, ZEN3) is False  # both are "AMD EPYC"
    assert provenance.same_cpu({**ZEN3, "isa": "AVX512"}, ZEN3) is False  # ATEN_CPU_CAPABILITY differed
    assert provenance.same_cpu({"cpu": "Intel Xeon"}, ZEN3) is False
    assert provenance.same_cpu({"cpu": "AMD EPYC"}, ZEN3) is None  # a record from before the ISA was recorded
    assert provenance.same_cpu(None, ZEN3) is False
    assert provenance.cpu_label(ZEN3) == "AMD EPYC (AVX2)" and provenance.cpu_label({"cpu": "AMD EPYC"}) == "AMD EPYC"


def test_family_model_is_read_from_the_first_processor_block(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 25\nmodel\t\t: 17\n"
                    "model name\t: AMD EPYC\n\nprocessor\t: 1\ncpu family\t: 99\nmodel\t\t: 9\n")
    assert provenance.cpu_family_model(str(info)) == "25/17"
    info.write_text("processor\t: 0\nmodel name\t: Some ARM core\n")
    assert provenance.cpu_family_model(str(info)) is None
    assert provenance.cpu_family_model(str(tmp_path / "absent")) is None
    assert provenance.cpu_isa() in ("DEFAULT", "AVX2", "AVX512", "ZVECTOR", "VSX", "SVE256", "SVE128", "NEON")
