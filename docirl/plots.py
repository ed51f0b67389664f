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
    styles = ("--", ":", "-.", (0, (5, 1, 1, 1)))
    for i, (name, value) in enumerate((reference or {}).items()):  # a colour and a dash pattern each
        ax.axvline(value, color=f"C{i + 1}", ls=styles[i % len(styles)], lw=1.6, label=f"{name}: {value:.0f}")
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
