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
    ax.xaxis.set_major_formatter(_si_formatter())  # 100k, 1.00M: no run-together six-digit ticks
    if marks:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


DIAGNOSTIC_PANELS = (
    ("diag_model_error_ratio", "model error: policy's states / data"),
    ("diag_u_ratio", "U: policy's states / data"),
    ("diag_u_error_spearman_policy", "Spearman(U, model error)\non the policy's states"),  # 2 lines: no overlap
    ("diag_return_gap", "learned return: model − env"),
)
"""The panels of ``diagnostics_grid``: (metrics.csv column, y label); see ``docirl.irl.diagnostics``."""


def diagnostics_grid(curves: dict, datasets: Sequence[str], methods: Sequence[str]):
    """One row per dataset, one column per ``DIAGNOSTIC_PANELS`` entry: every seed as a thin line,
    the mean thick, each method in its ``method_style``. ``curves[(dataset, method, column)] = (iterations [T],
    values [S, T])`` (``docirl.experiments.report.learning_curve``); empty entries are skipped. The ratio
    panels have a dashed line at 1 (on-data level) and a log y axis."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(datasets), len(DIAGNOSTIC_PANELS), squeeze=False,
                             figsize=(4.6 * len(DIAGNOSTIC_PANELS), 3.2 * len(datasets)))
    for r, ds in enumerate(datasets):
        for c, (column, ylabel) in enumerate(DIAGNOSTIC_PANELS):
            ax = axes[r][c]
            for m in methods:
                it, values = curves.get((ds, m, column), (np.zeros(0), np.zeros((0, 0))))
                if values.size == 0:
                    continue
                style = method_style(m)
                for v in values:
                    ax.plot(it, v, color=style["color"], ls=style["ls"], lw=0.7, alpha=0.5)
                ax.plot(it, values.mean(0), color=style["color"], ls=style["ls"], lw=2, label=m)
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


# ----------------------------------------------------------------------------------------------
# One colour (and dash pattern) per method, the same in every figure
# ----------------------------------------------------------------------------------------------

COLOURBLIND = ("#0173b2", "#de8f05", "#029e73", "#d55e00", "#cc78bc", "#ca9161", "#fbafe4", "#949494",
               "#ece133", "#56b4e9")
"""Seaborn's ``colorblind`` palette (C0..C9). C1 and C3 both read as orange: never both in one figure."""

METHOD_STYLES: dict[str, dict] = {
    # dynamics models: the colour of the method built on each (ML-IRL: the ensemble, Ours: the DDM)
    "ensemble": {"color": COLOURBLIND[0], "ls": "-"},
    "ddm": {"color": COLOURBLIND[2], "ls": "-"},
    "ddm-next": {"color": COLOURBLIND[2], "ls": "--"},
    "ddm-plain": {"color": COLOURBLIND[2], "ls": "-."},  # Table I's other DDMs (docirl.dynamics.table1)
    "score-ve": {"color": COLOURBLIND[3], "ls": "-"},
    "score-vp": {"color": COLOURBLIND[6], "ls": "-"},
    "score-subvp": {"color": COLOURBLIND[8], "ls": "-"},
    "ddm-seeds": {"color": COLOURBLIND[2], "ls": ":"},  # the seed-ensemble variant (docirl.dynamics.ddm_seeds)
    # IRL methods (docirl.irl.methods); the literal TSR orientation is dashed
    "bc": {"color": "0.45", "ls": ":"},
    "mlirl": {"color": COLOURBLIND[0], "ls": "-"},
    "mlirl+bc": {"color": COLOURBLIND[9], "ls": "-"},
    "mlirl+ddm": {"color": COLOURBLIND[4], "ls": "-"},
    "mlirl+ddm-nopenalty": {"color": COLOURBLIND[4], "ls": "--"},
    "clare": {"color": COLOURBLIND[1], "ls": "-"},
    "clare+ddm": {"color": COLOURBLIND[5], "ls": "-"},
    "clare+ddm+tsr-stability": {"color": COLOURBLIND[7], "ls": "-"},
    "clare+ddm+tsr-literal": {"color": COLOURBLIND[7], "ls": "--"},
    "ours-stability": {"color": COLOURBLIND[2], "ls": "-"},
    "ours-literal": {"color": COLOURBLIND[2], "ls": "--"},
    "ours-seeds": {"color": COLOURBLIND[2], "ls": ":"},
    "ours-seeds-epistemic": {"color": COLOURBLIND[6], "ls": ":"},
}
"""Method (or dynamics-model kind) name -> matplotlib ``color`` and ``ls``; ``method_style`` also
takes the table labels (``docirl.experiments.report.TABLE2_METHODS`` / ``TABLE3_ROWS``, ``MODEL_LABELS``)."""

