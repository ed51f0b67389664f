"""The protocol every dynamics model implements, plus the helpers they share.

A dynamics model approximates T(s' | s, a) from a ``Transitions`` dataset:

* ``fit(train, heldout=None, steps=None, progress=True) -> dict[str, list[float]]`` (metric history);
* ``sample(obs, act, n=1, generator=None) -> Tensor [n, B, obs_dim]``: next states in raw units
  (torch in/out; numpy accepted);
* ``uncertainty(obs, act, ...) -> dict[str, Tensor [B]]``: named per-sample uncertainty terms;
* ``num_parameters() -> int`` (paper Fig. 2);
* ``save(directory)`` / ``classmethod load(directory, device)``: a ``state_dict`` (``weights.pt``)
  plus a JSON file (``model.json``: kind, config, normalisers); no pickled code.

Shared here: input validation (shapes, NaN), z-scoring of s, a and of the target (Δs = s' - s or
s' itself) with statistics from the training data only, checkpoint I/O, prediction metrics.
"""

from __future__ import annotations

import abc
import os
from dataclasses import dataclass
from typing import Any, ClassVar, Optional

import numpy as np
import torch

from docirl.data.transitions import Normalizer, Transitions
from docirl.utils import FileFormatError, atomic_torch_save, atomic_write_json, load_torch_state, read_json, require_keys

TARGET_KINDS = ("delta", "next")
MODEL_JSON, WEIGHTS_FILE = "model.json", "weights.pt"
MODEL_JSON_KEYS = ("kind", "config", "obs_dim", "act_dim", "steps_done", "normalizers")
"""What every kind's ``model.json`` holds (``save`` of each model adds its own fields)."""
NORMALIZER_KEYS = ("target_kind",) + tuple(f"{k}_{s}" for k in ("obs", "act", "target") for s in ("mean", "std"))


