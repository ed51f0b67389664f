"""The paper's 12 datasets by name, from the best source available.

``load_dataset(name, sizes)`` resolves, in order: (1) the real D4RL hdf5 file (``$D4RL_DATASET_DIR`` or
``~/.d4rl/datasets``); (2) the Minari dataset(s) in the local store (``$MINARI_DATASETS_PATH`` or
``~/.minari/datasets``; fetched only with ``download=True``); (3) docirl's built-in stand-in, rolled
out in Gymnasium v5 and sized by a ``DataSizes``. ``source=`` forces one of them. ``meta["source"]`` and
``meta["description"]`` say what was used, so every report can name its data.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Optional

from docirl.dataset_names import ALL_DATASETS
from docirl.data.d4rl import DatasetFormatError, d4rl_dataset_dir, d4rl_filename, find_d4rl_file, read_hdf5
from docirl.data.generate import generate_standin, standin_demonstrations
from docirl.data.minari_source import load_minari, minari_available, minari_ids
from docirl.data.stats import policy_infos
from docirl.data.transitions import Transitions
from docirl.envs import TASKS, get_task

DATASETS: tuple[str, ...] = ALL_DATASETS
"""The paper's datasets (Table IV): ``{ant,halfcheetah,hopper,walker2d}-{medium,expert,medium-expert}-v2``."""
SOURCES = ("auto", "d4rl", "minari", "standin")


@dataclass(frozen=True)
class DataSizes:
    """How much data an experiment uses: a budget's data part (``docirl.paper.data.data_sizes``)."""

    standin_transitions: int
    """Transitions of a built-in medium or expert stand-in dataset (medium-expert holds twice as many)."""
    expert_trajectories: int
    """Expert demonstrations given to IRL (the paper's baselines: 50)."""
    expert_steps: int
    """Steps kept from the start of each demonstration (the baselines: 200)."""
    heldout_fraction: float
    """Share of trajectories held out (``train_heldout_split``)."""
    label: str
    """The name recorded in a stand-in's ``meta["budget"]`` and description (the budget's name)."""


_NAME = re.compile(r"^([a-z0-9]+)-(medium-expert|medium|expert)-v2$")


def parse_dataset_name(name: str) -> tuple[str, str]:
    """(task, level) of a dataset name such as ``hopper-medium-expert-v2``; a clear error lists
    the valid names."""
    match = _NAME.match(name) if isinstance(name, str) else None
    if match is None or name not in DATASETS:
        raise KeyError(f"unknown dataset {name!r}; expected one of {list(DATASETS)}")
    return match.group(1), match.group(2)


def resolve_source(name: str, source: str = "auto", download: bool = False) -> str:
    """The source ``load_dataset(name, source=source)`` reads: ``d4rl``, ``minari`` or ``standin``."""
    task, level = parse_dataset_name(name)
    if source not in SOURCES:
        raise ValueError(f"unknown source {source!r}; expected one of {list(SOURCES)}")
    if source != "auto":
        return source
    if find_d4rl_file(task, level) is not None:
        return "d4rl"
    if download or minari_available(task, level):
        return "minari"
    return "standin"


def load_dataset(
    name: str, sizes: Optional[DataSizes] = None, source: str = "auto", seed: int = 0, download: bool = False
) -> Transitions:
    """Dataset ``name`` (one of ``DATASETS``) as ``Transitions`` from the resolved source.

    ``sizes`` sizes the stand-in only (``standin_transitions`` rows for medium / expert, twice that
    for medium-expert; required when the stand-in is read); ``seed`` seeds the stand-in's rollouts. Real D4RL and Minari data are
    returned whole. ``meta`` has ``source``, ``name``, ``path``, ``task``, ``level``, ``budget``
    (stand-in only) and a human-readable ``description``.
    """
    task, level = parse_dataset_name(name)
    chosen = resolve_source(name, source, download)
    if chosen == "d4rl":
        path = find_d4rl_file(task, level)
        if path is None:
            raise FileNotFoundError(
                f"D4RL file for {name} not found: expected {d4rl_dataset_dir() / d4rl_filename(task, level)} "
                f"(set D4RL_DATASET_DIR to the folder holding it)"
            )
        data = read_hdf5(path, task)
        desc = (f"D4RL {name} ({len(data)} transitions) from {path}; recorded with mujoco-py "
                f"(MuJoCo 2.x), whose physics differ slightly from Gymnasium v5")
    elif chosen == "minari":
        try:
            data = load_minari(task, level, download=download)
            desc = (f"Minari {' + '.join(minari_ids(task, level))} ({len(data)} transitions), "
                    f"generated in Gymnasium v5, standing for D4RL {name}")
        except DatasetFormatError as exc:
            if source != "auto":
                raise
            import warnings

            warnings.warn(f"{exc}; using docirl's stand-in for {name} instead (pass source='minari' to "
                          f"get the error)", stacklevel=2)
            chosen = "standin"
    if chosen == "standin":
        n = _sizes(sizes, "load_dataset", name).standin_transitions * (2 if level == "medium-expert" else 1)
        data = generate_standin(task, level, n, seed)
        data.meta["budget"] = sizes.label
        desc = _standin_description(name, data)
    data.meta.update(source=chosen, name=name, task=task, level=level, description=desc,
                     n_transitions=len(data), n_episodes=len(data.episode_slices()))
    if "obs_layout" in data.meta:
        data.meta["description"] += f"; {data.meta['obs_layout']}"
    return data


