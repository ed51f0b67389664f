"""Table I (dynamics accuracy) with every model the paper names, and the paper's numbers beside ours.

Models (``TABLE1_MODELS``): the Gaussian ensemble, the plain DDM, the Bayesian DDM (the paper's
DDM, Sec. III-B; the one the IRL runs use) and the ScoreSDE DDM with each forward SDE of Sec. III-A
(VE, VP, sub-VP; Eq. 1-3). Each is scored on held-out trajectories by

* **one sample** per input (a random elite's Gaussian draw for the ensemble, one sampler run for a
  DDM): what a model rollout sees;
* the **mean prediction**: the elite mean of the ensemble (its members' Gaussian means averaged),
  the average of ``n_mean`` samples for a DDM (a Monte-Carlo estimate of E[s' | s, a]).

RMSD is over raw state entries, Pearson over the flattened entries of s' and of Δs = s' - s
(``docirl.dynamics.base.prediction_metrics``). Cells are mean ± sample std (ddof=1) over seeds; the
per-seed values are a long table of their own (``per_seed_frame``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Optional

import numpy as np
import torch

from docirl.dynamics.base import prediction_metrics


@dataclass(frozen=True)
class Table1Model:
    """One row kind of Table I: how it is cached and fit."""

    label: str
    """Row label."""
    kind: str
    """``docirl.paper.store.dynamics_factory`` kind."""
    overrides: dict = field(default_factory=dict)
    """Config overrides on top of the budget's config of ``kind``."""


TABLE1_MODELS: dict[str, Table1Model] = {
    "ensemble": Table1Model("Ensemble", "ensemble"),
    "ddm-plain": Table1Model("DDM (EDM, plain)", "ddm", {"bayesian": False}),
    "ddm": Table1Model("DDM (EDM, Bayesian)", "ddm"),
    "score-ve": Table1Model("DDM (ScoreSDE VE)", "score_sde", {"sde": "ve"}),
    "score-vp": Table1Model("DDM (ScoreSDE VP)", "score_sde", {"sde": "vp"}),
    "score-subvp": Table1Model("DDM (ScoreSDE sub-VP)", "score_sde", {"sde": "subvp"}),
}
"""Cache name (``results/<budget>/dynamics/<dataset>/<name>/seed<k>/``) -> model. ``ddm`` and
``ensemble`` are the models the IRL runs share."""

PAPER_MODEL = {"ddm": "Diffusion", "ensemble": "Ensemble"}
"""Which of our rows the paper's two rows correspond to (its DDM has Bayesian layers)."""

PAPER_TABLE1: dict[str, dict[str, tuple[float, float, float, float]]] = {
    "halfcheetah": {"Diffusion": (0.710, 0.045, 0.989, 0.001), "Ensemble": (0.669, 0.031, 0.990, 0.001)},
    "walker2d": {"Diffusion": (0.535, 0.026, 0.979, 0.002), "Ensemble": (0.680, 0.030, 0.966, 0.003)},
    "hopper": {"Diffusion": (0.136, 0.007, 0.998, 0.001), "Ensemble": (0.116, 0.015, 0.998, 0.001)},
    "ant": {"Diffusion": (0.452, 0.010, 0.884, 0.004), "Ensemble": (0.852, 0.014, 0.695, 0.010)},
}
"""Table I of the paper (D4RL; its dataset level is not stated): task -> row -> (RMSD, ± , Pearson, ±)."""

METRICS = {"rmsd": "RMSD ↓", "pearson": "Pearson s' ↑", "pearson_delta": "Pearson Δs ↑"}


@torch.no_grad()
def mean_prediction(model: Any, obs: torch.Tensor, act: torch.Tensor, n_mean: int,
                    generator: Optional[torch.Generator]) -> torch.Tensor:
    """E[s' | s, a] estimate ``[B, obs_dim]``: the ensemble's elite mean, else the mean of ``n_mean``
    samples."""
    if hasattr(model, "predict_members") and hasattr(model, "elites"):
        means, _ = model.predict_members(obs, act)  # [E, B, d]
        return means[list(model.elites)].mean(dim=0)
    return model.sample(obs, act, n=n_mean, generator=generator).mean(dim=0)


@torch.no_grad()
def table1_metrics(model: Any, heldout, rows: Optional[int] = None, seed: int = 0,
                   n_mean: int = 8) -> dict[str, float]:
    """``{metric}_sample`` (one sample per input) and ``{metric}_mean`` (mean prediction) for
    ``METRICS`` on the first ``rows`` held-out transitions."""
    n = len(heldout) if rows is None else min(rows, len(heldout))
    obs, act, nxt = (torch.as_tensor(getattr(heldout, k)[:n], device=model.device)
                     for k in ("observations", "actions", "next_observations"))
    g = torch.Generator(device=model.device).manual_seed(seed)
    one = prediction_metrics(model.sample(obs, act, n=1, generator=g)[0], obs, nxt)
    mean = prediction_metrics(mean_prediction(model, obs, act, n_mean, g), obs, nxt)
    return {**{f"{k}_sample": one[k] for k in METRICS}, **{f"{k}_mean": mean[k] for k in METRICS}}


