"""The run ledger: a compact, text-only record of every expensive result, tracked in git.

Weights and caches live in ``results/`` and die with a machine; the ledger is what survives. Each
completed expensive unit (an IRL run, a dynamics model's fit and its Table I scores) writes one
JSON record under ``ledger/`` (``ledger_root``)::

    ledger/<budget>/<kind>/<dataset>/<name>/seed<k>-<key digest>.json

A record holds

* ``key``: everything that determines the result (an IRL run's ``config.json``: method config, data
  and expert fingerprints, the dynamics model's config; a model's config and data fingerprint), and
  ``key_sha256``, its digest (``key_digest``), which also names the file: a record made with another
  config, data or budget has another name and is never found;
* ``result``: the numbers (never weights);
* ``provenance``: code commit, machine, torch version, date, wall-clock seconds;
* ``sha256``: the digest of all of the above (``body_digest``), checked on every read, so a
  truncated, edited or corrupt record fails naming the file and the field instead of being used.

Readers look in the ledger first (``find``): a record whose key matches is used as it is and nothing
is recomputed. ``DOCIRL_LEDGER`` points elsewhere; set to an empty string it switches the ledger off
(every result is computed from scratch and nothing is recorded).

``DOCIRL_COMPUTE`` says whether a result the ledger lacks may be computed (``compute_mode``): ``all``
(the default) computes and records it; ``none`` renders from the ledger alone: ``recorded`` raises
``NotRecorded`` naming the missing record instead of computing it, and the IRL job grid
(``docirl.experiments.runs.run_experiments``) leaves out the runs it holds no record of, which the
tables then show as not run.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import platform
from typing import Any, Callable, Iterable, Iterator, Optional

from docirl.provenance import cpu_family_model, cpu_isa, cpu_label, cpu_model
from docirl.utils import FileFormatError, atomic_path, json_normalised, read_json

SCHEMA = 1
"""Version of the record layout; a record of another schema is refused with the file named."""
LEDGER_ENV = "DOCIRL_LEDGER"
"""Environment variable: the ledger's root (empty: no ledger)."""
COMPUTE_ENV = "DOCIRL_COMPUTE"
"""Environment variable: ``all`` (default) or ``none`` (``compute_mode``)."""
COMPUTE_MODES = ("all", "none")
"""The values of ``COMPUTE_ENV``: compute what the ledger lacks, or only read the ledger."""
INPUTS_ENV = "DOCIRL_INPUTS_LOG"
"""Environment variable: a file to which every lookup and write of a record appends one line
(``log_input``); set by ``docirl.pipeline`` while a notebook renders, so an output knows the records
it read and the ones it looked for in vain (``docirl.provenance.up_to_date``)."""
KINDS = ("irl", "dynamics", "measurement")
"""What a record can describe: an IRL run, a dynamics model's fit and scores, any other measurement
a notebook takes long to make (``recorded``)."""
DIGEST_CHARS = 12
"""Hex characters of the key digest in a record's file name."""
_FIELDS = ("schema", "kind", "key", "key_sha256", "result", "provenance", "sha256")

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class LedgerError(FileFormatError):
    """A ledger record is truncated, corrupt, edited or of another schema (the message names the file
    and the field)."""


class NotRecorded(LookupError):
    """A result the ledger does not hold, asked for with ``DOCIRL_COMPUTE=none`` (nothing may be
    computed); the message names the records and the commands that compute them."""


def compute_mode() -> str:
    """``$DOCIRL_COMPUTE`` (``COMPUTE_MODES``; unset or empty: ``all``); another value raises
    ``ValueError`` naming the variable and the values expected."""
    mode = os.environ.get(COMPUTE_ENV, "") or "all"
    if mode not in COMPUTE_MODES:
        raise ValueError(f"${COMPUTE_ENV}={mode!r}: expected one of {COMPUTE_MODES} "
                         "(all: compute what the ledger lacks; none: render from the ledger alone)")
    return mode


def may_compute() -> bool:
    """Whether a result the ledger lacks may be computed (``compute_mode() == "all"``)."""
    return compute_mode() == "all"


