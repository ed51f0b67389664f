"""Commit the ledger's new records to git as they land (``python -m docirl.campaign --git-commit``).

A record is only durable once it is in git: ``results/`` and an uncommitted ``ledger/`` file die
with the machine. With ``--git-commit`` the campaign commits each record right after it is written,
so a session that ends abruptly loses at most the cells still running.

``commit_new_records`` commits exactly the ledger's untracked or modified record files (``git
ls-files --others --modified``), each first read back with ``docirl.ledger.read_record`` (a record
that fails its digest is left out and named), with a message that names every record's run and the
command and CPU of its provenance. It commits those paths only (``git commit -- <paths>``), so work
staged by hand stays staged, and only while HEAD is on the branch the campaign started on.
Processes that commit at once (two campaigns) take turns on a lock file in the repository's git
directory; a commit git refuses (another ``index.lock``) is retried.
"""

from __future__ import annotations

import fcntl
import os
import subprocess
import time
from contextlib import contextmanager
from typing import Iterator, Optional

from docirl import ledger
from docirl.provenance import cpu_label
from docirl.utils import FileFormatError


class LedgerCommitError(RuntimeError):
    """git could not commit the ledger's records (the message holds git's own words)."""


def _git(repo: str, *args: str) -> subprocess.CompletedProcess:
    try:  # --literal-pathspecs: a record's name is a path, never a glob
        return subprocess.run(["git", "--literal-pathspecs", "-C", repo, *args], capture_output=True, text=True,
                              errors="replace")
    except FileNotFoundError:
        raise LedgerCommitError("git is not installed (no 'git' on PATH)") from None


def repository(root: str) -> str:
    """The top level of the git repository that holds the ledger ``root``; ``LedgerCommitError`` if none."""
    out = _git(root if os.path.isdir(root) else os.path.dirname(os.path.abspath(root)), "rev-parse", "--show-toplevel")
    if out.returncode != 0:
        raise LedgerCommitError(f"the ledger {root!r} is not inside a git repository ({out.stderr.strip()})")
    return out.stdout.strip()


def new_records(root: str) -> list[str]:
    """Paths (absolute) of the record files under ``root`` that HEAD lacks or holds otherwise: untracked
    ones, and tracked ones changed in the working tree or in the index (a record left staged by a
    commit that failed is found again)."""
    repo = repository(root)
    where = os.path.relpath(os.path.abspath(root), repo)
    untracked = _git(repo, "ls-files", "--others", "--exclude-standard", "--full-name", "--", where)
    changed = _git(repo, "diff", "--name-only", "HEAD", "--", where)
    for out in (untracked, changed):
        if out.returncode != 0:
            raise LedgerCommitError(f"git could not list the ledger's files in {repo!r}: {out.stderr.strip()}")
    names = set(untracked.stdout.splitlines()) | set(changed.stdout.splitlines())
    return sorted({os.path.join(repo, n) for n in names if n.endswith(".json") and os.path.exists(os.path.join(repo, n))})


def branch(root: str) -> str:
    """The branch HEAD is on in the ledger's repository; ``LedgerCommitError`` on a detached HEAD."""
    repo = repository(root)
    out = _git(repo, "symbolic-ref", "--quiet", "--short", "HEAD")
    if out.returncode != 0:
        raise LedgerCommitError(f"HEAD is detached in {repo!r}: check out the branch the records belong on")
    return out.stdout.strip()


def _describe(path: str, root: str, record: dict) -> str:
    prov = record.get("provenance") if isinstance(record.get("provenance"), dict) else {}
    where = os.path.relpath(path, root).replace(os.sep, " ").removesuffix(".json")
    cpu = cpu_label(prov.get("machine"))
    wall = prov.get("wall_seconds")
    spent = f", {wall / 60:.0f} min" if isinstance(wall, (int, float)) else ""
    return f"- {where}: {prov.get('command', '?')} ({cpu}{spent})"


@contextmanager
def _commit_lock(repo: str) -> Iterator[None]:
    git_dir = _git(repo, "rev-parse", "--absolute-git-dir").stdout.strip() or os.path.join(repo, ".git")
    with open(os.path.join(git_dir, "docirl-ledger-commit.lock"), "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)  # blocks until the other committer is done
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def commit_new_records(root: str, retries: int = 5, pause_seconds: float = 2.0,
                       on_branch: Optional[str] = None) -> tuple[Optional[str], list[str]]:
    """Commit the ledger's new records: (the commit's hash or None when there was nothing to commit,
    the records left out because they fail to read back, each with the reason). ``on_branch``: commit
    only while HEAD is on that branch (the campaign's branch when it started), else
    ``LedgerCommitError``: a record committed to a branch checked out meanwhile would vanish from
    ``ledger/`` with the next checkout."""
    repo = repository(root)
    current = branch(root) if on_branch is not None else None
    if current != on_branch:
        raise LedgerCommitError(f"HEAD left branch {on_branch!r} (now {current!r}) in {repo!r}: the records "
                                "stay on disk, uncommitted; commit them on that branch by hand")
    with _commit_lock(repo):
        good, bad, lines = [], [], []
        for path in new_records(root):
            try:
                record = ledger.read_record(path)
            except (FileFormatError, OSError) as exc:  # ledger.LedgerError is a FileFormatError
                bad.append(f"{path}: {exc}")
                continue
            good.append(path)
            lines.append(_describe(path, root, record))
        if not good:
            return None, bad
        message = f"ledger: {len(good)} record(s)\n\n" + "\n".join(lines) + "\n\nCommitted by docirl.ledger_commit (campaign --git-commit)."
        rel = [os.path.relpath(p, repo) for p in good]
        error = ""
        for attempt in range(max(1, retries)):
            added = _git(repo, "add", "--", *rel)
            done = _git(repo, "commit", "-q", "-m", message, "--", *rel) if added.returncode == 0 else added
            if done.returncode == 0:
                return _git(repo, "rev-parse", "--short", "HEAD").stdout.strip(), bad
            error = (done.stderr or done.stdout).strip()
            time.sleep(pause_seconds * (attempt + 1))
        raise LedgerCommitError(f"git could not commit {len(rel)} ledger record(s) in {repo!r}: {error}")