def _sizes(sizes: Any, where: str, name: str) -> DataSizes:
    if not isinstance(sizes, DataSizes):
        raise TypeError(f"{where}({name!r}): sizes must be a docirl.data.registry.DataSizes (a budget's: "
                        f"docirl.paper.data.data_sizes(budget)); got {sizes!r}")
    return sizes


def _standin_description(name: str, data: Transitions) -> str:
    infos = policy_infos(data.meta) or {data.meta.get("level"): {}}
    provisional = any(i.get("provisional") for i in infos.values())
    return (f"built-in stand-in for {name}: {len(data)} transitions rolled out in "
            f"{get_task(data.meta['task']).gym_id} by docirl's {data.meta['level']} behaviour "
            f"polic{'ies' if len(infos) > 1 else 'y'}{' (provisional)' if provisional else ''}, "
            f"seed {data.meta['seed']}, budget {data.meta['budget']}; not D4RL data")


def first_steps(data: Transitions, n_trajectories: int, max_steps: int, origin: str = "dataset") -> Transitions:
    """The first ``max_steps`` steps of each of the first ``n_trajectories`` trajectories of
    ``data``; each kept piece ends with a terminal or a timeout."""
    slices = data.episode_slices()
    if len(slices) < n_trajectories:
        raise ValueError(f"{origin}: asked for {n_trajectories} trajectories, it holds {len(slices)}")
    parts = [data.subset(list(range(s.start, min(s.stop, s.start + max_steps))))
             for s in slices[:n_trajectories]]
    return Transitions.concatenate(parts)  # closes every cut trajectory with a timeout


def _expert_name(name_or_task: str) -> str:
    if name_or_task.lower() in TASKS:
        return f"{name_or_task.lower()}-expert-v2"
    task, _ = parse_dataset_name(name_or_task)
    return f"{task}-expert-v2"


def expert_demonstrations(
    name_or_task: str,
    sizes: Optional[DataSizes] = None,
    n_trajectories: int | None = None,
    max_steps: int | None = None,
    seed: int = 0,
    source: str = "auto",
    download: bool = False,
) -> Transitions:
    """Expert demonstrations for IRL: ``n_trajectories`` trajectories (default ``sizes``'
    ``expert_trajectories``), each cut to its first ``max_steps`` steps (default
    ``expert_steps``), from the expert dataset of the same task. ``sizes`` may be left out when both
    counts are given and the expert data is not the stand-in's, or the stand-in's demonstrations
    (which roll out only what is asked for).

    ``name_or_task`` is a task (``hopper``) or any dataset name of the task. From D4RL or Minari
    data these are the first trajectories of the expert dataset; the stand-in rolls out that many
    fresh expert episodes capped at ``max_steps`` (the same distribution, without generating whole
    1000-step episodes). One ``Transitions``; ``episode_slices()`` gives the trajectories.
    """
    if n_trajectories is None or max_steps is None:
        _sizes(sizes, "expert_demonstrations", name_or_task)
    n_traj = sizes.expert_trajectories if n_trajectories is None else int(n_trajectories)
    steps = sizes.expert_steps if max_steps is None else int(max_steps)
    if n_traj < 1 or steps < 1:
        raise ValueError(f"expert_demonstrations: n_trajectories and max_steps must be >= 1, got {n_traj}, {steps}")
    name = _expert_name(name_or_task)
    task, _ = parse_dataset_name(name)
    chosen = resolve_source(name, source, download)
    if chosen == "standin":
        demos = standin_demonstrations(task, n_traj, steps, seed)
        desc = (f"{n_traj} expert trajectories of at most {steps} steps rolled out by docirl's "
                f"expert behaviour policy in {get_task(task).gym_id} (built-in stand-in), seed {seed}")
        meta: dict[str, Any] = {"path": demos.meta["path"], "policy_info": demos.meta["policy_info"]}
    else:
        full = load_dataset(name, sizes, source=chosen, seed=seed, download=download)
        demos = first_steps(full, n_traj, steps, origin=full.meta["description"])
        desc = f"first {steps} steps of the first {n_traj} trajectories of {full.meta['description']}"
        meta = {"path": full.meta["path"]}
    demos.meta = {**meta, "source": chosen, "name": name, "task": task, "level": "expert",
                  "n_trajectories": n_traj, "max_steps": steps, "n_transitions": len(demos),
                  "seed": seed, "budget": sizes.label if sizes is not None else None, "description": desc}
    return demos


def train_heldout_split(data: Transitions, sizes: DataSizes, seed: int = 0) -> tuple[Transitions, Transitions]:
    """(train, held-out) by whole trajectories with ``sizes``' ``heldout_fraction``."""
    return data.split(_sizes(sizes, "train_heldout_split", data.meta.get("name", "data")).heldout_fraction, seed=seed)


__all__ = ["DATASETS", "DataSizes", "SOURCES", "parse_dataset_name", "resolve_source", "load_dataset",
           "expert_demonstrations", "first_steps", "train_heldout_split"]
