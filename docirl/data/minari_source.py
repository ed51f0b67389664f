"""Minari datasets (``mujoco/<env>/<medium|expert>-v0``) as D4RL-schema ``Transitions``.

Minari stores episodes: observations hold T+1 rows (the initial and the final state), actions,
rewards, terminations and truncations T rows. An episode becomes T transitions with
``terminals = terminations`` and ``timeouts = truncations``; the last step of every episode closes
it (a timeout if the episode neither terminated nor was truncated). Medium-expert is the union of
the medium and expert datasets, as in D4RL. Nothing is downloaded unless ``download=True``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from docirl.data.d4rl import LEVELS, DatasetFormatError, validate_arrays
from docirl.data.transitions import Transitions
from docirl.envs import get_task


class MinariDatasetNotFound(FileNotFoundError):
    """The Minari dataset is not in the local store and downloading was not requested."""


def minari_root() -> Path:
    """Minari's local store: ``$MINARI_DATASETS_PATH``, else ``~/.minari/datasets``."""
    return Path(os.environ.get("MINARI_DATASETS_PATH") or Path.home() / ".minari" / "datasets")


def minari_ids(task: str, level: str) -> list[str]:
    """Minari ids making up (task, level): one id, or medium and expert for medium-expert."""
    get_task(task)
    if level not in LEVELS:
        raise KeyError(f"unknown dataset level {level!r}; expected one of {list(LEVELS)}")
    parts = ["medium", "expert"] if level == "medium-expert" else [level]
    return [f"mujoco/{task}/{part}-v0" for part in parts]


def minari_data_path(dataset_id: str) -> Path:
    """Where Minari keeps ``dataset_id`` locally (``<root>/<id>/data``)."""
    return minari_root() / dataset_id / "data"


def minari_available(task: str, level: str) -> bool:
    """Whether every Minari dataset making up (task, level) is in the local store."""
    return all(minari_data_path(i).is_dir() for i in minari_ids(task, level))


def episodes_to_transitions(episodes: Iterable[Any], task: str, origin: str) -> Transitions:
    """Flatten Minari episodes (objects with observations [T+1], actions, rewards, terminations,
    truncations [T]) into validated ``Transitions``; ``origin`` names the dataset in errors."""
    parts: dict[str, list[np.ndarray]] = {k: [] for k in
                                         ("observations", "actions", "next_observations", "rewards",
                                          "terminals", "timeouts")}
    n_episodes = 0
    for ep in episodes:
        obs = np.asarray(ep.observations)
        steps = len(ep.rewards)
        if not isinstance(ep.observations, np.ndarray) or obs.ndim != 2:
            raise DatasetFormatError(f"{origin}: episode {ep.id}: observations must be a 2-D array")
        if len(obs) != steps + 1:
            raise DatasetFormatError(
                f"{origin}: episode {ep.id}: observations has {len(obs)} rows, expected "
                f"{steps + 1} (one more than its {steps} rewards)"
            )
        if steps == 0:
            continue
        terminals = np.asarray(ep.terminations, dtype=bool).reshape(-1)
        timeouts = np.asarray(ep.truncations, dtype=bool).reshape(-1).copy()
        if len(terminals) == steps and len(timeouts) == steps and not (terminals[-1] or timeouts[-1]):
            timeouts[-1] = True  # the last step of every episode closes it
        parts["observations"].append(obs[:-1])
        parts["next_observations"].append(obs[1:])
        parts["actions"].append(np.asarray(ep.actions))
        parts["rewards"].append(np.asarray(ep.rewards).reshape(-1))
        parts["terminals"].append(terminals)
        parts["timeouts"].append(timeouts)
        n_episodes += 1
    if n_episodes == 0:
        raise DatasetFormatError(f"{origin}: holds no transitions")
    arrays = {k: np.concatenate(v) for k, v in parts.items()}
    out, notes = validate_arrays(arrays, task, origin)
    return Transitions(**out, meta={"task": get_task(task).name, "n_episodes": n_episodes, **notes})


def load_minari(task: str, level: str, download: bool = False) -> Transitions:
    """The Minari dataset(s) for (task, level) as ``Transitions``.

    Raises ``MinariDatasetNotFound`` when a part is not stored locally and ``download`` is False
    (the registry catches it), ``ImportError`` when the ``minari`` package is missing.
    """
    ids = minari_ids(task, level)
    if not download:
        absent = [i for i in ids if not minari_data_path(i).is_dir()]
        if absent:
            raise MinariDatasetNotFound(
                f"Minari dataset(s) {absent} not in the local store {minari_root()} "
                f"(set MINARI_DATASETS_PATH, or pass download=True)"
            )
    try:
        import minari
    except ImportError as e:  # pragma: no cover - minari is a dependency here
        raise ImportError("reading Minari datasets needs the 'minari' package (pip install minari)") from e
    parts = []
    for dataset_id in ids:
        try:
            dataset = minari.load_dataset(dataset_id, download=download)
            episodes = list(dataset.iterate_episodes())
        except Exception as exc:  # minari raises bare AssertionErrors, KeyErrors, OSErrors on a broken store
            first = (str(exc).splitlines() or [""])[0]
            raise DatasetFormatError(f"Minari store {minari_data_path(dataset_id)}: cannot be read "
                                     f"({type(exc).__name__}: {first or 'no message'})") from exc
        part = episodes_to_transitions(episodes, task, f"Minari {dataset_id}")
        part.meta.update(dataset_id=dataset_id, path=str(minari_data_path(dataset_id)))
        parts.append(part)
    data = parts[0] if len(parts) == 1 else Transitions.concatenate(parts)
    data.meta.update(
        dataset_ids=ids,
        path=" + ".join(p.meta["path"] for p in parts),
        n_episodes=sum(p.meta["n_episodes"] for p in parts),
    )
    data.meta.pop("dataset_id", None)
    return data