# --------------------------------------------------------------------------------- validation
def as_batch(x: Any, name: str, dim: int, device: torch.device | str = "cpu",
             dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """``x`` (numpy or torch) as a float tensor ``[B, dim]`` on ``device``; clear errors otherwise."""
    t = torch.as_tensor(np.asarray(x) if not isinstance(x, torch.Tensor) else x)
    t = t.to(device=device, dtype=dtype)
    if t.dim() != 2 or t.shape[1] != dim:
        raise ValueError(f"{name} must have shape [B, {dim}], got {tuple(t.shape)}")
    if not torch.isfinite(t).all():
        bad = int((~torch.isfinite(t)).any(dim=1).sum())
        raise ValueError(f"{name} contains NaN or inf values (in {bad} of {t.shape[0]} rows)")
    return t


def validate_obs_act(obs: Any, act: Any, obs_dim: int, act_dim: int,
                     device: torch.device | str = "cpu") -> tuple[torch.Tensor, torch.Tensor]:
    """(obs [B, obs_dim], act [B, act_dim]) as finite float tensors with the same B."""
    o = as_batch(obs, "obs", obs_dim, device)
    a = as_batch(act, "act", act_dim, device)
    if o.shape[0] != a.shape[0]:
        raise ValueError(f"obs and act must have the same batch size, got {o.shape[0]} and {a.shape[0]}")
    return o, a


def check_transitions(data: Transitions, name: str, obs_dim: Optional[int] = None,
                      act_dim: Optional[int] = None) -> None:
    """Raise a clear error when ``data`` is empty, has the wrong dims, or holds NaN/inf."""
    if not isinstance(data, Transitions):
        raise TypeError(f"{name} must be a docirl.data.Transitions, got {type(data).__name__}")
    if len(data) == 0:
        raise ValueError(f"{name} is empty")
    if obs_dim is not None and data.obs_dim != obs_dim:
        raise ValueError(f"{name}.observations must have {obs_dim} columns, got {data.obs_dim}")
    if act_dim is not None and data.act_dim != act_dim:
        raise ValueError(f"{name}.actions must have {act_dim} columns, got {data.act_dim}")
    for key in ("observations", "actions", "next_observations"):
        if not np.isfinite(getattr(data, key)).all():
            raise ValueError(f"{name}.{key} contains NaN or inf values")


# --------------------------------------------------------------------------------- normalisers
def _t(x: np.ndarray, like: torch.Tensor) -> torch.Tensor:
    return torch.as_tensor(x, device=like.device, dtype=like.dtype)


@dataclass(frozen=True)
class DynamicsNormalizers:
    """z-scoring of s, a and of the target (``"delta"``: Δs = s' - s, ``"next"``: s').

    Statistics come from the training data only. All methods take and return torch tensors.
    """

    obs: Normalizer
    act: Normalizer
    target: Normalizer
    target_kind: str

    @staticmethod
    def fit(train: Transitions, target_kind: str = "delta") -> "DynamicsNormalizers":
        if target_kind not in TARGET_KINDS:
            raise ValueError(f"target_kind must be one of {TARGET_KINDS}, got {target_kind!r}")
        raw = train.next_observations - train.observations if target_kind == "delta" \
            else train.next_observations
        return DynamicsNormalizers(Normalizer.fit(train.observations), Normalizer.fit(train.actions),
                                   Normalizer.fit(raw), target_kind)

    def inputs(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """Condition ``[B, obs_dim + act_dim]``: z-scored (s, a) concatenated."""
        zo = (obs - _t(self.obs.mean, obs)) / _t(self.obs.std, obs)
        za = (act - _t(self.act.mean, act)) / _t(self.act.std, act)
        return torch.cat([zo, za], dim=-1)

    def targets(self, obs: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        """z-scored target ``[B, obs_dim]`` of the transition (obs -> next_obs)."""
        raw = next_obs - obs if self.target_kind == "delta" else next_obs
        return (raw - _t(self.target.mean, raw)) / _t(self.target.std, raw)

    def next_obs(self, obs: torch.Tensor, target_z: torch.Tensor) -> torch.Tensor:
        """Raw s' from a z-scored target; ``target_z`` is ``[..., B, obs_dim]``, obs ``[B, obs_dim]``."""
        raw = target_z * _t(self.target.std, target_z) + _t(self.target.mean, target_z)
        return raw + obs if self.target_kind == "delta" else raw

    def to_dict(self) -> dict:
        return {"target_kind": self.target_kind, **{
            f"{k}_{s}": getattr(getattr(self, k), s).tolist()
            for k in ("obs", "act", "target") for s in ("mean", "std")}}

    @staticmethod
    def from_dict(d: dict) -> "DynamicsNormalizers":
        def norm(k: str) -> Normalizer:
            return Normalizer(np.asarray(d[f"{k}_mean"], np.float32), np.asarray(d[f"{k}_std"], np.float32))
        return DynamicsNormalizers(norm("obs"), norm("act"), norm("target"), d["target_kind"])


# --------------------------------------------------------------------------------- checkpoints
def write_checkpoint(directory: str, kind: str, config: dict, state_dict: dict,
                     extra: Optional[dict] = None) -> None:
    """Write ``weights.pt`` (state_dict only) and ``model.json`` atomically into ``directory``."""
    os.makedirs(directory, exist_ok=True)
    atomic_torch_save({k: v.detach().cpu() for k, v in state_dict.items()},
                      os.path.join(directory, WEIGHTS_FILE))
    atomic_write_json({"kind": kind, "config": config, **(extra or {})},
                      os.path.join(directory, MODEL_JSON))


def read_checkpoint(directory: str, kind: str, device: torch.device | str = "cpu"
                    ) -> tuple[dict, dict]:
    """(model.json contents, state_dict on ``device``); errors name the file and the kind found,
    a missing key, or a truncated / corrupt file (``docirl.utils.FileFormatError``)."""
    meta_path = os.path.join(directory, MODEL_JSON)
    if not os.path.exists(meta_path):
        raise FileNotFoundError(f"no {MODEL_JSON} in {directory!r}: not a saved dynamics model")
    meta = read_json(meta_path, f"a saved {kind} dynamics model's {MODEL_JSON}")
    if isinstance(meta, dict) and meta.get("kind") != kind:
        raise ValueError(f"{meta_path} holds a {meta.get('kind')!r} model, expected {kind!r}")
    require_keys(meta, MODEL_JSON_KEYS, meta_path, f"a saved {kind} dynamics model's {MODEL_JSON}")
    require_keys(meta["normalizers"], NORMALIZER_KEYS, f"{meta_path} ['normalizers']",
                 "the z-scoring statistics of the training data")
    weights = os.path.join(directory, WEIGHTS_FILE)
    state = load_torch_state(weights, f"the state_dict of a {kind} dynamics model", map_location=device)
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise FileFormatError(f"{weights}: expected a state_dict (names -> tensors) of a {kind} model")
    return meta, state


# --------------------------------------------------------------------------------- metrics
def prediction_metrics(pred_next: torch.Tensor, obs: torch.Tensor, next_obs: torch.Tensor
                       ) -> dict[str, float]:
    """RMSD over raw state entries, Pearson over flattened s' entries and over flattened Δs.

    ``pred_next``, ``obs``, ``next_obs``: ``[B, obs_dim]`` (one sampled s' per input, as ``docirl.measure.analysis`` scores them).
    """
    def pearson(a: torch.Tensor, b: torch.Tensor) -> float:
        a, b = a.flatten().double(), b.flatten().double()
        a, b = a - a.mean(), b - b.mean()
        return float((a * b).sum() / (a.norm() * b.norm()).clamp_min(1e-12))

    return {"rmsd": float(((pred_next - next_obs) ** 2).mean().sqrt()),
            "pearson": pearson(pred_next, next_obs),
            "pearson_delta": pearson(pred_next - obs, next_obs - obs)}


# --------------------------------------------------------------------------------- protocol
class DynamicsModel(abc.ABC):
    """Base class of the dynamics models (see the module docstring for the protocol)."""

    kind: ClassVar[str] = "base"
    obs_dim: int
    act_dim: int
    device: torch.device

    @abc.abstractmethod
    def fit(self, train: Transitions, heldout: Optional[Transitions] = None,
            steps: Optional[int] = None, progress: bool = True) -> dict[str, list[float]]:
        """Train on ``train``; evaluate on ``heldout`` now and then; return the metric history."""

    @abc.abstractmethod
    def sample(self, obs: Any, act: Any, n: int = 1,
               generator: Optional[torch.Generator] = None) -> torch.Tensor:
        """``n`` next states per input in raw units: ``[n, B, obs_dim]``."""

    @abc.abstractmethod
    def uncertainty(self, obs: Any, act: Any, **kwargs) -> dict[str, torch.Tensor]:
        """Named per-sample uncertainty terms, each ``[B]``."""

    @abc.abstractmethod
    def modules_to_count(self) -> list[torch.nn.Module]:
        """The networks whose parameters ``num_parameters`` counts (not EMA copies)."""

    @abc.abstractmethod
    def save(self, directory: str) -> None:
        """Write ``model.json`` and ``weights.pt`` into ``directory``."""

    @classmethod
    @abc.abstractmethod
    def load(cls, directory: str, device: torch.device | str = "cpu") -> "DynamicsModel":
        """The model saved in ``directory``, on ``device``."""

    def num_parameters(self) -> int:
        """Trainable parameters (a Bayesian weight counts mean and scale: 2 numbers)."""
        return sum(p.numel() for m in self.modules_to_count() for p in m.parameters())

    def _inputs(self, obs: Any, act: Any) -> tuple[torch.Tensor, torch.Tensor]:
        return validate_obs_act(obs, act, self.obs_dim, self.act_dim, self.device)