def mean_pm_sample_std(values: Iterable[float], digits: int = 3) -> str:
    """'mean ± std' with the sample std (ddof=1); one value is marked '(1 seed)'."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if len(v) == 0:
        return "n/a"
    if len(v) == 1:
        return f"{v[0]:.{digits}f} (1 seed)"
    return f"{v.mean():.{digits}f}±{v.std(ddof=1):.{digits}f}"


def per_seed_frame(per_seed: dict[tuple[str, str], dict[int, dict[str, float]]], sources: dict[str, str]):
    """Long DataFrame: one row per (dataset, model, seed) with every ``table1_metrics`` value.
    ``per_seed``: (dataset, model name) -> seed -> metrics; ``sources``: dataset -> data label."""
    import pandas as pd

    rows = [{"dataset": ds, "data": sources[ds], "model": TABLE1_MODELS[name].label, "seed": seed, **m}
            for (ds, name), by_seed in per_seed.items() for seed, m in by_seed.items()]
    return pd.DataFrame(rows)


def _direction(a: float, b: float, higher_is_better: bool, tol: float = 0.0) -> str:
    """'DDM' if a (DDM) beats b (ensemble), 'Ensemble' if b beats a, 'tie' if |a - b| <= tol."""
    if abs(a - b) <= tol:
        return "tie"
    return "DDM" if (a > b) == higher_is_better else "Ensemble"


def ordering_cell(task: str, ours_ddm: dict[str, float], ours_ens: dict[str, float],
                  tolerance: Optional[dict[str, float]] = None) -> str:
    """Whether the paper's orderings (DDM vs ensemble, RMSD and Pearson) hold for our one-sample means:
    e.g. 'RMSD: paper DDM better, ours DDM better (yes); Pearson: paper tie, ours Ensemble better (no)'.
    The paper's rows tie only where its numbers are equal; ours tie where they differ by at most
    ``tolerance[metric]`` (``table1_frame``: the larger of the two seed stds)."""
    paper = PAPER_TABLE1.get(task)
    if paper is None:
        return "not in the paper"
    tolerance = tolerance or {}
    parts = []
    for i, (key, name, higher) in enumerate((("rmsd", "RMSD", False), ("pearson", "Pearson", True))):
        p = _direction(paper["Diffusion"][2 * i], paper["Ensemble"][2 * i], higher)
        o = _direction(ours_ddm[key], ours_ens[key], higher, tolerance.get(key, 0.0))
        word = lambda d: "tie" if d == "tie" else f"{d} better"
        parts.append(f"{name}: paper {word(p)}, ours {word(o)} ({'yes' if p == o else 'no'})")
    return "; ".join(parts)


def table1_frame(per_seed: dict[tuple[str, str], dict[int, dict[str, float]]], sources: dict[str, str],
                 digits: int = 3):
    """Table I: one row per (dataset, model), our cells (mean ± sample std over seeds) for one sample
    and the mean prediction, the paper's numbers for the two models it has (D4RL), and, in the
    Bayesian DDM's row, whether the paper's DDM-vs-ensemble orderings are reproduced (a difference
    within the larger seed std counts as a tie)."""
    import pandas as pd

    datasets = list(dict.fromkeys(ds for ds, _ in per_seed))
    rows = []
    for ds in datasets:
        task = ds.split("-", 1)[0]
        seed_means, seed_stds = {}, {}
        for name, spec in TABLE1_MODELS.items():
            if (ds, name) not in per_seed:
                continue
            by_seed = per_seed[ds, name]
            row = {"dataset": ds, "data": sources[ds], "model": spec.label}
            for suffix, what in (("sample", "1 sample"), ("mean", "mean pred.")):
                for key, col in METRICS.items():
                    row[f"{col} ({what})"] = mean_pm_sample_std([m[f"{key}_{suffix}"] for m in by_seed.values()],
                                                                digits)
            seed_means[name] = {k: float(np.mean([m[f"{k}_sample"] for m in by_seed.values()])) for k in METRICS}
            seed_stds[name] = {k: float(np.std([m[f"{k}_sample"] for m in by_seed.values()], ddof=1))
                               if len(by_seed) > 1 else 0.0 for k in METRICS}
            paper = PAPER_TABLE1.get(task, {}).get(PAPER_MODEL.get(name, ""))
            row["paper RMSD (D4RL)"] = f"{paper[0]:.3f}±{paper[1]:.3f}" if paper else "—"
            row["paper Pearson (D4RL)"] = f"{paper[2]:.3f}±{paper[3]:.3f}" if paper else "—"
            row["paper's ordering reproduced (1 sample)"] = ""
            rows.append(row)
        if "ddm" in seed_means and "ensemble" in seed_means:
            for row in rows:
                if row["dataset"] == ds and row["model"] == TABLE1_MODELS["ddm"].label:
                    tol = {k: max(seed_stds["ddm"][k], seed_stds["ensemble"][k]) for k in METRICS}
                    row["paper's ordering reproduced (1 sample)"] = ordering_cell(
                        task, seed_means["ddm"], seed_means["ensemble"], tol)
    return pd.DataFrame(rows).set_index(["dataset", "model"])


def paper_table1_frame():
    """The paper's Table I as published (D4RL), one row per model, 'RMSD / Pearson' per task."""
    import pandas as pd

    cols = {"halfcheetah": "Halfcheetah", "walker2d": "Walker2D", "hopper": "Hopper", "ant": "Ant"}
    data = {label: [f"{v[0]:.3f}±{v[1]:.3f} / {v[2]:.3f}±{v[3]:.3f}" for v in
                    (PAPER_TABLE1[task]["Diffusion"], PAPER_TABLE1[task]["Ensemble"])]
            for task, label in cols.items()}
    return pd.DataFrame(data, index=pd.Index(["Diffusion (paper, D4RL)", "Ensemble (paper, D4RL)"],
                                             name="RMSD / Pearson"))
