"""Behaviour policies: training (``docirl.policies.train``), selection (``.select``) and loading.

The committed policies are SAC actors trained in Gymnasium v5 (``make behaviour-policies``):

    docirl/policies/assets/<task>/<level>.pt     actor state_dict (TanhGaussianActor)
    docirl/policies/assets/<task>/<level>.json   architecture, env id, obs layout, training steps,
                                                 seed, measured returns, ``provisional``, source run
    docirl/policies/assets/<task>/curve.csv      the training run's learning curve

``load(task, level)`` returns a ``BehaviourPolicy`` whose ``act`` maps observations to actions in
[-1, 1]. Importing this package is light: torch is imported only when a policy is loaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional, Union

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import torch

    from docirl.rl.sac import TanhGaussianActor

LEVELS: tuple[str, ...] = ("medium", "expert")
"""Behaviour levels: medium ≈ 1/3 of the expert's return, expert = best snapshot (D4RL)."""

ASSETS_DIR = Path(__file__).resolve().parent / "assets"
"""Where the committed policies live."""

INFO_KEYS = ("task", "level", "env_id", "obs_dim", "act_dim", "hidden", "return_mean",
             "return_std", "eval_episodes", "training_steps", "seed", "provisional", "source_run")
"""Keys every ``<level>.json`` holds (``select.write_assets`` writes them)."""


def asset_paths(task: str, level: str, assets_dir: Optional[Union[str, Path]] = None) -> dict[str, Path]:
    """Paths of the weights (``.pt``), info (``.json``) and ``curve.csv`` of one policy."""
    from docirl.envs import get_task

    spec = get_task(task)
    if level not in LEVELS:
        raise KeyError(f"unknown behaviour level {level!r}; expected one of {list(LEVELS)}")
    root = Path(assets_dir) if assets_dir is not None else ASSETS_DIR
    d = root / spec.name
    return {"weights": d / f"{level}.pt", "info": d / f"{level}.json", "curve": d / "curve.csv"}


def committed_tasks(assets_dir: Optional[Union[str, Path]] = None) -> list[str]:
    """Tasks that have an assets folder (their policies must then all be present)."""
    from docirl.envs import TASKS

    root = Path(assets_dir) if assets_dir is not None else ASSETS_DIR
    return sorted(t for t in TASKS if (root / t).is_dir())


class BehaviourPolicy:
    """A frozen tanh-Gaussian SAC actor with numpy in/out.

    ``act(obs)`` accepts one observation ``[obs_dim]`` or a batch ``[B, obs_dim]`` and returns
    float32 actions ``[act_dim]`` / ``[B, act_dim]`` in [-1, 1].
    """

    def __init__(self, actor: "TanhGaussianActor", info: dict[str, Any]):
        self.actor = actor.eval()
        self.info = dict(info)
        self.task: str = self.info.get("task", "")
        self.level: str = self.info.get("level", "")
        self.obs_dim, self.act_dim = actor.obs_dim, actor.act_dim

    def __repr__(self) -> str:
        ret = self.info.get("return_mean", float("nan"))
        flag = ", provisional" if self.info.get("provisional") else ""
        return f"BehaviourPolicy({self.task}/{self.level}, return {ret:.1f}{flag})"

    def act(
        self,
        obs,
        deterministic: bool = True,
        rng: Optional[Union[np.random.Generator, "torch.Generator"]] = None,
    ) -> np.ndarray:
        """tanh(μ(s)) if ``deterministic`` else a sample tanh(μ + σ·ε); ε comes from ``rng``
        (a numpy or torch generator; torch's global RNG when None)."""
        import torch

        x = np.asarray(obs, dtype=np.float32)
        if x.ndim not in (1, 2) or x.shape[-1] != self.obs_dim:
            raise ValueError(f"BehaviourPolicy({self.task}/{self.level}).act: obs must be "
                             f"[{self.obs_dim}] or [B, {self.obs_dim}], got shape {x.shape}")
        single = x.ndim == 1
        xb = torch.from_numpy(x[None] if single else x)  # [B, obs_dim]
        with torch.no_grad():
            mean, log_std = self.actor.distribution(xb)  # [B, act_dim] each
            if deterministic:
                u = mean
            else:
                if isinstance(rng, np.random.Generator):
                    eps = torch.from_numpy(rng.standard_normal(mean.shape).astype(np.float32))
                else:
                    eps = torch.randn(mean.shape, generator=rng)
                u = mean + log_std.exp() * eps
            a = torch.tanh(u).numpy()
        return a[0] if single else a


def load(task: str, level: str, assets_dir: Optional[Union[str, Path]] = None) -> BehaviourPolicy:
    """The committed ``level`` policy of ``task`` (``assets_dir`` overrides the assets folder)."""
    from docirl.rl.sac import TanhGaussianActor
    from docirl.utils import load_torch_state, read_json

    paths = asset_paths(task, level, assets_dir)
    for kind in ("weights", "info"):
        if not paths[kind].is_file():
            raise FileNotFoundError(
                f"behaviour policy {task}/{level}: missing {paths[kind]}; "
                f"`make behaviour-policies` trains and selects it (python -m docirl.policies.select)"
            )
    info = read_json(str(paths["info"]), f"the {task}/{level} behaviour policy's info", keys=INFO_KEYS)
    actor = TanhGaussianActor(int(info["obs_dim"]), int(info["act_dim"]), tuple(info["hidden"]))
    state = load_torch_state(str(paths["weights"]), f"the {task}/{level} actor's state_dict")
    try:
        actor.load_state_dict(state)
    except RuntimeError as err:
        raise ValueError(f"{paths['weights']}: weights do not match the architecture in "
                         f"{paths['info'].name} (obs_dim={info['obs_dim']}, act_dim={info['act_dim']}, "
                         f"hidden={info['hidden']}): {err}") from err
    return BehaviourPolicy(actor, info)


__all__ = ["LEVELS", "ASSETS_DIR", "BehaviourPolicy", "asset_paths", "committed_tasks", "load"]
