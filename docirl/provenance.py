"""Where an output came from: the git commit, the notebook, the wall-clock time and the command that
regenerates it. ``docirl.experiments.reporting.save_table`` / ``save_figure`` add these fields to every
``.meta.json`` (``complete``); ``docirl.pipeline`` passes the notebook and the command to the
notebook's kernel through the environment (``run_environment``) and reads them back for the index.

Nothing here fails when git or ``.git`` is missing (a tarball of the repository): the commit is then
``NOT_RECORDED``.
"""

from __future__ import annotations

import os
import platform
import subprocess
import time
from typing import Iterable, Optional

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
"""The repository (or unpacked tarball) this package runs from."""

NOT_RECORDED = "not recorded"
"""What a field says when the run that wrote an output did not record it (older outputs, no git)."""

PUBLISHED = "published"
"""Seeds and hardware of a table of the paper's own numbers: they are the paper's, not ours."""

PAPER_SOURCE = "the paper (D4RL)"
"""``data_source`` of every table that holds the paper's published numbers."""

ENV_NOTEBOOK = "DOCIRL_NOTEBOOK"
"""Environment variable: the executed notebook (repo-relative path) a kernel writes."""
ENV_COMMAND = "DOCIRL_COMMAND"
"""Environment variable: the ``make`` command that regenerates the notebook's outputs."""
ENV_STARTED = "DOCIRL_STARTED"
"""Environment variable: the notebook's start, seconds since the epoch."""

_IMPORTED_AT = time.time()  # the start of an interactive session (no ENV_STARTED)

CODE_PATHS = ("docirl", "pyproject.toml", "requirements.txt")
"""What every output depends on besides its notebook (the Makefile's ``PKG_SOURCES``, policy assets
and the venv's requirements)."""

EXCLUDED_FROM_DIRTY = ("reports", "results", "behaviour_runs", "ledger")
"""Paths whose changes do not make a commit "dirty": outputs being written are not code changes."""


def _cpuinfo_fields(cpuinfo: str = "/proc/cpuinfo") -> dict[str, str]:
    """``{field: value}`` of ``cpuinfo``, each field's first occurrence (the first processor's), or ``{}``
    where the file cannot be read."""
    fields: dict[str, str] = {}
    try:
        with open(cpuinfo) as f:
            for line in f:
                name, sep, value = line.partition(":")
                if sep:
                    fields.setdefault(name.strip(), value.strip())
    except OSError:
        pass
    return fields


def cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo (or what ``platform`` knows)."""
    return _cpuinfo_fields().get("model name") or platform.processor() or platform.machine() or "unknown"


def cpu_family_model(cpuinfo: str = "/proc/cpuinfo") -> Optional[str]:
    """``"<cpu family>/<model>"`` of ``cpuinfo``'s first processor (two CPU generations sold under one
    model name differ here), or None where it is not given."""
    fields = _cpuinfo_fields(cpuinfo)
    if "cpu family" not in fields or "model" not in fields:
        return None
    return f"{fields['cpu family']}/{fields['model']}"


def cpu_isa() -> str:
    """The vector ISA ATen's kernels dispatch to in this process (``torch.backends.cpu.get_cpu_capability()``;
    the environment variable ``ATEN_CPU_CAPABILITY`` lowers it): which kernels computed a number."""
    import torch

    return str(torch.backends.cpu.get_cpu_capability())


def cpu_label(machine: dict) -> str:
    """A record's ``provenance["machine"]`` as a short label: its CPU model, with the ISA where the
    record names it (``"<model> (<isa>)"``); ``"?"`` when nothing is recorded."""
    if not isinstance(machine, dict):
        return "?"
    cpu = str(machine.get("cpu", "?"))
    return f"{cpu} ({machine['isa']})" if machine.get("isa") else cpu


def same_cpu(made_on: dict, here: dict) -> Optional[bool]:
    """Whether a record made on ``made_on`` (its ``provenance["machine"]``) was made on a CPU like ``here``
    (``docirl.ledger.machine()``): False when the model names differ or the ISA or family/model that both
    name differ, True when all three are named and equal, None (cannot tell) when the record names its
    model only, as records made before the ISA was recorded do: one model name can cover CPUs of
    several generations and vector widths."""
    made_on = made_on if isinstance(made_on, dict) else {}
    if made_on.get("cpu") != here.get("cpu"):
        return False
    fields = ("isa", "family_model")
    if any(made_on.get(k) and here.get(k) and made_on[k] != here[k] for k in fields):
        return False
    return True if all(made_on.get(k) and here.get(k) for k in fields) else None


def _git(*args: str, root: str = REPO_ROOT) -> Optional[str]:
    """``git -C root <args>``'s stdout, or None when git or the repository is missing or it fails."""
    try:
        done = subprocess.run(["git", "-C", root, *args], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def git_commit(root: str = REPO_ROOT) -> str:
    """The short sha of ``HEAD``, with ``-dirty`` when tracked code (not reports/ or results/)
    differs from it; ``NOT_RECORDED`` without git or a repository."""
    sha = _git("rev-parse", "--short", "HEAD", root=root)
    if not sha:
        return NOT_RECORDED
    status = _git("status", "--porcelain", "--untracked-files=no", "--", ".",
                  *[f":(exclude){p}" for p in EXCLUDED_FROM_DIRTY], root=root)
    return f"{sha}-dirty" if status else sha


def _selection(flag: str, names: Iterable[str]) -> str:
    """`` <flag>="a b"`` for a non-empty selection ``names``, else ``""``."""
    names = " ".join(names)
    return f' {flag}"{names}"' if names else ""


def make_command(budget: str, datasets: Iterable[str] = ()) -> str:
    """The ``make paper`` command line for ``budget`` and a dataset selection (empty: the budget's own)."""
    return f"make paper BUDGET={budget}" + _selection("DATASETS=", datasets)


def pipeline_command(stem: str, budget: str, datasets: Iterable[str], device: str, methods: Iterable[str]) -> str:
    """The ``docirl.pipeline run`` command line of notebook ``stem`` with a method selection (which
    ``make paper`` has no variable for); ``datasets`` empty: the budget's own."""
    return (f"python -m docirl.pipeline run {stem} --budget {budget}{_selection('--datasets ', datasets)} "
            f"--device {device}{_selection('--methods ', methods)}")


def run_environment(notebook: str, command: str) -> dict[str, str]:
    """The environment variables ``docirl.pipeline`` sets for a notebook's kernel."""
    return {ENV_NOTEBOOK: notebook, ENV_COMMAND: command, ENV_STARTED: f"{time.time():.3f}"}


def display_path(path: str, root: str = REPO_ROOT) -> str:
    """``path`` relative to the repository when it lies inside it, else unchanged (what messages
    that end up in committed notebooks print: no machine's absolute paths)."""
    absolute = os.path.abspath(path)
    inside = os.path.commonpath([absolute, os.path.abspath(root)]) == os.path.abspath(root)
    return os.path.relpath(absolute, root) if inside else path


def complete(meta: dict) -> dict:
    """``meta`` plus what every ``.meta.json`` records: ``commit``, ``notebook``, ``command`` and
    ``wall_clock_s`` (seconds from the notebook's start to this output). Fields already in ``meta``
    are kept. A table of the paper's numbers (``data_source`` = ``PAPER_SOURCE``) gets ``PUBLISHED``
    as its seeds, hardware and device: none of them is ours."""
    out = dict(meta)
    out.setdefault("commit", git_commit())
    out.setdefault("notebook", os.environ.get(ENV_NOTEBOOK, "interactive (not run by make paper)"))
    out.setdefault("command", os.environ.get(ENV_COMMAND) or make_command(str(out.get("budget", "cpu"))))
    started = float(os.environ.get(ENV_STARTED) or _IMPORTED_AT)
    out.setdefault("wall_clock_s", round(time.time() - started, 1))
    if out.get("data_source") == PAPER_SOURCE:
        out.update(seeds=PUBLISHED, hardware=PUBLISHED, device=PUBLISHED)
        out.pop("wall_clock_s", None)
    return out


def published(meta: dict, datasets: Iterable[str]) -> dict:
    """The metadata of a table of the paper's numbers on the paper's ``datasets`` (``complete``
    then marks its seeds and hardware as published)."""
    return {**meta, "data_source": PAPER_SOURCE, "datasets": list(datasets)}


def seeds_phrase(seeds: Iterable[int]) -> str:
    """How a caption names what its cells are: one seed's value, or mean ± sample std over n seeds."""
    seeds = list(seeds)
    if len(seeds) == 1:
        return f"one seed ({seeds[0]}), no std"
    return f"mean ± sample std over {len(seeds)} seeds ({', '.join(map(str, seeds))})"


def stale_reason(meta: dict, notebook_source: Optional[str], root: str = REPO_ROOT) -> Optional[str]:
    """Why an output may be out of date with the code, or None when it is up to date: the code
    (``CODE_PATHS``) or its notebook (``notebook_source``, repo-relative) changed since the commit
    recorded in ``meta``. A Python file whose change touches only docstrings and comments does not
    count (``code_changed``): what it computes is the same. Says so when that cannot be told (no
    commit recorded, no git)."""
    commit = str(meta.get("commit") or NOT_RECORDED)
    if commit == NOT_RECORDED:
        return "unknown: commit not recorded"
    sha = commit.removesuffix("-dirty")
    if not _known_commit(sha, root):
        return f"unknown: commit {sha} not in this repository (or no git)"
    changed = _changed_since(sha, notebook_source, root)
    if changed is None:
        return f"unknown: git diff against {sha} failed"
    files = [f for f in changed.splitlines() if code_changed(f, sha, root)]
    if files:
        more = f" and {len(files) - 3} more" if len(files) > 3 else ""
        return f"stale: {', '.join(files[:3])}{more} changed since {sha}"
    return "unknown: rendered from uncommitted code" if commit.endswith("-dirty") else None


def code_fingerprint(text: str) -> str:
    """The syntax tree of Python source ``text`` without its docstrings and bare string statements
    (attribute docstrings), as text: equal for two versions that differ only in docstrings,
    comments and layout."""
    import ast

    tree = ast.parse(text)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list):
            kept = [n for n in body if not (isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant)
                                            and isinstance(n.value.value, str))]
            node.body = kept or [ast.Pass()]
    return ast.dump(tree, include_attributes=False)


