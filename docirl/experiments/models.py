"""The dynamics models the notebooks measure: fitting a grid of them side by side, and loading a
dataset with its held-out split and cached models (notebooks 02-04)."""

from __future__ import annotations

from typing import Iterable

from docirl.config import Budget
from docirl.paper.store import cached_model, fit_cached_dynamics
from docirl.experiments.parallel import default_workers, run_jobs


def fit_models(jobs: list[dict], device: str = "cpu", workers: int | None = None) -> list[str]:
    """Fit whatever ``jobs`` (``docirl.paper.store.fit_job``) is not cached yet, side by side
    (one process per core, one torch thread each); their directories, in order."""
    workers = default_workers(device, len(jobs)) if workers is None else workers
    return run_jobs(fit_cached_dynamics, jobs, workers, desc="dynamics models", label=lambda job: job["directory"])


def prepare_models(dataset: str, budget: Budget, seed: int, kinds: Iterable[str], results: str,
                   device: str = "cpu", replace_stale: bool = False):
    """(data, held-out split, {kind: model}) for the notebooks: the dataset, the held-out
    trajectories of ``seed``'s split and the budget's cached (or freshly trained) models, from
    ``results/<budget>/dynamics/<dataset>/<kind>/seed<k>/`` (shared with the IRL runs);
    ``replace_stale``: refit a cached model of another config or data instead of raising."""
    from docirl.paper.data import load_dataset
    from docirl.paper.data import train_heldout_split

    b = budget
    data = load_dataset(dataset, b, seed=0)
    _, heldout = train_heldout_split(data, b, seed)
    models = {kind: cached_model(kind, dataset, data, b, seed, results, device, replace_stale=replace_stale)
              for kind in kinds}
    return data, heldout, models


SEED_ENSEMBLE_MEMBERS = 3
"""DDMs in the seed-ensemble variant of the epistemic term (``docirl.dynamics.ddm_seeds``)."""


def _seed_member(k: int, seed: int) -> tuple[str, dict]:
    """(cache name, overrides) of member ``k``: member 0 is Table I's plain DDM of ``seed``; member
    k > 0 a plain DDM on the same split with the initialisation seed ``seed + 1000 k``
    (``MEMBER_SEED_STRIDE``, as the ``ddm_seeds`` kind seeds its members)."""
    from docirl.dynamics.ddm_seeds import MEMBER_SEED_STRIDE

    if k == 0:
        return "ddm-plain", {"bayesian": False}
    return f"ddm-plain-init{k}", {"bayesian": False, "seed": int(seed) + MEMBER_SEED_STRIDE * k}


def seed_ensemble_jobs(dataset: str, budget: Budget, seed: int, results: str, device: str = "cpu",
                       members: int = SEED_ENSEMBLE_MEMBERS, replace_stale: bool = False) -> list[dict]:
    """The fit jobs (``fit_job``) of the seed ensemble's members on ``seed``'s split
    (``replace_stale``: as in ``fit_job``)."""
    from docirl.paper.store import fit_job

    return [fit_job("ddm", dataset, budget, seed, results, device, overrides=overrides, variant=name,
                    replace_stale=replace_stale)
            for name, overrides in (_seed_member(k, seed) for k in range(members))]


def seed_ensemble(dataset: str, data, budget: Budget, seed: int, results: str, device: str = "cpu",
                  members: int = SEED_ENSEMBLE_MEMBERS):
    """The ``DDMSeedEnsemble`` of ``members`` plain DDMs fit on ``seed``'s train split (cached, fit
    here when missing; ``seed_ensemble_jobs`` fits them side by side first)."""
    from docirl.dynamics.ddm_seeds import DDMSeedEnsemble

    b = budget
    return DDMSeedEnsemble.from_members([cached_model("ddm", dataset, data, b, seed, results, device, overrides=overrides,
                                         variant=name)
                            for name, overrides in (_seed_member(k, seed) for k in range(members))])