def require_compute(missing: Iterable[str], budget: str) -> None:
    """Raise ``NotRecorded`` listing ``missing`` (descriptions of results the ledger lacks) when
    nothing may be computed (``may_compute``); no-op when ``missing`` is empty or computing is allowed."""
    missing = list(missing)
    if not missing or may_compute():
        return
    shown = "; ".join(missing[:5]) + (f"; and {len(missing) - 5} more" if len(missing) > 5 else "")
    raise NotRecorded(f"{COMPUTE_ENV}=none: the ledger holds no record of {len(missing)} result(s) this needs "
                      f"({shown}); compute them with `make paper BUDGET={budget}` (COMPUTE=all) or "
                      f"`python -m docirl.campaign --budget {budget}`, or render with the ledger that holds them")


def ledger_root(path: Optional[str] = None) -> Optional[str]:
    """The ledger's root: ``path``, else ``$DOCIRL_LEDGER``, else ``<repo>/ledger``; None when the
    chosen value is empty (the ledger is off: results are computed and not recorded)."""
    chosen = path if path is not None else os.environ.get(LEDGER_ENV, os.path.join(REPO_ROOT, "ledger"))
    return os.path.abspath(chosen) if chosen else None


def _canonical(obj: Any) -> str:
    """``obj`` as canonical JSON text: sorted keys, no spaces, tuples as lists, other objects as
    ``str``; NaN and infinities as Python's ``json`` writes them (``NaN``, ``Infinity``), so a
    summary's NaN reads back as NaN, not as a missing value."""
    return json.dumps(json_normalised(obj), sort_keys=True, separators=(",", ":"))


def key_digest(key: Any) -> str:
    """sha256 (hex) of ``key`` in canonical JSON: the identity of a result."""
    return hashlib.sha256(_canonical(key).encode()).hexdigest()


def body_digest(record: dict) -> str:
    """sha256 (hex) of a record without its own ``sha256`` field: what ``read_record`` checks."""
    return hashlib.sha256(_canonical({k: v for k, v in record.items() if k != "sha256"}).encode()).hexdigest()


def _check_name(what: str, value: str) -> str:
    value = str(value)
    if not value or value in (".", "..") or os.sep in value or (os.altsep and os.altsep in value):
        raise ValueError(f"ledger: {what} {value!r} cannot name a record's folder (empty, '.', '..' or a path)")
    return value


def record_path(root: str, kind: str, budget: str, dataset: str, name: str, seed: int, key: Any) -> str:
    """``<root>/<budget>/<kind>/<dataset>/<name>/seed<k>-<key digest>.json``."""
    if kind not in KINDS:
        raise ValueError(f"ledger: unknown record kind {kind!r}; expected one of {KINDS}")
    parts = [_check_name(w, v) for w, v in (("budget", budget), ("dataset", dataset), ("name", name))]
    return os.path.join(root, parts[0], kind, parts[1], parts[2],
                        f"seed{int(seed)}-{key_digest(key)[:DIGEST_CHARS]}.json")


def machine() -> dict:
    """What ran it: CPU model, family/model and the ISA ATen dispatched to (``docirl.provenance``: one
    model name can cover CPUs of several generations and vector widths), cores, Python and torch
    versions, platform."""
    import torch

    return {"cpu": cpu_model(), "family_model": cpu_family_model(), "isa": cpu_isa(),
            "cores": os.cpu_count(), "python": platform.python_version(),
            "torch": torch.__version__, "platform": platform.platform(terse=True)}


_CODE_COMMIT: Optional[str] = None


def code_commit() -> str:
    """The commit of the code this process runs: ``docirl.provenance.git_commit`` when this module was
    first imported (a campaign runs for hours while HEAD moves on; its records name the code it loaded)."""
    global _CODE_COMMIT
    if _CODE_COMMIT is None:
        from docirl.provenance import git_commit

        _CODE_COMMIT = git_commit()
    return _CODE_COMMIT


