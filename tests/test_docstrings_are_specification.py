"""Docstrings and comments in ``docirl/`` specify behaviour; what was measured, when and on which
machine belongs in ``docs/measurement-log.md`` (issue #33).

Every docstring (module, class, function), every other bare string statement (attribute docstrings
of dataclass fields and constants) and every ``#`` comment of ``docirl/**/*.py`` is scanned for a
date, a machine name or a phrase about "this machine". String values the code uses (messages,
record fields, table cells) are not scanned: changing them would change behaviour. Every pointer
``docs/measurement-log.md#<anchor>`` in a docstring or comment must name a section of the log.
"""

from __future__ import annotations

import ast
import io
import os
import re
import tokenize

import pytest

from docirl.utils import heading_anchor

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = os.path.join(ROOT, "docirl")
LOG = os.path.join(ROOT, "docs", "measurement-log.md")

_MONTH = (r"(?:Jan(?:uary)?|Feb(?:ruary)?|Mar(?:ch)?|Apr(?:il)?|May|June?|July?|Aug(?:ust)?|"
          r"Sep(?:t(?:ember)?)?|Oct(?:ober)?|Nov(?:ember)?|Dec(?:ember)?)")
FORBIDDEN: tuple[tuple[str, re.Pattern], ...] = (
    ("a date", re.compile(r"\b(?:19|20)\d\d-\d\d-\d\d\b|\b(?:19|20)\d\d/\d\d/\d\d\b|\b20\d\d-(?:0[1-9]|1[0-2])\b")),
    ("a date", re.compile(rf"\b{_MONTH}\.? \d{{1,2}}(?:st|nd|rd|th)?,? (?:19|20)\d\d\b")),
    ("a date", re.compile(rf"\b\d{{1,2}}(?:st|nd|rd|th)? {_MONTH}\.?,? (?:19|20)\d\d\b")),
    ("a date", re.compile(rf"\b{_MONTH},? (?:19|20)\d\d\b")),
    ("a machine name", re.compile(r"\b(?:Xeon|EPYC|Intel|AMD|AMX|AVX\w*|GFLOP\w*|Ryzen|Threadripper)\b",
                                  re.IGNORECASE)),
    ("a phrase about one machine", re.compile(r"\b(?:this|the idle(?: \d+-core)?) (?:machine|box|laptop)\b",
                                              re.IGNORECASE)),
    ("a path to ../shared", re.compile(r"\.\./shared")),
)
POINTER = re.compile(r"docs/measurement-log\.md#([A-Za-z0-9_-]+)")


def _texts(source: str) -> list[tuple[int, str, str]]:
    """(line, kind, text) of every line of every bare string statement and every comment."""
    out: list[tuple[int, str, str]] = []
    lines = source.splitlines()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            for lineno in range(node.lineno, node.end_lineno + 1):
                out.append((lineno, "docstring", lines[lineno - 1]))
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            out.append((tok.start[0], "comment", tok.string))
    return sorted(out)


def offences(source: str, name: str) -> list[str]:
    """``name:line: <kind> holds <what> (<match>)`` for every forbidden match in ``source``."""
    found = []
    for lineno, kind, text in _texts(source):
        for what, pattern in FORBIDDEN:
            m = pattern.search(text)
            if m:
                found.append(f"{name}:{lineno}: {kind} holds {what} ({m.group(0)!r})")
    return found


def pointers(source: str, name: str) -> list[tuple[str, str]]:
    """(``name:line``, anchor) of every ``docs/measurement-log.md#anchor`` in docstrings and comments."""
    return [(f"{name}:{lineno}", m.group(1)) for lineno, _, text in _texts(source) for m in POINTER.finditer(text)]


def log_anchors() -> set[str]:
    with open(LOG, encoding="utf-8") as f:
        return {heading_anchor(m.group(1)) for m in re.finditer(r"^#{1,6} (.+)$", f.read(), flags=re.M)}


def package_files() -> list[str]:
    return sorted(os.path.join(d, f) for d, _, files in os.walk(PACKAGE) for f in files if f.endswith(".py"))


def _read(path: str) -> tuple[str, str]:
    with open(path, encoding="utf-8") as f:
        return os.path.relpath(path, ROOT), f.read()


SYNTHETIC = '''"""A module measured 2026-12-15."""
from dataclasses import dataclass

X = "2026-12-15"  # a value the code uses is not scanned
"""Chosen on the idle 2-core machine."""


@dataclass
class C:
    """Fine: what it does."""

    a: int = 1
    """Ran at 76 GFLOP/s on a Xeon."""

    def f(self):
        """Measured on December 15, 2026."""
        # ran on this machine
        return "use fp32 on this machine"  # see docs/measurement-log.md#no-such-anchor
'''


def test_the_scanner_flags_dates_machines_and_phrases_in_docstrings_and_comments_only():
    found = offences(SYNTHETIC, "synthetic.py")
    lines = sorted({int(f.split(":")[1]) for f in found})
    assert lines == [1, 5, 13, 16, 17], found
    assert any("synthetic.py:1: docstring holds a date ('2026-12-15')" == f for f in found), found
    assert any(f.startswith("synthetic.py:13:") and "machine name" in f for f in found), found
    assert any(f.startswith("synthetic.py:17: comment holds a phrase about one machine") for f in found), found
    assert not offences('"""Eq. 8 (Yue et al., ICLR 2023): the penalised Bellman target; 2000 iterations."""\n',
                        "clean.py")
    assert pointers(SYNTHETIC, "synthetic.py") == [("synthetic.py:18", "no-such-anchor")]


def test_the_log_has_anchors():
    assert "make-paper-run-time" in log_anchors()
    assert heading_anchor("ddm-posterior") == "ddm-posterior" and heading_anchor("A Heading, Too") == "a-heading-too"


@pytest.mark.parametrize("path", package_files(), ids=lambda p: os.path.relpath(p, ROOT))
def test_docstrings_and_comments_hold_no_dates_or_machines(path):
    name, source = _read(path)
    found = offences(source, name)
    assert not found, "measurement journal in code (move it to docs/measurement-log.md):\n" + "\n".join(found)


def test_every_pointer_into_the_measurement_log_names_a_section():
    anchors = log_anchors()
    found = [(where, anchor) for name, source in map(_read, package_files())
             for where, anchor in pointers(source, name)]
    assert found, "no pointer into docs/measurement-log.md found: the scan reads nothing"
    missing = [f"{where}: #{anchor}" for where, anchor in found if anchor not in anchors]
    assert not missing, "pointers to no section of docs/measurement-log.md:\n" + "\n".join(missing)
