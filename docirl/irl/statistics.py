"""Statistics of Tables II and III over seeds, computed with ``rliable`` (Agarwal et al., 2021).

Every table cell is a set of per-seed final returns. Reported for each (dataset, method):

* the per-seed values themselves (the CSV keeps them all);
* mean ± **sample** std (ddof = 1), and the range (min, max);
* the interquartile mean (IQM) with a 95% stratified-bootstrap interval, only from
  ``MIN_SEEDS_FOR_INTERVAL`` seeds on (below that the interval is NaN and ``interval`` says
  "range of n seeds");

and across datasets, on D4RL-normalised scores (one "task" per dataset, seeds as runs): the IQM
per method with its interval, and the probability that one method improves on another,
P(X > Y), with its interval (``rliable.metrics.probability_of_improvement``), under the same
seed threshold.

Bootstraps are seeded (``seed``), so the same result files give the same intervals (rliable 1.2
draws from numpy's global generator whatever ``random_state`` it gets: ``_seeded_global_numpy``).
"""

from __future__ import annotations

import contextlib
from typing import Iterable, Mapping, Optional, Sequence

import numpy as np

BOOTSTRAP_REPS = 10_000
"""Bootstrap resamples per interval (rliable's default is 50k; 10k keeps notebooks fast)."""
MIN_SEEDS_FOR_INTERVAL = 5
"""Fewest runs (seeds) a bootstrap interval is computed from: with 2-4 seeds a percentile bootstrap
of the IQM is the range of the seeds, not an interval."""


def _rly():
    import warnings

    from rliable import library, metrics

    # arch warns that rliable passes a RandomState; it is what makes the bootstrap reproducible
    warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
    return library, metrics


@contextlib.contextmanager
def _seeded_global_numpy(seed: int):
    """rliable 1.2's stratified bootstraps draw their indices from numpy's *global* generator
    (``np.random.choice`` in ``StratifiedBootstrap.update_indices``), not from the ``random_state``
    they are given: seed it for the block and restore the caller's state afterwards."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def _matrix(scores: Sequence[float] | np.ndarray) -> np.ndarray:
    """``scores`` as rliable's ``[runs, tasks]`` array (a 1-D input is one task)."""
    a = np.asarray(scores, dtype=float)
    a = a[:, None] if a.ndim == 1 else a
    if a.ndim != 2 or a.shape[0] == 0:
        raise ValueError(f"scores must be [runs] or [runs, tasks] with at least one run, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError("scores must be finite (drop runs that did not finish first)")
    return a


def iqm_interval(scores, seed: int = 0, reps: int = BOOTSTRAP_REPS,
                 confidence: float = 0.95) -> tuple[float, float, float]:
    """(IQM, low, high) of ``scores [runs]`` or ``[runs, tasks]``: the interquartile mean over all
    runs x tasks and its stratified-bootstrap percentile interval; (nan, nan) with fewer than
    ``MIN_SEEDS_FOR_INTERVAL`` runs."""
    a = _matrix(scores)
    library, metrics = _rly()
    point = float(metrics.aggregate_iqm(a))
    if a.shape[0] < MIN_SEEDS_FOR_INTERVAL:
        return point, float("nan"), float("nan")
    with _seeded_global_numpy(seed):
        _, ci = library.get_interval_estimates({"x": a}, lambda s: np.array([metrics.aggregate_iqm(s)]),
                                               reps=reps, confidence_interval_size=confidence,
                                               random_state=np.random.RandomState(seed))
    return point, float(ci["x"][0, 0]), float(ci["x"][1, 0])


def probability_of_improvement(x, y, seed: int = 0, reps: int = BOOTSTRAP_REPS,
                               confidence: float = 0.95) -> tuple[float, float, float]:
    """(P(X > Y), low, high): the probability that a run of X beats a run of Y on a task, averaged
    over tasks (ties count half), with a stratified-bootstrap interval (nan, nan with fewer than
    ``MIN_SEEDS_FOR_INTERVAL`` runs on either side); ``x``, ``y``: ``[runs, tasks]`` (a 1-D input is
    one task), the same tasks in the same column order."""
    a, b = _matrix(x), _matrix(y)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"x and y must cover the same tasks, got {a.shape[1]} and {b.shape[1]} columns")
    library, metrics = _rly()
    point = float(metrics.probability_of_improvement(a, b))
    if min(a.shape[0], b.shape[0]) < MIN_SEEDS_FOR_INTERVAL:
        return point, float("nan"), float("nan")
    with _seeded_global_numpy(seed):
        _, ci = library.get_interval_estimates({"xy": (a, b)}, metrics.probability_of_improvement, reps=reps,
                                               confidence_interval_size=confidence,
                                               random_state=np.random.RandomState(seed))
    return point, float(np.ravel(ci["xy"])[0]), float(np.ravel(ci["xy"])[1])


