"""How much a fresh clone's ``.git`` grew between two commits, and which folders the growth came from.

    python bench/repo_growth.py                            # growth since the ledger's first commit
    python bench/repo_growth.py --base <commit> --head <commit> --stem repo_growth

``--base`` defaults to the parent of the commit that added ``docirl/ledger.py``, the ledger's first
commit: the growth the ledger's own size limit is counted over.

For each of ``--base`` and ``--head`` a bare clone of this repository is cut to that commit's history
(every other ref dropped) and repacked with ``git gc --prune=now`` (no bitmap index, which a user's
clone does not have): its size is what a user's fresh clone of that commit holds in ``.git``. The new
objects between the two (``git rev-list --objects base..head``) are summed by their size in the head
clone's pack (``%(objectsize:disk)``: compressed, deltas counted as deltas) per path of up to two
components, which tells records (``ledger/cpu``) from re-rendered outputs (``reports/``, executed
notebooks) and code. Both commits must be reachable from a branch or tag (a clone holds nothing else). Writes
``reports/bench/<stem>.{json,md}`` with the commits, the machine and the date. Not part of a test:
the sizes depend on git's delta choices, not on docirl's behaviour.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import subprocess
import sys
import tempfile
from collections import Counter

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from docirl.experiments.reporting import REPO_ROOT, hardware_description  # noqa: E402
from docirl.utils import atomic_path, atomic_write_json  # noqa: E402


def _git(*args: str, cwd: str = REPO_ROOT, stdin: str | None = None) -> str:
    return subprocess.run(["git", *args], cwd=cwd, input=stdin, check=True, capture_output=True, text=True).stdout


def resolve(commit: str) -> str:
    """The full hash of ``commit`` (any revision git understands), or a clear error naming it; refused
    too when no branch or tag reaches it (a clone would not hold it)."""
    try:
        full = _git("rev-parse", "--verify", f"{commit}^{{commit}}").strip()
    except subprocess.CalledProcessError as e:
        raise SystemExit(f"repo_growth: {commit!r} is not a commit of {REPO_ROOT}: {e.stderr.strip()}")
    if not _git("for-each-ref", "--contains", full, "--count=1", "refs/heads", "refs/tags").strip():
        raise SystemExit(f"repo_growth: {commit!r} ({full[:12]}) is on no branch or tag, so a clone does not hold it")
    return full


LEDGER_MODULE = "docirl/ledger.py"


def ledger_start() -> str:
    """The parent of the oldest commit that added ``LEDGER_MODULE``."""
    added = _git("log", "--diff-filter=A", "--format=%H", "--", LEDGER_MODULE).split()
    if not added:
        raise SystemExit(f"repo_growth: no commit added {LEDGER_MODULE}; pass --base")
    return f"{added[-1]}^"


def fresh_clone_bytes(commit: str, workdir: str) -> int:
    """Bytes in ``.git`` of a gc'd bare clone whose only ref is ``commit``."""
    repo = clone_path(workdir, commit)
    _git("clone", "-q", "--bare", "--no-local", REPO_ROOT, repo)
    for ref in _git("for-each-ref", "--format=%(refname)", cwd=repo).split():
        _git("update-ref", "-d", ref, cwd=repo)
    _git("update-ref", "refs/heads/main", commit, cwd=repo)
    _git("symbolic-ref", "HEAD", "refs/heads/main", cwd=repo)
    _git("reflog", "expire", "--expire=now", "--all", cwd=repo)
    _git("-c", "repack.writeBitmaps=false", "gc", "-q", "--prune=now", cwd=repo)
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, files in os.walk(repo) for f in files)


def clone_path(workdir: str, commit: str) -> str:
    """Where ``fresh_clone_bytes`` put the clone of ``commit``."""
    return os.path.join(workdir, commit[:12] + ".git")


def new_objects_by_folder(base: str, head: str, repo: str, depth: int = 2) -> Counter:
    """Bytes in ``repo``'s pack of the objects in ``head``'s history but not ``base``'s, keyed by the
    first ``depth`` path components of the blob (trees and commits under ``(tree)`` / ``(commit)``);
    ``repo`` is the gc'd clone of ``head``, so every object is packed as a user's clone packs it."""
    objects = _git("rev-list", "--objects", f"{base}..{head}", cwd=repo)
    sizes = _git("cat-file", "--batch-check=%(objecttype) %(objectsize:disk) %(rest)", cwd=repo, stdin=objects)
    out: Counter = Counter()
    for line in sizes.splitlines():
        kind, size, *path = line.split(" ", 2)
        key = "/".join(path[0].split("/")[:depth]) if kind == "blob" and path else f"({kind})"
        out[key] += int(size)
    return out


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--base", default=None, help="the earlier commit (default: just before the ledger's first commit)")
    p.add_argument("--head", default="HEAD", help="the later commit (default HEAD)")
    p.add_argument("--top", type=int, default=12, help="folders listed in the report")
    p.add_argument("--out", default=os.path.join(REPO_ROOT, "reports", "bench"))
    p.add_argument("--stem", default="repo_growth")
    a = p.parse_args(argv)
    command = " ".join(["python bench/repo_growth.py", *(argv if argv is not None else sys.argv[1:])])
    base, head = resolve(a.base or ledger_start()), resolve(a.head)
    with tempfile.TemporaryDirectory(prefix="repo_growth-") as tmp:
        base_bytes, head_bytes = fresh_clone_bytes(base, tmp), fresh_clone_bytes(head, tmp)
        folders = new_objects_by_folder(base, head, clone_path(tmp, head))
    mb = 1e6
    report = {"command": command, "base": base, "head": head, "commits": int(_git("rev-list", "--count", f"{base}..{head}")),
              "fresh_clone_mb": {"base": round(base_bytes / mb, 2), "head": round(head_bytes / mb, 2)},
              "growth_mb": round((head_bytes - base_bytes) / mb, 2),
              "new_objects_mb": {k: round(v / mb, 3) for k, v in folders.most_common()},
              "hardware": hardware_description("cpu"),
              "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")}
    os.makedirs(a.out, exist_ok=True)
    atomic_write_json(report, os.path.join(a.out, f"{a.stem}.json"))
    rows = "\n".join(f"| `{k}` | {v / mb:.2f} |" for k, v in folders.most_common(a.top))
    rest = sum(v for _, v in folders.most_common()[a.top:])
    md = (f"# Fresh-clone `.git` growth\n\n"
          f"- command: `{command}`\n"
          f"- base {base[:12]}, head {head[:12]}: {report['commits']} commits; {report['date']}; {report['hardware']}\n"
          f"- `.git` of a gc'd bare clone: {report['fresh_clone_mb']['base']:.1f} MB at base, "
          f"{report['fresh_clone_mb']['head']:.1f} MB at head: **{report['growth_mb']:+.1f} MB**\n"
          f"- the new objects take {sum(folders.values()) / mb:.1f} MB of the head clone's pack (a delta against an "
          f"older object counts as the delta)\n\n"
          f"| new objects under | packed MB |\n|---|---|\n{rows}\n| (the rest) | {rest / mb:.2f} |\n")
    with atomic_path(os.path.join(a.out, f"{a.stem}.md")) as tmp_md, open(tmp_md, "w") as f:
        f.write(md)
    print(md)
    return report


if __name__ == "__main__":
    main()
