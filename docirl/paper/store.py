"""Dynamics models for IRL, trained once per (dataset, model kind, seed) and cached on disk.

The store owns where a model lives, ``dynamics_dir``: ``<results>/<budget>/dynamics/<dataset>/<kind>/seed<k>/``
(shared by the notebooks and the IRL runs, so nothing is fit twice), and the fit job,
``fit_job`` (the arguments of ``fit_cached_dynamics``, run side by side by the job grid).
``load_or_train_dynamics(kind, data, budget, seed, directory, ...)`` loads the model saved in
``directory`` when its ``model.json`` exists with the same config, else fits one on a by-trajectory
train / held-out split of ``data`` (``docirl.paper.data.train_heldout_split``) and saves it
with the model class's ``save`` (``model.json`` is written last, so its presence marks a finished
model) plus ``fit_history.json`` and ``fit_time.json`` (the fit's wall-clock, ``fit_time``). A cached model with a different config is refused. A fit holds a lock
beside the directory (``fit_lock_directory``), so processes that need one model fit it once.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, is_dataclass
from typing import Any, Callable, Optional

import torch

from docirl.config import Budget, get_budget
from docirl.irl.methods import MethodConfig, MethodSpec
from docirl.data.transitions import Transitions
from docirl.dynamics.base import MODEL_JSON
from docirl.utils import atomic_write_json, directory_lock, json_normalised, read_json

DYNAMICS_KINDS = ("ensemble", "ddm", "score_sde", "ddm_seeds")
DATA_JSON = "data.json"
"""The file beside a cached model that holds the fingerprint of the data it was fit on."""
FIT_TIME_FILE = "fit_time.json"
"""Wall-clock of the fit beside each cached model (``fit_time``)."""


def dynamics_dir(results: str, budget_name: str, dataset: str, kind: str, seed: int) -> str:
    """``<results>/<budget_name>/dynamics/<dataset>/<kind>/seed<k>``: the cached dynamics model."""
    return os.path.join(results, budget_name, "dynamics", dataset, kind, f"seed{seed}")


def fit_job(kind: str, dataset: str, budget: Budget, seed: int, results: str = "results",
            device: str = "cpu", overrides: dict | None = None, replace_stale: bool = False,
            variant: str | None = None) -> dict:
    """The ``fit_cached_dynamics`` arguments that fit (or find) the ``kind`` model of ``dataset``
    at ``budget`` with ``seed`` in its ``dynamics_dir``; ``variant`` names the directory of a
    model with ``overrides`` kept beside the budget's own (default ``kind``). The job carries the
    resolved ``Budget`` itself (it pickles), so a worker never resolves a name again."""
    return dict(kind=kind, dataset=dataset, budget=budget, seed=int(seed),
                directory=dynamics_dir(results, budget.name, dataset, variant or kind, seed), device=device,
                overrides=dict(overrides or {}), replace_stale=replace_stale)


def dynamics_factory(kind: str) -> tuple[type, Callable[..., Any]]:
    """(model class, ``config_for(budget, **overrides)``) of ``kind``."""
    if kind == "ensemble":
        from docirl.dynamics.ensemble import EnsembleDynamics
        from docirl.paper.model_configs import ensemble_config_for

        return EnsembleDynamics, ensemble_config_for
    if kind == "ddm":
        from docirl.dynamics.ddm import DDM
        from docirl.paper.model_configs import ddm_config_for

        return DDM, ddm_config_for
    if kind == "score_sde":
        from docirl.dynamics.score_sde_model import ScoreSDEDynamics
        from docirl.paper.model_configs import score_sde_config_for

        return ScoreSDEDynamics, score_sde_config_for
    if kind == "ddm_seeds":
        from docirl.dynamics.ddm_seeds import DDMSeedEnsemble
        from docirl.paper.model_configs import ddm_seeds_config_for

        return DDMSeedEnsemble, ddm_seeds_config_for
    raise KeyError(f"unknown dynamics kind {kind!r}; expected one of {DYNAMICS_KINDS}")


LATER_OPTIONS = {"precision": "fp32", "lr_schedule": "constant"}
"""Config options added after models were first cached, with the value that computes bit for bit
as before they existed (``_config_key`` leaves them out at that value)."""


def _config_key(config: dict) -> Any:
    """A model config as compared with a cached one: each of ``LATER_OPTIONS`` at its old behaviour
    left out, so models cached before the option existed stay valid."""
    config = dict(config or {})
    for name, old in LATER_OPTIONS.items():
        if config.get(name) == old:
            del config[name]
    return json_normalised(config)


METHOD_LATER_OPTIONS = {("spec", "u_keys"): MethodSpec.u_keys, ("learner", "sac", "bootstrap"): "1 - done",
                        ("learner", "sac", "precision"): "fp32", ("learner", "reward", "precision"): "fp32"}
"""Method config fields added after runs were first recorded, with the value that computes exactly as
before they existed (Eq. 8's U; the correct ``1 - done`` target; fp32): ``method_key`` leaves them out
at that value, so the records made before the field existed keep their key."""


def method_key(mc: MethodConfig) -> dict:
    """A method config as a run's key holds it (``MethodConfig.to_dict`` with each of
    ``METHOD_LATER_OPTIONS`` left out at its old behaviour)."""
    out = mc.to_dict()
    for path, old in METHOD_LATER_OPTIONS.items():
        parent = out
        for part in path[:-1]:
            parent = parent.get(part) if isinstance(parent, dict) else None
        if isinstance(parent, dict) and path[-1] in parent and parent[path[-1]] == old:
            del parent[path[-1]]
    return out


def model_config_key(kind: str, budget: Budget, seed: int, overrides: dict | None = None) -> Any:
    """The comparable config (``_config_key``) of the ``kind`` model that ``load_or_train_dynamics``
    builds for ``budget``, ``seed`` and ``overrides``: what a cached result that used this model
    records, so that a change of the model's defaults makes that result stale too."""
    _, config_for = dynamics_factory(kind)
    return _config_key(asdict(config_for(budget, **{"seed": int(seed), **(overrides or {})})))


