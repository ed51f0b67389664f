"""The dynamics models the notebooks measure: fitting a grid of them side by side, and loading a
dataset with its held-out split and cached models (notebooks 02-04)."""

from __future__ import annotations

from typing import Iterable

from docirl.config import Budget, get_budget
from docirl.dynamics.store import cached_model, fit_cached_dynamics
from docirl.experiments.parallel import default_workers, run_jobs


def fit_models(jobs: list[dict], device: str = "cpu", workers: int | None = None) -> list[str]:
    """Fit whatever ``jobs`` (``docirl.dynamics.store.fit_job``) is not cached yet, side by side
    (one process per core, one torch thread each); their directories, in order."""
    workers = default_workers(device, len(jobs)) if workers is None else workers
    return run_jobs(fit_cached_dynamics, jobs, workers, desc="dynamics models", label=lambda job: job["directory"])


def prepare_models(dataset: str, budget: "str | Budget", seed: int, kinds: Iterable[str], results: str,
                   device: str = "cpu"):
    """(data, held-out split, {kind: model}) for the notebooks: the dataset, the held-out
    trajectories of ``seed``'s split and the budget's cached (or freshly trained) models, from
    ``results/<budget>/dynamics/<dataset>/<kind>/seed<k>/`` (shared with the IRL runs)."""
    from docirl.data import load_dataset
    from docirl.data.registry import train_heldout_split

    b = get_budget(budget)
    data = load_dataset(dataset, budget=b.name, seed=0)
    _, heldout = train_heldout_split(data, b, seed)
    models = {kind: cached_model(kind, dataset, data, b, seed, results, device) for kind in kinds}
    return data, heldout, models