MODEL_LABELS = {"ddm": "Diffusion (DDM)", "ensemble": "Ensemble"}
"""Dynamics-model kind -> the label of Table I and Fig. 2-3."""

REFERENCE_STYLES = {"random policy": {"color": "0.45", "ls": ":"},
                    "behaviour data": {"color": "k", "ls": "-."},
                    "expert": {"color": "k", "ls": "--"}}
"""Reference returns drawn as horizontal lines in the return figures."""

PROBE_COLOURS = {"data": "k", "random_actions": COLOURBLIND[3], "perturbed_states": COLOURBLIND[4],
                 "other_policy": COLOURBLIND[9]}
"""Input probes of notebooks 03-04 (``docirl.dynamics.analysis.probe_inputs``); not methods."""


def _label_to_method() -> dict[str, str]:
    from docirl.irl.methods import TABLE2_METHODS, TABLE3_ROWS

    return {**{v: k for k, v in MODEL_LABELS.items()}, **TABLE2_METHODS, **TABLE3_ROWS}


def method_style(method: str) -> dict:
    """``{"color", "ls"}`` of a method name (``mlirl``, ``ours-stability``, ``ddm``, ...) or of its
    table label (``"Off. ML-IRL"``, ``"Ours (+BC)"``, ``"Diffusion (DDM)"``, ...). Unknown names
    raise, so no figure invents a colour of its own."""
    if method in METHOD_STYLES:
        return dict(METHOD_STYLES[method])
    name = _label_to_method().get(method)
    if name is None or name not in METHOD_STYLES:
        raise KeyError(f"method_style: no colour for method {method!r}; known names {sorted(METHOD_STYLES)} "
                       f"and labels {sorted(_label_to_method())}")
    return dict(METHOD_STYLES[name])


def _short_dataset(name: str) -> str:
    """'hopper-medium-v2' -> 'hopper\\nmedium-v2' (tick labels that do not overlap)."""
    task, _, rest = name.partition("-")
    return f"{task}\n{rest}" if rest else task


def _si(value: float, digits: int = 0) -> str:
    """710_000 -> '710k', 1_234_000 -> '1.23M' (tick and bar labels without a '1e6' offset)."""
    a = abs(value)
    if a >= 1e6:
        return f"{value / 1e6:.{max(digits, 2)}f}M"
    if a >= 1e3:
        return f"{value / 1e3:.{digits}f}k"
    return f"{value:.{digits}f}"


def seed_lines(ax, x, values, method: str, label: str, seeds: Optional[Sequence[int]] = None,
               final_marker: bool = False) -> bool:
    """One thin line per seed (labelled 's<k>' at its end) and their mean thick, in ``method``'s
    style; ``values`` [S, T] on ``x`` [T]. ``final_marker`` puts a dot on the mean's last point.
    Returns whether thin per-seed lines were drawn (more than one seed)."""
    values = np.atleast_2d(np.asarray(values, dtype=float))
    x = np.asarray(x, dtype=float)
    if values.size == 0:
        return False
    style = method_style(method)
    seeds = list(range(len(values))) if seeds is None else list(seeds)
    if len(values) > 1:
        for s, v in zip(seeds, values):
            ax.plot(x, v, color=style["color"], ls=style["ls"], lw=0.8, alpha=0.55)
            ax.annotate(f"s{s}", (x[-1], v[-1]), xytext=(3, 0), textcoords="offset points", fontsize=7,
                        color=style["color"], va="center")
    mean = values.mean(0)
    ax.plot(x, mean, color=style["color"], ls=style["ls"], lw=2.2,
            label=f"{label} (mean of {len(values)} seeds)" if len(values) > 1 else f"{label} (1 seed)")
    if final_marker:
        ax.plot(x[-1:], mean[-1:], "o", color=style["color"], ms=6, zorder=4)
    return len(values) > 1