def given_model_key(model: Any) -> dict:
    """What a result records of a dynamics model it was handed: the class and the comparable config
    (``_config_key``) of the model, or of each member of a seed ensemble (``members``)."""
    members = getattr(model, "members", None)
    if isinstance(members, (list, tuple)):
        return {"given": type(model).__name__, "members": [given_model_key(m) for m in members]}
    config = getattr(model, "config", None)
    return {"given": type(model).__name__, "config": _config_key(asdict(config)) if is_dataclass(config) else None}


class StaleResultWarning(UserWarning):
    """A cached result no longer matched its inputs and was moved aside (``set_aside``)."""


def set_aside(directory: str, why: str) -> str:
    """Rename a stale result ``directory`` to ``<directory>.stale-<UTC time>`` (nothing is deleted)
    and warn (``StaleResultWarning``, paths relative to the repository); returns the new name."""
    import datetime
    import warnings

    from docirl.provenance import display_path

    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%S%f")
    target = f"{directory.rstrip(os.sep)}.stale-{stamp}"
    os.replace(directory, target)
    warnings.warn(f"{display_path(directory)}: {why}; moved to {display_path(target)} and recomputing",
                  StaleResultWarning, stacklevel=3)
    return target


def load_or_train_dynamics(kind: str, data: Transitions, budget: Budget, seed: int, directory: str,
                           device: str = "cpu", overrides: dict | None = None, progress: bool = True,
                           replace_stale: bool = False):
    """The ``kind`` model of ``data`` at ``budget`` with ``seed``, from ``directory`` or freshly fit.

    ``data`` may be the learner's blinded copy (rewards NaN): dynamics models never read rewards.
    A cached model of another config or other data raises, unless ``replace_stale``: then it is
    moved aside (``set_aside``) and a new one is fit. ``seed`` picks the train / held-out split and,
    unless ``overrides`` has its own ``seed``, the model's initialisation. A fit holds
    ``fit_lock_directory``'s lock, so two processes that need one model (two campaign workers on
    two methods of one seed) fit it once: the second waits and loads it.
    """
    cls, config_for = dynamics_factory(kind)
    b = budget
    config = config_for(b, **{"seed": int(seed), **(overrides or {})})  # an override may reseed the init
    fingerprint = data.fingerprint()
    problem = _cached_problem(kind, directory, config, fingerprint)
    if problem is None:
        return cls.load(directory, device)
    with directory_lock(fit_lock_directory(directory), f"{kind} dynamics fit", wait=True):
        problem = _cached_problem(kind, directory, config, fingerprint)  # another process may have fit it meanwhile
        if problem is None:
            return cls.load(directory, device)
        if problem != NOT_CACHED:
            if not replace_stale:
                raise ValueError(f"{directory} {problem}; delete {directory} (or pass replace_stale=True) to retrain")
            set_aside(directory, problem)
        return _fit_and_save(cls, data, b, seed, directory, config, fingerprint, device, progress)


NOT_CACHED = "holds no model"
"""``_cached_problem``'s answer for a directory without a finished model (no ``model.json``)."""