def provenance(wall_seconds: Optional[float], **extra: Any) -> dict:
    """A record's ``provenance``: the code's commit (``code_commit``), machine, UTC date and the
    wall-clock seconds of the computation, plus ``extra``."""
    return {"commit": code_commit(), "machine": machine(),
            "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "wall_seconds": None if wall_seconds is None else float(wall_seconds), **extra}


def log_input(path: str, record: Optional[dict]) -> None:
    """Append ``{"path", "sha256"}`` (``sha256`` None: looked for, not there) to ``$DOCIRL_INPUTS_LOG``
    when it is set (one ``write`` of one line in append mode, so worker processes may share the
    file); ``path`` is repository-relative when inside the repository."""
    log = os.environ.get(INPUTS_ENV)
    if not log:
        return
    from docirl.provenance import display_path

    line = json.dumps({"path": display_path(os.path.abspath(path)), "sha256": None if record is None else record["sha256"]}) + "\n"
    fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line.encode())
    finally:
        os.close(fd)


def read_input_log(log: str) -> dict[str, Optional[str]]:
    """``{path: sha256 or None}`` of an inputs log (``log_input``), the last line of each path
    winning (looked for, then computed and written: the written record); a torn last line (a killed
    writer) is ignored."""
    out: dict[str, Optional[str]] = {}
    with open(log) as f:
        for line in f:
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue
            out[entry["path"]] = entry["sha256"]
    return out


def lookup(path: str, kind: Optional[str] = None, key: Any = None) -> Optional[dict]:
    """The verified record at ``path`` (``read_record``), or None when there is none; either way the
    lookup is logged (``log_input``)."""
    record = read_record(path, kind, key) if os.path.exists(path) else None
    log_input(path, record)
    return record


def write_record(path: str, kind: str, key: Any, result: Any, prov: dict) -> dict:
    """Write one record atomically to ``path`` (a unique temporary name, then a rename: a reader, or
    a kill at any moment, never leaves a half-written record); returns it."""
    record = json.loads(_canonical({"schema": SCHEMA, "kind": kind, "key": key, "key_sha256": key_digest(key),
                                    "result": result, "provenance": prov}))
    record["sha256"] = body_digest(record)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(_canonical(record) + "\n")
    log_input(path, record)
    return record


def read_record(path: str, kind: Optional[str] = None, key: Any = None) -> dict:
    """The verified record in ``path``. ``LedgerError`` naming the file and the field when it is not
    valid JSON, lacks a field, has another schema or kind, fails its checksum, or holds another key
    than ``key`` (when given)."""
    try:
        record = read_json(path, "a ledger record (docirl.ledger)")
    except FileFormatError as exc:
        raise LedgerError(str(exc)) from None
    if not isinstance(record, dict):
        raise LedgerError(f"{path}: expected a ledger record (a JSON object), found a {type(record).__name__}")
    missing = [k for k in _FIELDS if k not in record]
    if missing:
        raise LedgerError(f"{path}: missing field(s) {missing}; a ledger record has {list(_FIELDS)}")
    if record["schema"] != SCHEMA:
        raise LedgerError(f"{path}: field 'schema' is {record['schema']!r}; this docirl reads schema {SCHEMA}")
    if record["kind"] not in KINDS or (kind is not None and record["kind"] != kind):
        raise LedgerError(f"{path}: field 'kind' is {record['kind']!r}; expected {kind or KINDS!r}")
    if record["sha256"] != body_digest(record):
        raise LedgerError(f"{path}: field 'sha256' does not match the record's content (edited, truncated or "
                          f"corrupt); restore it from git (git checkout -- {os.path.basename(path)}) or delete it "
                          f"to recompute")
    if record["key_sha256"] != key_digest(record["key"]):
        raise LedgerError(f"{path}: field 'key_sha256' does not match field 'key'")
    if key is not None and record["key_sha256"] != key_digest(key):
        raise LedgerError(f"{path}: field 'key' holds another configuration than the one requested "
                          f"(digest {record['key_sha256'][:DIGEST_CHARS]}, requested {key_digest(key)[:DIGEST_CHARS]})")
    return record


def find(root: Optional[str], kind: str, budget: str, dataset: str, name: str, seed: int, key: Any) -> Optional[dict]:
    """The verified record of ``key`` (None when the ledger is off or holds none): ``record_path``
    then ``lookup``, whose errors propagate (a damaged record is never silently recomputed
    over)."""
    if root is None:
        return None
    return lookup(record_path(root, kind, budget, dataset, name, seed, key), kind, key)


