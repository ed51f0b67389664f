"""Descriptive statistics of a dataset (notebook 00)."""

from __future__ import annotations

import os

import numpy as np

from docirl.data.transitions import Transitions


def summary(data: Transitions) -> dict:
    """Size and return statistics of ``data`` (returns use the true reward: description only)."""
    returns = data.episode_returns()
    lengths = np.array([s.stop - s.start for s in data.episode_slices()])
    return {
        "transitions": len(data),
        "trajectories": len(returns),
        "obs_dim": data.obs_dim,
        "act_dim": data.act_dim,
        "terminals": int(data.terminals.sum()),
        "timeouts": int(data.timeouts.sum()),
        "mean_length": float(lengths.mean()),
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std()),
        "return_min": float(returns.min()),
        "return_max": float(returns.max()),
    }


def state_statistics(data: Transitions):
    """A DataFrame with per-dimension mean, std, min and max of the observations."""
    import pandas as pd

    obs = data.observations.astype(np.float64)
    df = pd.DataFrame({"mean": obs.mean(0), "std": obs.std(0), "min": obs.min(0), "max": obs.max(0)})
    df.index.name = "dim"
    return df


def policy_infos(meta: dict) -> dict[str, dict]:
    """The behaviour policies behind a stand-in dataset, by level: ``{"medium": info}``,
    ``{"expert": info}`` or, for medium-expert (the union of both), ``{"medium": ..., "expert": ...}``.
    Empty for data without ``policy_info`` (D4RL and Minari files)."""
    info = meta.get("policy_info") or {}
    if not isinstance(info, dict):
        return {}
    if info and all(isinstance(v, dict) for v in info.values()):  # medium-expert: one per level
        return {str(level): dict(v) for level, v in info.items()}
    return {str(meta.get("level", "behaviour")): dict(info)} if info else {}


def behaviour_returns(data: Transitions) -> dict[str, float]:
    """Measured evaluation return of each behaviour policy that produced ``data`` (for reference
    lines in notebook 00), labelled by level; policies without a recorded return are left out, and
    data from D4RL or Minari files (no ``policy_info``) give ``{}``."""
    out = {}
    for level, info in policy_infos(data.meta).items():
        if isinstance(info.get("return_mean"), (int, float)):
            out[f"{level} behaviour policy (eval)"] = float(info["return_mean"])
    return out


def source_label(data: Transitions) -> str:
    """A human-readable data-source label for reports: never calls a stand-in D4RL."""
    meta = data.meta
    source = meta.get("source", "unknown")
    if source == "d4rl":
        return f"D4RL ({os.path.basename(str(meta.get('path', '')))})"
    if source == "minari":
        return f"Minari ({meta.get('name', '')})"
    if source == "standin":
        provisional = any(i.get("provisional") for i in policy_infos(meta).values())
        return ("docirl stand-in, Gymnasium MuJoCo v5 (not D4RL)"
                + ("; provisional behaviour policies" if provisional else ""))
    return str(source)