def fit_lock_directory(directory: str) -> str:
    """``<directory>-fit``, whose lock (``<directory>-fit.lock``, ``docirl.utils.directory_lock``) a
    process holds while it fits the model of ``directory``: a second process that needs the same model
    waits for it and loads it instead of fitting it again. Not ``directory``'s own lock, which a Table I
    cell holds around the fit and the scoring of its model (``docirl.campaign.compute_cell``)."""
    return os.path.normpath(directory) + "-fit"


def _cached_problem(kind: str, directory: str, config: Any, fingerprint: str) -> Optional[str]:
    """None when ``directory`` holds a finished ``kind`` model of ``config`` fit on data of
    ``fingerprint``; else what is wrong (``NOT_CACHED`` when it holds none)."""
    meta_path = os.path.join(directory, MODEL_JSON)
    data_path = os.path.join(directory, DATA_JSON)
    if not os.path.exists(meta_path):
        return NOT_CACHED
    saved = read_json(meta_path, f"a saved {kind} dynamics model's {MODEL_JSON}", keys=("config",))["config"]
    saved_fp = None
    if os.path.exists(data_path):
        saved_fp = read_json(data_path, "the fingerprint of a model's training data").get("fingerprint")
    if _config_key(saved) != _config_key(asdict(config)):
        return f"holds a {kind} model with a different config than requested ({config})"
    if saved_fp != fingerprint:
        return f"holds a {kind} model fit on other data (fingerprint {saved_fp}, requested {fingerprint})"
    return None


def _fit_and_save(cls: type, data: Transitions, budget: Budget, seed: int, directory: str, config: Any,
                  fingerprint: str, device: str, progress: bool):
    """Fit a ``cls`` model of ``config`` on ``seed``'s train split of ``data`` and save it in ``directory``
    with its history, fit time and data fingerprint (``model.json`` last); returns the model."""
    from docirl.paper.data import train_heldout_split

    b = budget
    model = cls(data.obs_dim, data.act_dim, config, device)
    train, heldout = train_heldout_split(data, b, seed)
    start = time.perf_counter()
    history = model.fit(train, heldout, progress=progress)
    seconds = time.perf_counter() - start
    os.makedirs(directory, exist_ok=True)
    atomic_write_json(history, os.path.join(directory, "fit_history.json"))
    atomic_write_json({"seconds": seconds, "torch_threads": torch.get_num_threads(),
                       "steps": int(getattr(model, "steps_done", 0)), "device": str(device)},
                      os.path.join(directory, FIT_TIME_FILE))
    atomic_write_json({"fingerprint": fingerprint, "n": len(data),
                       "description": data.meta.get("description", "")}, os.path.join(directory, DATA_JSON))
    model.save(directory)  # model.json last: its presence marks a finished model
    return model


def fit_time(directory: str) -> Optional[dict]:
    """``{"seconds", "torch_threads", "steps", "device"}`` of the fit that made the model
    in ``directory`` (wall-clock of ``fit`` alone, held-out evaluations included), or None for a
    model saved before fit times were recorded."""
    path = os.path.join(directory, FIT_TIME_FILE)
    if not os.path.exists(path):
        return None
    return read_json(path, "a dynamics model's fit time", keys=("seconds",))


def fit_cached_dynamics(kind: str, dataset: str, budget: "str | Budget", seed: int, directory: str,
                        device: str = "cpu", overrides: dict | None = None, replace_stale: bool = False) -> str:
    """Make sure ``directory`` holds the ``kind`` model of registry dataset ``dataset`` (fit it if
    not); returns ``directory``. The picklable job that ``docirl.experiments.parallel.run_jobs`` runs in a
    worker process (an entry point: ``budget`` a ``Budget``, as ``fit_job`` writes it, or a name, resolved
    here): it loads the data itself and hands back only the path."""
    from docirl.paper.data import load_dataset

    b = get_budget(budget)
    data = load_dataset(dataset, b, seed=0)
    load_or_train_dynamics(kind, data, b, seed, directory, device, overrides, progress=False,
                           replace_stale=replace_stale)
    return directory



def cached_model(kind: str, dataset: str, data: Transitions, budget: Budget, seed: int,
                 results: str = "results", device: str = "cpu", overrides: dict | None = None,
                 variant: str | None = None, replace_stale: bool = False):
    """The ``kind`` model of registry dataset ``dataset`` (its data ``data``) from its ``dynamics_dir``
    (``variant``: as in ``fit_job``), fit there first when it is not cached yet (or, with
    ``replace_stale``, when the cached one has another config or data: ``load_or_train_dynamics``)."""
    return load_or_train_dynamics(kind, data, budget, seed, dynamics_dir(results, budget.name, dataset, variant or kind, seed),
                                  device, overrides, progress=False, replace_stale=replace_stale)
