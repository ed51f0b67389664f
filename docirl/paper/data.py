"""A budget's data: its ``DataSizes`` and the registry's loaders at those sizes."""

from __future__ import annotations

from docirl.config import Budget, expect_budget
from docirl.data import registry
from docirl.data.registry import DataSizes
from docirl.data.transitions import Transitions


def data_sizes(budget: Budget) -> DataSizes:
    """``budget``'s ``dataset_transitions``, ``expert_trajectories``, ``expert_trajectory_length`` and
    ``heldout_fraction`` as the registry's ``DataSizes`` (labelled with the budget's name)."""
    budget = expect_budget(budget, "data_sizes")
    return DataSizes(standin_transitions=budget.dataset_transitions, expert_trajectories=budget.expert_trajectories,
                     expert_steps=budget.expert_trajectory_length, heldout_fraction=budget.heldout_fraction,
                     label=budget.name)


def load_dataset(name: str, budget: Budget, source: str = "auto", seed: int = 0, download: bool = False) -> Transitions:
    """``docirl.data.registry.load_dataset`` at ``budget``'s sizes."""
    return registry.load_dataset(name, data_sizes(budget), source=source, seed=seed, download=download)


def expert_demonstrations(name_or_task: str, budget: Budget, n_trajectories: int | None = None,
                          max_steps: int | None = None, seed: int = 0, source: str = "auto",
                          download: bool = False) -> Transitions:
    """``docirl.data.registry.expert_demonstrations`` at ``budget``'s sizes."""
    return registry.expert_demonstrations(name_or_task, data_sizes(budget), n_trajectories, max_steps, seed=seed,
                                          source=source, download=download)


def train_heldout_split(data: Transitions, budget: Budget, seed: int = 0) -> tuple[Transitions, Transitions]:
    """``docirl.data.registry.train_heldout_split`` with ``budget``'s held-out share."""
    return registry.train_heldout_split(data, data_sizes(budget), seed)
