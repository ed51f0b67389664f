"""Datasets in D4RL's schema: real D4RL files, Minari datasets, or the built-in stand-in.

``load_dataset(name, sizes)`` is the entry point (see ``docirl.data.registry`` for the resolution
order); ``expert_demonstrations(task, sizes)`` gives IRL's expert trajectories. A budget's sizes:
``docirl.paper.data``.
"""

from docirl.data.d4rl import DatasetFormatError, read_hdf5, validate_arrays, write_hdf5
from docirl.data.generate import StandinConfig, generate_standin, rollout, standin_demonstrations
from docirl.data.minari_source import MinariDatasetNotFound, episodes_to_transitions, load_minari
from docirl.data.registry import (
    DATASETS,
    SOURCES,
    DataSizes,
    expert_demonstrations,
    first_steps,
    load_dataset,
    parse_dataset_name,
    resolve_source,
    train_heldout_split,
)
from docirl.data.transitions import Normalizer, Transitions

__all__ = [
    "Transitions", "Normalizer", "DATASETS", "DataSizes", "SOURCES", "load_dataset", "expert_demonstrations",
    "train_heldout_split", "first_steps", "parse_dataset_name", "resolve_source",
    "read_hdf5", "write_hdf5", "validate_arrays", "DatasetFormatError",
    "load_minari", "episodes_to_transitions", "MinariDatasetNotFound",
    "generate_standin", "standin_demonstrations", "rollout", "StandinConfig",
]