def log_ticks(ax, axis: str = "x", suffix: str = "", decades: Optional[float] = None) -> None:
    """A log-scaled axis with plain tick labels at 1, 2, 5 × 10^k ('0.2', '1', '50', plus
    ``suffix``) instead of '2×10⁻¹' labels that overlap; denser (1, 1.5, 2, 3, 5, 7) when the data
    span fewer than one ``decades``, powers of ten only beyond 2.5. ``decades`` defaults to the
    span of the axis's limits once it is log-scaled (call it after drawing)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    target = ax.xaxis if axis == "x" else ax.yaxis
    (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    if decades is None:
        lo, hi = ax.get_xlim() if axis == "x" else ax.get_ylim()
        decades = float(np.log10(hi / lo)) if lo > 0 and hi > lo else 2.0
    subs = (1.0, 1.5, 2.0, 3.0, 5.0, 7.0) if decades < 1 else (1.0, 2.0, 5.0) if decades < 2.5 else (1.0,)
    target.set_major_locator(LogLocator(base=10, subs=subs))
    target.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}{suffix}"))
    target.set_minor_formatter(NullFormatter())


def _legend_below(fig, axes, ncol: int = 3, extra: Sequence = ()):
    """One legend for the figure, below the axes (never over the data), from the first axes that
    has labelled artists, plus ``extra`` (handle, label) pairs."""
    handles, labels = [], []
    for ax in np.ravel(axes):
        h, l = ax.get_legend_handles_labels()
        for hh, ll in zip(h, l):
            if ll not in labels:
                handles.append(hh)
                labels.append(ll)
    for hh, ll in extra:
        handles.append(hh)
        labels.append(ll)
    if not handles:
        return None
    return fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=min(ncol, len(handles)),
                      fontsize=9, frameon=False)


def _seed_proxy():
    from matplotlib.lines import Line2D

    return Line2D([], [], color="0.4", lw=0.8, alpha=0.7), "thin line: one seed (s<k>)"


def _footnote(fig, text: str, legend=None) -> None:
    """A note under the figure, below ``legend`` when given: what is counted, how the points were
    evaluated. Call after the layout is final (the legend's position is measured)."""
    y = 0.0
    if legend is not None:
        fig.canvas.draw()
        y = legend.get_window_extent().transformed(fig.transFigure.inverted()).y0
    fig.text(0.5, y - 0.02, text, ha="center", va="top", fontsize=8, color="0.25", wrap=True)


# ----------------------------------------------------------------------------------------------
# Notebook 02: Fig. 2 and Fig. 3
# ----------------------------------------------------------------------------------------------

PARAMETER_SERIES = {
    "ddm": ("DDM, as stored: μ and σ of every Bayesian weight", "ddm"),
    "ddm_means": ("DDM, weight means only (a non-Bayesian copy)", "ddm"),
    "ensemble": ("Ensemble, all 7 members", "ensemble"),
}
"""Columns of ``parameter_figure``'s table -> (legend label, method whose colour it takes)."""


def parameter_figure(counts, title: str = "Model size (paper Fig. 2)"):
    """Grouped bars of parameter counts per dataset, each bar labelled with its value.

    ``counts``: DataFrame indexed by dataset with the columns of ``PARAMETER_SERIES`` (any subset);
    ``ddm_means`` is drawn hatched in the DDM's colour. The footnote says what a Bayesian layer counts."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    columns = [c for c in PARAMETER_SERIES if c in counts.columns]
    if not columns:
        raise ValueError(f"parameter_figure: counts needs one of the columns {list(PARAMETER_SERIES)}, "
                         f"got {list(counts.columns)}")
    n, k = len(counts), len(columns)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.9 * n + 2), 4.0))
    width = 0.8 / k
    x = np.arange(n)
    for j, col in enumerate(columns):
        label, method = PARAMETER_SERIES[col]
        bars = ax.bar(x + (j - (k - 1) / 2) * width, counts[col].to_numpy(float), width * 0.95,
                      color=method_style(method)["color"], hatch="//" if col == "ddm_means" else None,
                      alpha=0.55 if col == "ddm_means" else 1.0, edgecolor="white", label=label)
        ax.bar_label(bars, labels=[_si(v) for v in counts[col]], fontsize=8, padding=2)
    ax.set_xticks(x, [_short_dataset(str(d)) for d in counts.index])
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: _si(v) if v else "0"))
    ax.set(ylabel="trainable parameters (count)", title=title)
    ax.set_ylim(0, float(np.nanmax(counts[columns].to_numpy(float))) * 1.15)
    ax.grid(axis="x", visible=False)
    fig.subplots_adjust(bottom=0.2)
    legend = _legend_below(fig, ax, ncol=1)
    _footnote(fig, "A Bayesian layer (Bayes by backprop) stores a posterior mean μ and a scale ρ (σ = softplus(ρ)) "
                   "for every weight and bias, so it counts 2 numbers per weight; LayerNorm gains and biases count once; "
                   "the DDM's EMA copy is not counted. The ensemble counts all 7 members (5 elites are used) "
                   "and its learnable log-variance bounds.", legend)
    return fig


def convergence_figure(histories: dict, datasets: Sequence[str], kinds: Sequence[str],
                       ylabel: str = "held-out Pearson r of Δs (dimensionless)", labels: Optional[dict] = None):
    """Paper Fig. 3: held-out accuracy against training steps, one panel per dataset, every seed a
    thin labelled line, the mean thick. ``histories[(dataset, kind)] = (steps [T], values [S, T],
    seeds)`` (``docirl.experiments.report_inputs.fit_histories``); missing entries are skipped.
    ``labels``: kind -> legend label (default ``MODEL_LABELS``, else the kind)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(datasets), figsize=(4.6 * len(datasets), 3.6), squeeze=False)
    thin = False
    for ax, ds in zip(axes[0], datasets):
        for kind in kinds:
            if (ds, kind) not in histories:
                continue
            steps, values, seeds = histories[ds, kind]
            thin |= seed_lines(ax, steps, values, kind, (labels or MODEL_LABELS).get(kind, kind), seeds)
        ax.set(title=ds, xlabel="training steps (gradient updates)", ylabel=ylabel if ax is axes[0][0] else "")
        ax.xaxis.set_major_formatter(_si_formatter())
    _legend_below(fig, axes, ncol=3, extra=[_seed_proxy()] if thin else [])
    fig.tight_layout()
    return fig


