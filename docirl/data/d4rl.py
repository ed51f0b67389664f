"""D4RL's hdf5 schema: validation, reading real D4RL files, and an atomic writer.

A D4RL MuJoCo file (``{env}_{medium|expert|medium_expert}-v2.hdf5`` in ``$D4RL_DATASET_DIR`` or
``~/.d4rl/datasets``) holds the flat arrays observations, actions, next_observations, rewards,
terminals and timeouts (plus infos/* and metadata/*, which docirl does not need). The same schema is
used for docirl's own stand-in cache; docirl's metadata goes into the root attribute
``docirl_meta`` (a JSON string), and a sha256 of the arrays into ``docirl_sha256``: ``read_hdf5``
verifies it, so a corrupted file is detected (D4RL's and Minari's files carry none; only their
schema is checked).

Ant: D4RL files hold 111 observation dims and Minari's 105; both begin with the 27 dims
qpos[2:] + qvel of docirl's layout (``docirl.envs``), so only those are kept and ``meta`` says so.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any, Mapping

import h5py
import numpy as np

from docirl.data.transitions import ARRAY_KEYS, Transitions
from docirl.envs import get_task
from docirl.utils import file_sha256

LEVELS = ("medium", "expert", "medium-expert")
META_ATTR = "docirl_meta"
CHECKSUM_ATTR = "docirl_sha256"
_FLOAT_KEYS = ("observations", "actions", "next_observations", "rewards")
_FLAG_KEYS = ("terminals", "timeouts")


class DatasetFormatError(ValueError):
    """A dataset file or array set does not follow the D4RL schema (the message names the file)."""


class DatasetChecksumError(DatasetFormatError):
    """A file's arrays differ from the checksum stored when it was written: the file is corrupt."""