def recorded(root: Optional[str], kind: str, budget: str, dataset: str, name: str, seed: int, key: Any,
             compute: Callable[[], Any], command: str = "") -> tuple[Any, Optional[dict]]:
    """``(result, record)``: the ledger's result for ``key`` when it holds one (``compute`` is not
    called), else ``compute()``, recorded (with its wall-clock) unless the ledger is off (record
    None); with ``DOCIRL_COMPUTE=none`` a missing record raises ``NotRecorded`` instead. ``compute`` returns JSON-able numbers; what it returns is what a later call reads back."""
    import time

    found = find(root, kind, budget, dataset, name, seed, key)
    if found is not None:
        return found["result"], found
    require_compute([f"{kind} {name} of {dataset} seed {seed}"], budget)
    start = time.perf_counter()
    result = compute()
    if root is None:
        return result, None
    path = record_path(root, kind, budget, dataset, name, seed, key)
    record = write_record(path, kind, key, result, provenance(time.perf_counter() - start, command=command))
    return record["result"], record


def iter_records(root: Optional[str], budget: Optional[str] = None, kind: Optional[str] = None) -> Iterator[tuple[str, dict]]:
    """``(path, verified record)`` of every record under ``root`` (of ``budget`` and ``kind`` when
    given), in sorted path order."""
    if root is None or not os.path.isdir(root):
        return
    base = os.path.join(root, budget) if budget else root
    for directory, dirs, files in os.walk(base):
        dirs.sort()
        for name in sorted(files):
            if name.endswith(".json") and not name.startswith("."):
                path = os.path.join(directory, name)
                record = read_record(path)
                if kind is None or record["kind"] == kind:
                    yield path, record


def display(path: str) -> str:
    """``path`` relative to the repository when inside it (``docirl.provenance.display_path``)."""
    from docirl.provenance import display_path

    return display_path(path)


def source_note(record: dict) -> str:
    """'ledger <commit>, <date>, <cpu>': where a number read from ``record`` was computed."""
    p = record.get("provenance", {})
    return f"ledger {p.get('commit', '?')}, {p.get('date', '?')}, {cpu_label(p.get('machine', {}))}"


def provenance_summary(provenances: list) -> str:
    """'commits …; machines …; dates' of a non-empty list of records' provenances."""
    commits = sorted({str(p.get("commit", "?")) for p in provenances})
    cpus = sorted({cpu_label(p.get("machine", {})) for p in provenances})
    days = sorted({str(p.get("date", "?"))[:10] for p in provenances})
    span = days[0] if len(days) == 1 else f"{days[0]} to {days[-1]}"
    return f"commit{'s' if len(commits) > 1 else ''} {', '.join(commits)}; {'; '.join(cpus)}; {span}"


def sources_phrase(provenances: list) -> str:
    """'k of n cells from the ledger (commits …; machines …; dates …), m computed here' for the
    provenances of a table's cells (None: computed in this process)."""
    found = [p for p in provenances if p is not None]
    text = f"{len(found)} of {len(provenances)} cells from the ledger"
    if found:
        text += f" ({provenance_summary(found)})"
    return text + f", {len(provenances) - len(found)} computed here"


def columns(rows: Iterable[dict]) -> dict[str, list]:
    """Rows ``[{column: value}]`` as columns ``{column: [value or None]}`` (a row without a column
    gets None there): the compact form of a metrics table in a record."""
    rows = list(rows)
    names: list[str] = []
    for r in rows:
        names += [k for k in r if k not in names]
    return {n: [r.get(n) for r in rows] for n in names}


def rows(cols: dict[str, list], origin: str = "a ledger record") -> list[dict]:
    """``columns``' inverse: the rows, each without the columns that were None in it."""
    lengths = {len(v) for v in cols.values()}
    if len(lengths) > 1:
        raise LedgerError(f"{origin}: metrics columns have different lengths {sorted(lengths)}")
    n = lengths.pop() if lengths else 0
    return [{k: v[i] for k, v in cols.items() if v[i] is not None} for i in range(n)]


code_commit()  # at import: the code this process loaded
