"""One visual style for every figure, and the figure functions the notebooks call."""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np


def set_style() -> None:
    """Seaborn's paper context with a colour-blind palette; call once per notebook."""
    import matplotlib
    import seaborn as sns

    sns.set_theme(context="paper", style="whitegrid", palette="colorblind", font_scale=1.2)
    matplotlib.rcParams.update({"figure.dpi": 100, "savefig.dpi": 150, "figure.figsize": (6, 3.6),
                                "pdf.fonttype": 42})


def return_histogram(returns: np.ndarray, title: str, reference: Optional[dict] = None, bins: int = 30):
    """Histogram of trajectory returns, with vertical lines at named reference returns."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.hist(returns, bins=min(bins, max(len(returns), 1)), color="C0", alpha=0.8)
    # a colour and a dash pattern each; colours far apart in the colour-blind palette (C1 / C3 are
    # both orange there)
    styles, colours = ("--", ":", "-.", (0, (5, 1, 1, 1))), ("C1", "C2", "C4", "C7")
    for i, (name, value) in enumerate((reference or {}).items()):
        ax.axvline(value, color=colours[i % len(colours)], ls=styles[i % len(styles)], lw=1.6,
                   label=f"{name}: {value:.0f}")
    ax.set(xlabel="trajectory return (true reward, evaluation only)", ylabel="trajectories", title=title)
    if reference:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def state_statistics_plot(mean: np.ndarray, std: np.ndarray, title: str):
    """Per-dimension mean ± std of the observations."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(6, 0.35 * len(mean)), 3.4))
    dims = np.arange(len(mean))
    ax.errorbar(dims, mean, yerr=std, fmt="o", ms=3, capsize=2)
    ax.set(xlabel="observation dimension", ylabel="mean ± std", title=title)
    ax.set_xticks(dims)
    fig.tight_layout()
    return fig


def learning_curve(steps: Sequence[float], mean: Sequence[float], std: Sequence[float], title: str,
                   marks: Optional[dict] = None, xlabel: str = "environment steps",
                   ylabel: str = "deterministic return"):
    """A mean ± std curve, with named points (e.g. the selected medium / expert checkpoints)."""
    import matplotlib.pyplot as plt

    steps, mean, std = map(np.asarray, (steps, mean, std))
    fig, ax = plt.subplots()
    ax.plot(steps, mean, color="C0")
    ax.fill_between(steps, mean - std, mean + std, color="C0", alpha=0.25)
    for i, (name, (x, y)) in enumerate((marks or {}).items()):
        ax.scatter([x], [y], color=f"C{i + 1}", zorder=3, label=f"{name}: {y:.0f} @ {x:,.0f}")
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    if marks:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


DIAGNOSTIC_PANELS = (
    ("diag_model_error_ratio", "model error: policy's states / data"),
    ("diag_u_ratio", "U: policy's states / data"),
    ("diag_return_gap", "learned return: model − env"),
)
"""The panels of ``diagnostics_grid``: (metrics.csv column, y label); see ``docirl.irl.diagnostics``."""


def diagnostics_grid(curves: dict, datasets: Sequence[str], methods: Sequence[str]):
    """One row per dataset, one column per ``DIAGNOSTIC_PANELS`` entry: every seed as a thin line,
    the mean thick, a colour per method. ``curves[(dataset, method, column)] = (iterations [T],
    values [S, T])`` (``docirl.experiments.report.learning_curve``); empty entries are skipped. The ratio
    panels have a dashed line at 1 (on-data level) and a log y axis."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(datasets), len(DIAGNOSTIC_PANELS), squeeze=False,
                             figsize=(4.6 * len(DIAGNOSTIC_PANELS), 3.2 * len(datasets)))
    for r, ds in enumerate(datasets):
        for c, (column, ylabel) in enumerate(DIAGNOSTIC_PANELS):
            ax = axes[r][c]
            for i, m in enumerate(methods):
                it, values = curves.get((ds, m, column), (np.zeros(0), np.zeros((0, 0))))
                if values.size == 0:
                    continue
                for v in values:
                    ax.plot(it, v, color=f"C{i}", lw=0.7, alpha=0.5)
                ax.plot(it, values.mean(0), color=f"C{i}", lw=2, label=m)
            if column.endswith("_ratio"):
                ax.axhline(1.0, color="k", ls="--", lw=0.8)
                if ax.lines and all((np.asarray(line.get_ydata(), float) > 0).all() for line in ax.lines):
                    ax.set_yscale("log")
            else:
                ax.axhline(0.0, color="k", ls="--", lw=0.8)
            ax.set(title=f"{ds}", xlabel="IRL iteration", ylabel=ylabel)
            if r == 0 and c == 0 and ax.lines:
                ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