def code_changed(path: str, sha: str, root: str = REPO_ROOT) -> bool:
    """Whether repo-relative ``path`` computes differently now than at ``sha``: any change to a
    non-Python file, a new or deleted file, or a Python file whose ``code_fingerprint`` differs."""
    if not path.endswith(".py"):
        return True
    old = _git("show", f"{sha}:{path}", root=root)
    try:
        with open(os.path.join(root, path)) as f:
            new = f.read()
    except OSError:
        return True
    if old is None:
        return True
    try:
        return code_fingerprint(old) != code_fingerprint(new)
    except SyntaxError:
        return True


def _known_commit(sha: str, root: str) -> bool:
    return _git("cat-file", "-e", f"{sha}^{{commit}}", root=root) is not None


def _changed_since(sha: str, notebook_source: Optional[str], root: str) -> Optional[str]:
    """The code files (and ``notebook_source``) that differ between ``sha`` and the working tree."""
    paths = list(CODE_PATHS) + ([notebook_source] if notebook_source else [])
    return _git("diff", "--name-only", sha, "--", *paths, root=root)


def inputs_path(notebook: str) -> str:
    """``<executed notebook without .ipynb>.inputs.json``: the ledger records its render read."""
    return notebook[: -len(".ipynb")] + ".inputs.json"


def recorded_inputs(notebook: str, root: str = REPO_ROOT) -> Optional[dict]:
    """The ledger records the render of executed ``notebook`` (repo-relative) read and looked for in
    vain: its ``<notebook>.inputs.json`` (``docirl.pipeline.write_inputs``), None when the render
    predates them (or the file is absent)."""
    import json

    path = os.path.join(root, inputs_path(notebook))
    if not notebook.endswith(".ipynb") or not os.path.exists(path):
        return None
    with open(path) as f:
        body = json.load(f)
    if not isinstance(body, dict) or set(body) != {"read", "missing"}:
        raise ValueError(f"{path}: expected the keys 'read' and 'missing' (docirl.pipeline.write_inputs)")
    return body


def input_changes(inputs: dict, root: str = REPO_ROOT) -> dict[str, list[str]]:
    """``{"changed": [...], "new": [...]}``: the records ``inputs`` read that are gone or hold other
    contents now (their ``sha256`` differs), and the records it looked for in vain that exist now."""
    import json

    def sha(path: str) -> Optional[str]:
        full = path if os.path.isabs(path) else os.path.join(root, path)
        if not os.path.exists(full):
            return None
        try:
            with open(full) as f:
                return json.load(f).get("sha256")
        except (OSError, ValueError):
            return "unreadable"

    return {"changed": [p for p, digest in inputs["read"].items() if sha(p) != digest],
            "new": [p for p in inputs["missing"] if sha(p) is not None]}


def up_to_date(meta: dict, notebook_source: Optional[str], root: str = REPO_ROOT) -> str:
    """The index's verdict on an output. Stale by its inputs: a ledger record its render read changed,
    a record it looked for in vain exists now (``recorded_inputs``, ``input_changes``), or its notebook
    changed since the recorded commit. Code that changed since then does not make the numbers stale
    (they are the records'); the verdict says so and names the files, since a re-render from the
    ledger refreshes the text. An output rendered before inputs were recorded falls back to the code
    rule (``stale_reason``)."""
    notebook = str(meta.get("notebook") or "")
    inputs = recorded_inputs(notebook, root) if notebook.startswith("reports/") else None
    if inputs is None:
        return stale_reason(meta, notebook_source, root) or "yes"
    changes = input_changes(inputs, root)
    if changes["changed"] or changes["new"]:
        first = (changes["changed"] + changes["new"])[0]
        return (f"stale: {len(changes['changed'])} record(s) it read changed, {len(changes['new'])} new record(s) "
                f"for its cells (e.g. {first})")
    sha = str(meta.get("commit") or NOT_RECORDED).removesuffix("-dirty")
    if notebook_source and sha != NOT_RECORDED and _known_commit(sha, root):
        if _git("diff", "--name-only", sha, "--", notebook_source, root=root):
            return f"stale: notebook {notebook_source} changed since {sha}"
    code = stale_reason(meta, None, root)
    if code is None:
        return "yes"
    reason = code.removeprefix("stale: ")
    return f"yes: its {len(inputs['read'])} ledger input(s) are unchanged; {reason} (a re-render refreshes the text)"
