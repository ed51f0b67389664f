"""Dynamics models for IRL, trained once per (dataset, model kind, seed) and cached on disk.

``load_or_train_dynamics(kind, data, budget, seed, directory, ...)`` loads the model saved in
``directory`` when its ``model.json`` exists with the same config, else fits one on a by-trajectory
train / held-out split of ``data`` (``docirl.data.registry.train_heldout_split``) and saves it
with the model class's ``save`` (``model.json`` is written last, so its presence marks a finished
model) plus ``fit_history.json``. A cached model with a different config is refused.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict
from typing import Any, Callable

from docirl.config import Budget, get_budget
from docirl.data.transitions import Transitions
from docirl.utils import atomic_write_json

DYNAMICS_KINDS = ("ensemble", "ddm")


def dynamics_factory(kind: str) -> tuple[type, Callable[..., Any]]:
    """(model class, ``config_for(budget, **overrides)``) of ``kind``."""
    if kind == "ensemble":
        from docirl.dynamics.ensemble import EnsembleDynamics, ensemble_config_for

        return EnsembleDynamics, ensemble_config_for
    if kind == "ddm":
        from docirl.dynamics.ddm import DDM, ddm_config_for

        return DDM, ddm_config_for
    raise KeyError(f"unknown dynamics kind {kind!r}; expected one of {DYNAMICS_KINDS}")


def _normalise(obj: Any) -> Any:
    return json.loads(json.dumps(obj, sort_keys=True, default=str))


def load_or_train_dynamics(kind: str, data: Transitions, budget: "str | Budget", seed: int, directory: str,
                           device: str = "cpu", overrides: dict | None = None, progress: bool = True):
    """The ``kind`` model of ``data`` at ``budget`` with ``seed``, from ``directory`` or freshly fit.

    ``data`` may be the learner's blinded copy (rewards NaN): dynamics models never read rewards.
    """
    from docirl.data.registry import train_heldout_split

    cls, config_for = dynamics_factory(kind)
    b = get_budget(budget)
    config = config_for(b, seed=int(seed), **(overrides or {}))
    meta_path = os.path.join(directory, "model.json")
    data_path = os.path.join(directory, "data.json")
    fingerprint = data.fingerprint()
    if os.path.exists(meta_path):
        with open(meta_path) as f:
            saved = json.load(f).get("config")
        if _normalise(saved) != _normalise(asdict(config)):
            raise ValueError(f"{meta_path} holds a {kind} model with a different config than requested "
                             f"({config}); delete {directory} to retrain")
        saved_fp = None
        if os.path.exists(data_path):
            with open(data_path) as f:
                saved_fp = json.load(f).get("fingerprint")
        if saved_fp != fingerprint:
            raise ValueError(f"{directory} holds a {kind} model fit on other data (fingerprint {saved_fp}, "
                             f"requested {fingerprint}); delete {directory} to retrain")
        return cls.load(directory, device)
    model = cls(data.obs_dim, data.act_dim, config, device)
    train, heldout = train_heldout_split(data, b, seed)
    history = model.fit(train, heldout, progress=progress)
    os.makedirs(directory, exist_ok=True)
    atomic_write_json(history, os.path.join(directory, "fit_history.json"))
    atomic_write_json({"fingerprint": fingerprint, "n": len(data),
                       "description": data.meta.get("description", "")}, data_path)
    model.save(directory)  # model.json last: its presence marks a finished model
    return model