def _si_formatter():
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda v, _: _si(v) if v else "0")


# ----------------------------------------------------------------------------------------------
# Notebooks 05-06: learning curves
# ----------------------------------------------------------------------------------------------

def learning_curves_figure(curves: dict, datasets: Sequence[str], methods: dict, references: Optional[dict] = None,
                           note: str = "", ylabel: str = "real return (true reward)"):
    """Real return against IRL iterations, one panel per dataset: each seed a thin labelled line,
    the mean thick, its last point (the run's final evaluation, the table's number) a dot, and
    horizontal reference lines.

    ``curves[(dataset, label)] = (iterations [T], values [S, T], seeds)`` (``docirl.experiments.report_inputs.
    curves_with_final``); ``methods``: label -> method name (for the colour); ``references[dataset]``:
    name (a key of ``REFERENCE_STYLES``) -> return; ``note``: the footnote."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.ticker import MaxNLocator

    fig, axes = plt.subplots(1, len(datasets), figsize=(5.2 * len(datasets), 3.8), squeeze=False)
    thin = False
    for ax, ds in zip(axes[0], datasets):
        drawn = False
        for label, method in methods.items():
            it, values, seeds = curves.get((ds, label), (np.zeros(0), np.zeros((0, 0)), []))
            if np.size(values):
                thin |= seed_lines(ax, it, values, method, label, seeds, final_marker=True)
                drawn = True
        for name, value in ((references or {}).get(ds) or {}).items():
            if value is not None and np.isfinite(value):
                ax.axhline(value, lw=1.1, **REFERENCE_STYLES[name], label=f"{name} (value in the panel)")
                ax.annotate(f"{name}: {value:.0f}", (0.0, value), xycoords=("axes fraction", "data"),
                            xytext=(3, 2), textcoords="offset points", ha="left", va="bottom", fontsize=7,
                            color=REFERENCE_STYLES[name]["color"],
                            bbox=dict(boxstyle="square,pad=0.1", fc="white", ec="none", alpha=0.75))
        if not drawn:
            ax.text(0.5, 0.5, "no finished runs", transform=ax.transAxes, ha="center", color="0.4")
        ax.set(title=ds, xlabel="IRL iteration", ylabel=ylabel if ax is axes[0][0] else "")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    dot = Line2D([], [], marker="o", ls="", color="0.3", ms=6)
    fig.tight_layout()
    legend = _legend_below(fig, axes, ncol=3, extra=([_seed_proxy()] if thin else [])
                           + [(dot, "final evaluation (the table's value)")])
    if note:
        _footnote(fig, note, legend)
    return fig


# ----------------------------------------------------------------------------------------------
# Notebook 03: uncertainty on and off the data
# ----------------------------------------------------------------------------------------------

def probe_histograms(measured: dict, panels: Sequence[tuple], probes: Sequence[str], title: str = ""):
    """Histograms of uncertainty terms per input probe, each divided by its own median on the
    held-out data, so every panel has the same dimensionless log x axis (1 = typical on-data value)
    whatever the term's native units. ``measured[kind][probe]["terms"][term]`` (``probe_uncertainties``);
    ``panels``: (kind, term, title, native unit) tuples. The on-data median (native units) is printed
    in each panel."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(4.4 * len(panels), 3.6), squeeze=False)
    for ax, (kind, term, name, unit) in zip(axes[0], panels):
        base = float(np.median(measured[kind]["data"]["terms"][term]))
        ratios = {p: np.asarray(measured[kind][p]["terms"][term], float) / base for p in probes if p in measured[kind]}
        finite = np.concatenate([r[np.isfinite(r) & (r > 0)] for r in ratios.values()])
        if base <= 0 or finite.size == 0:
            ax.text(0.5, 0.5, "constant or zero on the data", transform=ax.transAxes, ha="center")
        else:
            bins = np.logspace(np.log10(finite.min()), np.log10(finite.max()) + 1e-9, 40)
            for p, r in ratios.items():
                ax.hist(r[r > 0], bins=bins, histtype="step", lw=1.6, color=PROBE_COLOURS.get(p, "0.5"),
                        label=p.replace("_", " "))
            log_ticks(ax, "x", suffix="×", decades=float(np.log10(finite.max() / finite.min())))
            ax.axvline(1.0, color="0.5", lw=0.8, ls=":")
            ax.text(0.02, 0.97, f"on-data median\n= {base:.3g} {unit}", transform=ax.transAxes, va="top",
                    fontsize=8, color="0.25")
        ax.set(title=name, xlabel="value / its on-data median (log scale, no unit)",
               ylabel="inputs per bin (count)" if ax is axes[0][0] else "")
    if title:
        fig.suptitle(title)
    _legend_below(fig, axes, ncol=4)
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------------------------
# Notebook 01: diffusion coefficients
# ----------------------------------------------------------------------------------------------

