"""Small helpers for files: atomic writes, state-only loading, JSON reading, a run-directory lock.

Every reader here names the file (and key) and what was expected when the file is missing a key,
truncated, corrupt, or holds something other than state. ``load_torch_state`` never runs code from
a file: it unpickles tensors, numbers, strings, lists, tuples and dicts only
(``torch.load(weights_only=True)``), so a planted ``checkpoint.pt`` cannot execute anything.
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import re
import socket
import tempfile
from typing import Any, Iterable, Iterator, Mapping

import torch


class FileFormatError(ValueError):
    """A file is truncated, corrupt, unsafe to load, or lacks what was expected (the message names it)."""


def _read_umask() -> int:
    """The process's umask (``os.umask`` can only be read by setting it, so it is set back at once)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _read_umask()
"""The umask at import, the mode mask of every file ``atomic_path`` writes."""


@contextlib.contextmanager
def atomic_path(path: str, suffix: str = ".tmp") -> Iterator[str]:
    """A unique temporary file name in ``path``'s directory to write to; when the block succeeds it
    is renamed to ``path`` (``os.replace``), when it fails it is removed. Two writers of the same
    ``path`` never share a temporary file, and a reader never sees a half-written ``path``. The file
    gets the mode ``open`` would give it (0o666 less the umask), not ``mkstemp``'s private 0o600, so
    a results directory shared on a cluster stays readable by the group as its umask says."""
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=suffix, dir=directory)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)
    finally:
        os.close(fd)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


CHECKSUM_SUFFIX = ".sha256"
"""``<file>.sha256`` beside a file written with a checksum: the sha256 of its bytes, one per line
(during a write, the old file's and the new one's, so a kill between the two renames leaves a
readable pair)."""


def checksum_path(path: str) -> str:
    return f"{path}{CHECKSUM_SUFFIX}"


def file_sha256(path: "str | os.PathLike") -> str:
    """sha256 (hex) of the bytes of ``path``, read in 1 MiB blocks."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _write_digests(path: str, digests: list[str]) -> None:
    with atomic_path(checksum_path(path)) as tmp, open(tmp, "w") as f:
        f.write("".join(d + "\n" for d in digests))


@contextlib.contextmanager
def checked_atomic_path(path: str, suffix: str = ".tmp") -> Iterator[str]:
    """``atomic_path`` that also records the new file's sha256 in ``<path>.sha256``: first the old
    file's digest and the new one's, then the rename, then the new one's alone (``verify_checksum``
    accepts either, so a kill at any moment leaves a file that verifies)."""
    with atomic_path(path, suffix) as tmp:
        yield tmp
        new = file_sha256(tmp)
        old = [file_sha256(path)] if os.path.exists(path) else []
        _write_digests(path, old + [new])
    _write_digests(path, [new])


def verify_checksum(path: str, expected: str) -> None:
    """``FileFormatError`` naming ``path`` when ``<path>.sha256`` exists and none of its digests is the
    file's (a flipped bit, an edit, a truncation); nothing for a file written without one."""
    side = checksum_path(path)
    if not os.path.isfile(side):
        return
    with open(side) as f:
        accepted = {line.strip() for line in f if line.strip()}
    if file_sha256(path) not in accepted:
        raise FileFormatError(f"{path}: its bytes do not match the sha256 written with it ({os.path.basename(side)}): "
                              f"corrupt or edited; expected {expected}; delete it (and {os.path.basename(side)}) to "
                              f"recompute")


def atomic_torch_save(obj: Any, path: str) -> None:
    """``torch.save`` to a unique temporary name, then rename: a reader never sees a half file; its
    sha256 goes to ``<path>.sha256`` (``checked_atomic_path``), verified by ``load_torch_state``."""
    try:
        with checked_atomic_path(path) as tmp:
            torch.save(obj, tmp)
    except (RuntimeError, OSError) as exc:  # e.g. torch's "[enforce fail at inline_container.cc]" on a full disk
        first = (str(exc).splitlines() or [""])[0]
        raise OSError(f"{path}: could not be written ({type(exc).__name__}: {first}); is the disk full, or a "
                      f"file-size limit (ulimit -f) reached? The previous file, if any, is unchanged") from exc


def atomic_write_json(obj: Any, path: str, checksum: bool = False) -> None:
    """Write JSON atomically (unique temporary name in the same directory, then rename); with
    ``checksum``, its sha256 too (``checked_atomic_path``), which ``read_json`` verifies."""
    with (checked_atomic_path(path) if checksum else atomic_path(path)) as tmp:
        with open(tmp, "w") as f:
            json.dump(obj, f, indent=2, sort_keys=True, default=str)
            f.write("\n")


def json_normalised(obj: Any) -> Any:
    """``obj`` as it reads back from JSON (keys sorted, tuples as lists, other objects as ``str``): the
    form in which configs are compared with the ones saved beside a result."""
    return json.loads(json.dumps(obj, sort_keys=True, default=str))


def mean_pm_std(values: Iterable[float], digits: int = 3, ddof: int = 0) -> str:
    """'mean±std' of ``values`` (std with ``ddof``), or 'value (1 seed)' for a single one."""
    import numpy as np

    v = np.asarray(list(values), dtype=float)
    if len(v) == 1:
        return f"{v[0]:.{digits}f} (1 seed)"
    return f"{v.mean():.{digits}f}±{v.std(ddof=ddof):.{digits}f}"