def finite_values(values: Iterable[Optional[float]]) -> np.ndarray:
    """The finite per-seed ``values`` as a float array: missing runs (None, NaN) and infinities left out."""
    return np.asarray([float(x) for x in values if x is not None and np.isfinite(float(x))], dtype=float)


def sample_std(v: np.ndarray) -> float:
    """Sample standard deviation (ddof = 1) of ``v``; nan for fewer than two values."""
    return float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")


def seed_statistics(values: Iterable[Optional[float]], seed: int = 0) -> dict[str, float]:
    """n, mean, sample std (ddof = 1; nan for one seed), min, max, IQM and its 95% interval (from
    ``MIN_SEEDS_FOR_INTERVAL`` seeds on) of the finite per-seed ``values`` (missing runs, None, are
    left out); ``interval`` says which: "95% CI" or "range of n seeds"."""
    v = finite_values(values)
    if len(v) == 0:
        return {"n": 0, "mean": float("nan"), "std": float("nan"), "min": float("nan"), "max": float("nan"),
                "iqm": float("nan"), "iqm_low": float("nan"), "iqm_high": float("nan"), "interval": "no runs"}
    iqm, lo, hi = iqm_interval(v, seed=seed)
    return {"n": len(v), "mean": float(v.mean()), "std": sample_std(v),
            "min": float(v.min()), "max": float(v.max()), "iqm": iqm, "iqm_low": lo, "iqm_high": hi,
            "interval": "95% CI" if len(v) >= MIN_SEEDS_FOR_INTERVAL else f"range of {len(v)} seed{'s' * (len(v) > 1)}"}


def per_seed_frame(values: Mapping[tuple[str, str], Mapping[int, Optional[float]]]):
    """Long DataFrame (dataset, method, seed, value) of every per-seed value; a missing run is NaN."""
    import pandas as pd

    rows = [{"dataset": ds, "method": m, "seed": int(s), "value": np.nan if v is None else float(v)}
            for (ds, m), by_seed in values.items() for s, v in by_seed.items()]
    return pd.DataFrame(rows, columns=["dataset", "method", "seed", "value"])


def statistics_frame(per_seed, seed: int = 0):
    """One row per (dataset, method) of ``per_seed_frame``'s output: n, mean, sample std, IQM and
    its 95% interval, and the per-seed values as ``seed<k>`` columns."""
    import pandas as pd

    rows = []
    for (ds, m), g in per_seed.groupby(["dataset", "method"], sort=False):
        stats = seed_statistics(g["value"].tolist(), seed=seed)
        rows.append({"dataset": ds, "method": m, **stats,
                     **{f"seed{int(s)}": v for s, v in zip(g["seed"], g["value"])}})
    return pd.DataFrame(rows)


def aggregate_comparison(scores: Mapping[str, np.ndarray], target: str, seed: int = 0):
    """Across tasks: IQM with its 95% interval per method, and P(``target`` > method) with its
    interval for every other method. ``scores``: method -> ``[runs, tasks]`` normalised scores (the
    same tasks, in the same order, for every method; runs may differ in number). A method with no
    complete run (``[0, tasks]``: none recorded yet) keeps its row with ``runs`` 0 and NaN statistics,
    as does every P(``target`` > method) while the target has none."""
    import pandas as pd

    if target not in scores:
        raise KeyError(f"aggregate_comparison: target {target!r} not among {sorted(scores)}")
    nan = float("nan")
    has_runs = {m: np.asarray(s).shape[0] > 0 for m, s in scores.items()}
    rows = []
    for m, s in scores.items():
        if has_runs[m]:
            runs, tasks = _matrix(s).shape
            iqm, lo, hi = iqm_interval(s, seed=seed)
        else:
            a = np.asarray(s)
            runs, tasks, iqm, lo, hi = 0, (a.shape[1] if a.ndim == 2 else 1), nan, nan, nan
        row = {"method": m, "runs": runs, "tasks": tasks, "iqm": iqm, "iqm_low": lo, "iqm_high": hi}
        if m != target:
            p, plo, phi = (probability_of_improvement(scores[target], s, seed=seed)
                           if has_runs[m] and has_runs[target] else (nan, nan, nan))
            row.update({f"P({target} > method)": p, "P_low": plo, "P_high": phi})
        rows.append(row)
    return pd.DataFrame(rows).set_index("method")


def score_matrices(per_seed) -> dict[str, np.ndarray]:
    """method -> ``[runs, tasks]`` (seeds x datasets, datasets in order of appearance) of
    ``per_seed_frame``'s output; a seed missing on any dataset is dropped for that method."""
    out = {}
    datasets = list(dict.fromkeys(per_seed["dataset"]))
    for m, g in per_seed.groupby("method", sort=False):
        wide = g.pivot(index="seed", columns="dataset", values="value")[datasets].dropna()
        out[m] = wide.to_numpy(dtype=float)
    return out
