"""The campaign's ``--git-commit``: new ledger records are committed, and nothing else is."""

import os
import subprocess

import pytest

from docirl import ledger
from docirl.ledger_commit import LedgerCommitError, commit_new_records, new_records, repository

IDENTITY = {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@example.org",
            "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@example.org"}


def _git(repo, *args) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, check=True).stdout


@pytest.fixture
def repo(tmp_path, monkeypatch):
    for k, v in IDENTITY.items():
        monkeypatch.setenv(k, v)
    _git(tmp_path, "init", "-q")
    (tmp_path / "README").write_text("x\n")
    _git(tmp_path, "add", "README")
    _git(tmp_path, "commit", "-q", "-m", "start")
    return tmp_path


def _record(root, seed: int, command: str = "python -m docirl.experiments.runs --seed 0") -> str:
    path = ledger.record_path(str(root), "irl", "cpu", "hopper-medium-v2", "mlirl", seed, {"seed": seed})
    prov = {"command": command, "machine": {"cpu": "Test CPU"}, "wall_seconds": 120.0}
    ledger.write_record(path, "irl", {"seed": seed}, {"final": 1.0 + seed}, prov)
    return path


def test_new_records_are_committed_with_their_provenance_and_staged_work_is_left_alone(repo):
    root = repo / "ledger"
    first = _record(root, 100, "python -m docirl.campaign --budget cpu")
    (repo / "notes.txt").write_text("staged by hand\n")
    _git(repo, "add", "notes.txt")
    assert new_records(str(root)) == [first]
    commit, bad = commit_new_records(str(root))
    assert commit and bad == []
    log = _git(repo, "log", "-1", "--format=%B")
    assert log.startswith("ledger: 1 record(s)")
    assert "python -m docirl.campaign --budget cpu (Test CPU, 2 min)" in log
    assert "- cpu irl hopper-medium-v2 mlirl seed100-" in log
    committed = _git(repo, "show", "--name-only", "--format=", "HEAD").split()
    assert committed == [os.path.relpath(first, repo)]
    assert _git(repo, "diff", "--cached", "--name-only").split() == ["notes.txt"]  # still staged, not committed
    assert new_records(str(root)) == [] and commit_new_records(str(root)) == (None, [])


def test_a_record_that_fails_its_digest_is_left_out_and_named(repo):
    root = repo / "ledger"
    good, broken = _record(root, 1), _record(root, 2)
    with open(broken) as f:
        text = f.read()
    with open(broken, "w") as f:
        f.write(text.replace('"final":3.0', '"final":4.0'))
    commit, bad = commit_new_records(str(root))
    assert commit and len(bad) == 1 and bad[0].startswith(broken) and "sha256" in bad[0]
    assert _git(repo, "show", "--name-only", "--format=", "HEAD").split() == [os.path.relpath(good, repo)]
    assert new_records(str(root)) == [broken]


def test_a_ledger_outside_git_is_refused_by_name(tmp_path):
    with pytest.raises(LedgerCommitError, match="not inside a git repository"):
        repository(str(tmp_path))


def test_a_record_left_staged_by_a_failed_commit_is_found_and_committed(repo):
    root = repo / "ledger"
    path = _record(root, 7)
    _git(repo, "add", os.path.relpath(path, repo))  # as after `git add` succeeded and the commit did not
    assert new_records(str(root)) == [path]
    commit, _ = commit_new_records(str(root))
    assert commit and _git(repo, "show", "--name-only", "--format=", "HEAD").split() == [os.path.relpath(path, repo)]


def test_records_are_committed_only_on_the_branch_the_campaign_started_on(repo):
    from docirl.ledger_commit import branch

    root = repo / "ledger"
    start = branch(str(root))
    _git(repo, "checkout", "-q", "-b", "elsewhere")
    path = _record(root, 8)
    with pytest.raises(LedgerCommitError, match=f"HEAD left branch '{start}'"):
        commit_new_records(str(root), on_branch=start)
    assert new_records(str(root)) == [path]  # still on disk, uncommitted
    _git(repo, "checkout", "-q", start)
    assert commit_new_records(str(root), on_branch=start)[0]
    _git(repo, "checkout", "-q", "--detach")
    with pytest.raises(LedgerCommitError, match="detached"):
        branch(str(root))