def heading_anchor(heading: str) -> str:
    """GitHub's anchor of a Markdown heading: lower case, punctuation other than '-' dropped, each
    whitespace character as '-'."""
    return re.sub(r"\s", "-", re.sub(r"[^\w\s-]", "", heading.strip().lower()))


def require_keys(obj: Any, keys: Iterable[str], origin: str, expected: str) -> None:
    """Raise ``FileFormatError`` naming ``origin`` unless ``obj`` is a mapping holding ``keys``."""
    keys = list(keys)
    if not isinstance(obj, Mapping):
        raise FileFormatError(f"{origin}: expected {expected} (a mapping with keys {keys}), "
                              f"found a {type(obj).__name__}")
    missing = [k for k in keys if k not in obj]
    if missing:
        raise FileFormatError(f"{origin}: missing key(s) {missing}; expected {expected} with keys {keys}")


def load_torch_state(path: str, expected: str, keys: Iterable[str] = (),
                     map_location: Any = "cpu") -> Any:
    """``torch.load(path, weights_only=True)``: state only (tensors, numbers, strings, lists, dicts).

    ``expected`` says what the file should hold (for the error message); ``keys`` are top-level
    keys it must have. A file whose ``<path>.sha256`` it does not match, a truncated or corrupt file, a file holding other Python objects (which may
    run code when unpickled: never loaded) or a missing key raise ``FileFormatError`` naming
    ``path``; a missing file raises ``FileNotFoundError``.
    """
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: no such file; expected {expected}")
    verify_checksum(path, expected)
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:
        detail = str(e)
        if "GLOBAL" in detail or "Unsupported global" in detail:  # an object other than state
            raise FileFormatError(
                f"{path}: refused to load: it holds Python objects other than tensors, numbers, strings, "
                f"lists and dicts, and unpickling them could run code; expected {expected}. docirl writes "
                f"state only: delete the file, or replace it with one docirl wrote") from None
        reason = next((line for line in detail.splitlines() if "Unsupported" in line), detail.splitlines()[0])
        raise FileFormatError(f"{path}: not a readable torch file (truncated or corrupt: {reason.strip()}); "
                              f"expected {expected}; delete it to recompute") from None
    except Exception as e:  # torch: RuntimeError (zip), EOFError (empty), KeyError / ValueError (junk)
        first = (str(e).splitlines() or [""])[0]
        raise FileFormatError(f"{path}: not a readable torch file (truncated or corrupt: "
                              f"{type(e).__name__}: {first}); expected {expected}; delete it to "
                              f"recompute") from None
    if keys:
        require_keys(state, keys, path, expected)
    return state


def read_json(path: str, expected: str, keys: Iterable[str] = ()) -> Any:
    """The JSON in ``path``; a truncated / invalid file, one whose ``<path>.sha256`` it does not match
    (``verify_checksum``), or a missing key raises ``FileFormatError`` naming the file, the position
    and what was expected."""
    if os.path.exists(path):
        verify_checksum(path, expected)
    try:
        with open(path) as f:
            obj = json.load(f)
    except json.JSONDecodeError as e:
        raise FileFormatError(f"{path}: not valid JSON ({e.msg} at line {e.lineno}, column {e.colno}; "
                              f"truncated?); expected {expected}") from None
    except UnicodeDecodeError as e:
        raise FileFormatError(f"{path}: not a text file ({e.reason}); expected {expected}") from None
    if keys:
        require_keys(obj, keys, path, expected)
    return obj


# ------------------------------------------------------------------------------ run-directory lock
class AlreadyRunningError(RuntimeError):
    """Another live process holds the lock of a run directory."""


def lock_path(directory: str) -> str:
    """``<directory>.lock``: beside the directory, so moving the directory aside keeps the lock."""
    return os.path.normpath(directory) + ".lock"


@contextlib.contextmanager
def directory_lock(directory: str, what: str = "run", wait: bool = False) -> Iterator[str]:
    """Hold ``<directory>.lock`` while the block runs: an exclusive ``fcntl.flock`` on the open file,
    which also holds ``<host> <pid>`` of the holder.

    A second process (or a second acquisition in this one) on the same directory gets
    ``AlreadyRunningError`` naming the directory and the holder's pid; with ``wait`` a second process
    blocks until the holder is done instead (a second acquisition in one process would then wait
    forever: only ``wait`` where the holder is another process's job, as a shared model's fit). The kernel drops the lock when
    its process dies, so a lock file left by a kill is simply taken. Taking the lock is atomic: the
    file is locked first and checked to still be the one at ``<directory>.lock`` afterwards (a holder
    releasing meanwhile unlinks it), so two processes never hold one directory's lock at once. The
    lock file is deleted when the block ends, also on an exception.
    """
    import fcntl

    path = lock_path(directory)
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    me = f"{socket.gethostname()} {os.getpid()}"
    for _ in range(10):
        fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 256, 0).decode(errors="replace").split()
            os.close(fd)
            host, pid = holder if len(holder) == 2 else ("?", "?")
            raise AlreadyRunningError(
                f"{directory}: already running ({what} locked by process {pid} on {host}: {path}); "
                f"wait for it to finish") from None
        try:
            current = os.stat(path).st_ino
        except FileNotFoundError:
            current = None
        if current != os.fstat(fd).st_ino:  # released (unlinked) between our open and our lock: retry
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        os.pwrite(fd, (me + "\n").encode(), 0)
        break
    else:
        raise AlreadyRunningError(f"{directory}: could not take the lock {path} (it keeps being replaced)")
    try:
        yield path
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)  # while still holding it: a process that opened this file retries
        os.close(fd)