def arrays_checksum(arrays: Mapping[str, np.ndarray]) -> str:
    """sha256 (hex) over the D4RL arrays: each key's name, dtype, shape and bytes, in schema order."""
    h = hashlib.sha256()
    for key in ARRAY_KEYS:
        a = np.ascontiguousarray(arrays[key])
        h.update(f"{key}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def has_checksum(path: str | os.PathLike) -> bool:
    """Whether the hdf5 file at ``path`` carries docirl's checksum attribute and its whole-file
    checksum (``file_checksum_path``)."""
    with h5py.File(path, "r") as f:
        return CHECKSUM_ATTR in f.attrs and Path(file_checksum_path(path)).is_file()


FILE_CHECKSUM_SUFFIX = ".sha256"
"""Beside every file ``write_hdf5`` writes: the sha256 of the whole file (arrays, attributes and
``docirl_meta`` alike), checked before the file is opened."""


def file_checksum_path(path: str | os.PathLike) -> str:
    return f"{path}{FILE_CHECKSUM_SUFFIX}"


def verify_file(path: str | os.PathLike) -> None:
    """``DatasetChecksumError`` naming ``path`` when it has a whole-file checksum that its bytes do
    not match (checked before h5py parses anything: a corrupt file can hang or crash the parser)."""
    side = Path(file_checksum_path(path))
    if not side.is_file():
        return
    expected = side.read_text().strip()
    if file_sha256(path) != expected:
        raise DatasetChecksumError(f"{path}: its bytes do not match the sha256 in {side.name} written with it; the "
                                   f"file is corrupt")


def d4rl_dataset_dir() -> Path:
    """Where D4RL files are looked for: ``$D4RL_DATASET_DIR``, else ``~/.d4rl/datasets``."""
    return Path(os.environ.get("D4RL_DATASET_DIR") or Path.home() / ".d4rl" / "datasets")


def d4rl_filename(task: str, level: str) -> str:
    """D4RL's file name, e.g. ``hopper_medium_expert-v2.hdf5`` for (hopper, medium-expert)."""
    get_task(task)
    if level not in LEVELS:
        raise KeyError(f"unknown dataset level {level!r}; expected one of {list(LEVELS)}")
    return f"{task}_{level.replace('-', '_')}-v2.hdf5"


def find_d4rl_file(task: str, level: str) -> Path | None:
    """The path of the D4RL file for (task, level) if it exists, else ``None``."""
    path = d4rl_dataset_dir() / d4rl_filename(task, level)
    return path if path.is_file() else None


def validate_arrays(
    arrays: Mapping[str, np.ndarray], task: str, origin: str,
    file_widths: Mapping[str, int] | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Check D4RL-schema arrays for task ``task`` and bring them to docirl's layout.

    Returns (arrays as float32 / bool with rewards, terminals and timeouts flat, notes for
    ``meta``). ``origin`` names the file (or dataset id) in every error. ``file_widths`` maps
    observations / next_observations to their width in the file when the caller already dropped
    columns while reading.
    Raises ``DatasetFormatError`` for a missing key, unequal lengths, a wrong observation or action
    width, an empty dataset or a non-finite value.
    """
    spec = get_task(task)
    missing = [k for k in ARRAY_KEYS if k not in arrays]
    if missing:
        raise DatasetFormatError(
            f"{origin}: missing key(s) {missing}; a D4RL-schema dataset needs {list(ARRAY_KEYS)}"
        )
    out = {k: np.asarray(arrays[k]) for k in ARRAY_KEYS}
    for key, values in out.items():
        if values.dtype.kind not in "biuf":
            raise DatasetFormatError(
                f"{origin}: {key!r} holds values of dtype {values.dtype}; expected numbers (float for "
                f"{list(_FLOAT_KEYS)}, bool or 0/1 for {list(_FLAG_KEYS)})"
            )
    for key in ("rewards", *_FLAG_KEYS):  # D4RL stores [N]; some writers store [N, 1]
        if out[key].ndim == 2 and out[key].shape[1] == 1:
            out[key] = out[key][:, 0]
        if out[key].ndim != 1:
            raise DatasetFormatError(f"{origin}: {key!r} must be 1-D [N], got shape {out[key].shape}")
    for key in ("observations", "next_observations", "actions"):
        if out[key].ndim != 2:
            raise DatasetFormatError(f"{origin}: {key!r} must be 2-D [N, dim], got shape {out[key].shape}")
    lengths = {k: len(v) for k, v in out.items()}
    if len(set(lengths.values())) != 1:
        raise DatasetFormatError(f"{origin}: arrays of unequal length {lengths}")
    if lengths["observations"] == 0:
        raise DatasetFormatError(f"{origin}: holds no transitions")

    notes: dict[str, Any] = {}
    widths = {k: out[k].shape[1] for k in ("observations", "next_observations")}
    widths.update(file_widths or {})
    for key, w in widths.items():
        if w not in spec.accepted_obs_dims:
            raise DatasetFormatError(
                f"{origin}: {key!r} has width {w}, not an accepted observation width for task "
                f"{task!r}; expected one of {list(spec.accepted_obs_dims)}"
            )
        out[key] = out[key][:, : spec.obs_dim]
    if widths["observations"] != widths["next_observations"]:
        raise DatasetFormatError(
            f"{origin}: observations (width {widths['observations']}) and next_observations "
            f"(width {widths['next_observations']}) differ in width"
        )
    width = widths["observations"]
    if width != spec.obs_dim:
        notes["obs_layout"] = (
            f"kept the first {spec.obs_dim} of {width} observation dims (qpos[2:] + qvel); "
            f"contact forces dropped"
        )
        notes["file_obs_dim"] = int(width)
    if out["actions"].shape[1] != spec.act_dim:
        raise DatasetFormatError(
            f"{origin}: 'actions' has width {out['actions'].shape[1]}, task {task!r} expects {spec.act_dim}"
        )
    for key in _FLOAT_KEYS:
        values = out[key].astype(np.float32, copy=False)
        finite = np.isfinite(values)
        if not finite.all():
            bad_rows = np.flatnonzero(~finite.reshape(len(values), -1).all(axis=1))
            raise DatasetFormatError(
                f"{origin}: {key!r} holds {int((~finite).sum())} NaN/inf value(s), first at row "
                f"{int(bad_rows[0])}"
            )
        out[key] = values
    for key in _FLAG_KEYS:
        values = out[key]
        if values.dtype.kind != "b":
            bad = ~np.isin(values, (0, 1))  # NaN, 0.5, 7: not a flag
            if bad.any():
                row = int(np.flatnonzero(bad)[0])
                raise DatasetFormatError(
                    f"{origin}: {key!r} holds {int(bad.sum())} value(s) other than 0 and 1, first "
                    f"{values[row]!r} at row {row}; expected bool or 0/1"
                )
        out[key] = values.astype(bool, copy=False)
    return out, notes


def read_hdf5(path: str | os.PathLike, task: str) -> Transitions:
    """Read a D4RL-schema hdf5 file for ``task`` as ``Transitions``.

    ``meta`` holds ``path``, ``task``, any layout notes, and the file's ``docirl_meta`` attribute
    (under ``stored``) when present. A file with a ``docirl_sha256`` attribute whose arrays do not
    match it raises ``DatasetChecksumError``. Errors name the file (and key).
    """
    path = Path(path)
    spec = get_task(task)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such dataset file")
    verify_file(path)
    try:
        return _read_hdf5(path, spec, task)
    except DatasetFormatError:
        raise
    except (OSError, KeyError, RuntimeError, ValueError, TypeError, AttributeError) as e:  # h5py on a damaged file
        first = (str(e).splitlines() or [""])[0]
        raise DatasetFormatError(f"{path}: cannot read the file ({type(e).__name__}: {first}); it is truncated, "
                                 f"corrupt, or holds links that lead nowhere") from e


def _check_declared_sizes(f: Any, path: Path) -> None:
    """Before any array is read: every array declares as many rows as ``observations``, and an
    uncompressed one stores as many bytes as it declares (a file declaring 500M rows in 3 KB is
    refused, not allocated)."""
    rows = {}
    for key in ARRAY_KEYS:
        ds = f[key]
        if not isinstance(ds, h5py.Dataset):
            raise DatasetFormatError(
                f"{path}: {key!r} is an hdf5 {type(ds).__name__}, expected an array dataset (D4RL "
                f"schema: datasets {list(ARRAY_KEYS)} at the file's root)"
            )
        rows[key] = ds.shape[0] if ds.ndim else 0
        declared = int(ds.size) * ds.dtype.itemsize
        if ds.compression is None and ds.id.get_storage_size() < declared:
            raise DatasetFormatError(
                f"{path}: {key!r} declares shape {ds.shape} ({declared} bytes) but stores only "
                f"{ds.id.get_storage_size()} bytes; the file is truncated or corrupt"
            )
    if len(set(rows.values())) != 1:
        raise DatasetFormatError(f"{path}: arrays of unequal length {rows}")


def _read_hdf5(path: Path, spec: Any, task: str) -> Transitions:
    """``read_hdf5`` after the whole-file checksum: h5py's errors propagate to it."""
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise DatasetFormatError(f"{path}: not a readable hdf5 file ({e})") from e
    with f:
        missing = [k for k in ARRAY_KEYS if k not in f]
        if missing:
            raise DatasetFormatError(
                f"{path}: missing key(s) {missing}; a D4RL-schema file needs {list(ARRAY_KEYS)}"
            )
        _check_declared_sizes(f, path)
        checksum = f.attrs.get(CHECKSUM_ATTR)
        arrays, file_widths = {}, {}
        for key in ARRAY_KEYS:
            ds = f[key]
            wide = key in ("observations", "next_observations") and ds.ndim == 2 and checksum is None
            try:
                if wide and ds.shape[1] in spec.accepted_obs_dims and ds.shape[1] > spec.obs_dim:
                    file_widths[key] = ds.shape[1]  # read only the kept columns (Ant: 27 of 111)
                    arrays[key] = ds[:, : spec.obs_dim]
                else:
                    arrays[key] = ds[()]
            except (OSError, ValueError, TypeError) as e:
                raise DatasetFormatError(f"{path}: cannot read {key!r} ({e}); the file is truncated or "
                                         f"corrupt") from e
        try:
            stored = json.loads(f.attrs[META_ATTR]) if META_ATTR in f.attrs else None
        except (json.JSONDecodeError, TypeError) as e:
            raise DatasetFormatError(f"{path}: attribute {META_ATTR!r} is not valid JSON ({e})") from e
    if checksum is not None and arrays_checksum(arrays) != checksum:
        raise DatasetChecksumError(
            f"{path}: its arrays do not match the sha256 stored when it was written ({CHECKSUM_ATTR}); "
            f"the file is corrupt"
        )
    out, notes = validate_arrays(arrays, task, str(path), file_widths=file_widths)
    meta: dict[str, Any] = {"path": str(path), "task": spec.name, **notes}
    if stored is not None:
        meta["stored"] = stored
    return Transitions(**out, meta=meta)


def write_hdf5(path: str | os.PathLike, data: Transitions, stored_meta: Mapping[str, Any] | None = None) -> Path:
    """Write ``data`` in D4RL's schema to ``path`` atomically (a ``*.tmp`` name, then rename).

    ``stored_meta`` (JSON-serialisable) goes into the root attribute ``docirl_meta``, the arrays'
    sha256 into ``docirl_sha256``, the whole file's sha256 into ``<path>.sha256`` (``verify_file``).
    If writing fails, the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        arrays = {key: np.asarray(getattr(data, key)) for key in ARRAY_KEYS}
        with h5py.File(tmp, "w") as f:
            for key in ARRAY_KEYS:
                f.create_dataset(key, data=arrays[key])
            f.attrs[CHECKSUM_ATTR] = arrays_checksum(arrays)
            if stored_meta is not None:
                f.attrs[META_ATTR] = json.dumps(stored_meta, sort_keys=True, default=str)
        side = Path(file_checksum_path(path))
        side_tmp = side.with_name(f"{side.name}.{os.getpid()}.tmp")
        side_tmp.write_text(file_sha256(tmp) + "\n")
        os.replace(side_tmp, side)  # first: an old file read with the new checksum fails, never the reverse
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