def g2_figure(t, schedules: dict, claimed: Optional[dict] = None):
    """g(t)² of each SDE on a log axis, with a horizontal line per claimed bound (e.g. Theorem 4's
    g² ≤ 1 for sub-VP) and the span of t where that SDE's g² exceeds it shaded.
    ``schedules``: name -> g²(t) [T]; ``claimed``: SDE name -> (bound, label)."""
    import matplotlib.pyplot as plt

    t = np.asarray(t, dtype=float)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    colours = {name: COLOURBLIND[i] for i, name in enumerate(schedules)}
    for name, g2 in schedules.items():
        ax.plot(t, np.asarray(g2, float), color=colours[name], lw=1.8, label=name)
    for name, (bound, label) in (claimed or {}).items():
        g2 = np.asarray(schedules[name], float)
        ax.axhline(bound, color="k", ls="--", lw=1.0, label=label)
        over = g2 > bound
        if over.any():
            t0 = t[over.argmax()]
            ax.axvspan(t0, t[-1], color=colours[name], alpha=0.12,
                       label=f"{name}: g² > {bound:g} for t > {t0:.2f} (max {g2.max():.1f})")
    ax.set(yscale="log", xlabel="diffusion time t (dimensionless, T = 1)",
           ylabel="g(t)² (state units² per unit t)", title="Diffusion coefficient squared (Eq. 1, 6)")
    _legend_below(fig, ax, ncol=2)
    fig.tight_layout()
    return fig
