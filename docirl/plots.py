"""One visual style for every figure, and the figure functions the notebooks call."""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from docirl.config import Budget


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
    ("diag_model_error_ratio", "model error:\npolicy's states / data"),
    ("diag_u_ratio", "the method's own U:\npolicy's states / data"),
    ("diag_u_error_spearman_policy", "Spearman(U, model error)\non the policy's states"),  # 2 lines: no overlap
    ("diag_return_gap", "learned return:\nmodel − env (r_θ units)"),
)
"""The panels of ``diagnostics_grid``: (metrics.csv column, y label); see ``docirl.measure.diagnostics``."""

U_QUANTITIES = {"mopo_max_sigma": "ensemble maxᵢ ‖σᵢ‖ (MOPO)", "ensemble_std": "ensemble std",
                "ensemble_var": "ensemble variance"}
"""Ensemble penalty kind (``docirl.irl.penalty.ENSEMBLE_KINDS``) -> how ``u_quantity`` names it."""


def u_quantity(method: str, dataset: str, budget: "Budget") -> Optional[str]:
    """What the diagnostics' U of ``method`` (a name or table label) is on ``dataset``: the
    uncertainty the method itself uses (its Bellman penalty's, else CLARE's weight uncertainty, as
    ``docirl.measure.diagnostics`` measures it), e.g. ``"ensemble std"`` or ``"DDM aleatoric +
    epistemic"``; None for a method without one (BC, the no-penalty control)."""
    from types import SimpleNamespace

    from docirl.measure.diagnostics import _u_config
    from docirl.paper.methods import method_config

    mc = method_config(_label_to_method().get(method, method), dataset, budget)
    if not hasattr(mc.learner, "penalty"):
        return None
    config = _u_config(SimpleNamespace(config=mc.learner))
    if config is None or config.kind == "none":
        return None
    if config.kind == "ddm":
        model = "3 DDMs" if mc.spec.model_kind == "ddm_seeds" else "DDM"
        return f"{model} {' + '.join(config.u_keys)}"
    return U_QUANTITIES.get(config.kind, config.kind)


def diagnostics_grid(curves: dict, datasets: Sequence[str], methods: Sequence[str],
                     u_labels: Optional[dict] = None):
    """The ``DIAGNOSTIC_PANELS`` of every dataset (one row per dataset; a 2 × 2 block for a single
    one): every seed as a thin line, the mean thick, each method in its ``method_style``.
    ``curves[(dataset, method, column)] = (iterations [T], values [S, T])``
    (``docirl.experiments.report.learning_curve``); empty entries are skipped. The ratio panels have a
    dashed line at 1 (on-data level) and a log y axis.

    Each method's U is its own quantity, so beside every dataset's panels a legend names, per method,
    what U is on that dataset: ``u_labels[(dataset, method)]`` (``u_quantity``; None: the method has
    no U; a method without an entry is listed by name only)."""
    import matplotlib.pyplot as plt

    u_labels = u_labels or {}
    n_panels, legend_width = len(DIAGNOSTIC_PANELS), 3.6
    if len(datasets) == 1:
        fig, grid = plt.subplots(2, 2, figsize=(2 * 4.0 + legend_width, 2 * 3.0), squeeze=False)
        blocks = [list(grid.ravel())]
    else:
        fig, grid = plt.subplots(len(datasets), n_panels, squeeze=False,
                                 figsize=(3.4 * n_panels + legend_width, 2.9 * len(datasets) + 0.3))
        blocks = [list(row) for row in grid]
    legends = []
    for ds, block in zip(datasets, blocks):
        handles = {}
        for ax, (column, ylabel) in zip(block, DIAGNOSTIC_PANELS):
            for m in methods:
                it, values = curves.get((ds, m, column), (np.zeros(0), np.zeros((0, 0))))
                if values.size == 0:
                    continue
                style = method_style(m)
                for v in values:
                    ax.plot(it, v, color=style["color"], ls=style["ls"], lw=0.7, alpha=0.5)
                handles[m] = ax.plot(it, values.mean(0), color=style["color"], ls=style["ls"], lw=2)[0]
            if column.endswith("_ratio"):
                ax.axhline(1.0, color="k", ls="--", lw=0.8)
                if ax.lines and all((np.asarray(line.get_ydata(), float) > 0).all() for line in ax.lines):
                    log_ticks(ax, "y", suffix="×")
            else:
                ax.axhline(0.0, color="k", ls="--", lw=0.8)
            ax.set(title=ds, xlabel="IRL iteration", ylabel=ylabel)
            ax.xaxis.set_major_locator(_integer_locator())
        labels = []
        for m in handles:
            if (ds, m) not in u_labels:
                labels.append(m)
            else:
                labels.append(f"{m}\n  U = {u_labels[ds, m]}" if u_labels[ds, m] else f"{m}\n  (no U)")
        legends.append((list(handles.values()), labels))
    fig.tight_layout(rect=(0, 0, 1 - legend_width / fig.get_figwidth(), 1))
    for k, (ds, block, (handles, labels)) in enumerate(zip(datasets, blocks, legends)):
        if not handles:
            continue
        boxes = [ax.get_position() for ax in block]
        x = max(b.x1 for b in boxes) + 0.012
        y = (min(b.y0 for b in boxes) + max(b.y1 for b in boxes)) / 2
        fig.legend(handles, labels, loc="center left", bbox_to_anchor=(x, y), fontsize=9, frameon=False,
                   title=f"{ds}\n(thick: mean over seeds; thin: one seed)" if k == 0 else ds, title_fontsize=9,
                   alignment="left")
    return fig


def _integer_locator():
    from matplotlib.ticker import MaxNLocator

    return MaxNLocator(nbins=5, integer=True)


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
    # Table I's other DDMs (docirl.measure.table1): a colour each, none shared with the ensemble or
    # the Bayesian DDM (Fig. 3 draws all six together); the ScoreSDE family dash-dotted
    "ddm-plain": {"color": COLOURBLIND[4], "ls": "--"},
    "score-ve": {"color": COLOURBLIND[1], "ls": "-."},
    "score-vp": {"color": COLOURBLIND[5], "ls": "-."},
    "score-subvp": {"color": COLOURBLIND[9], "ls": "-."},
    "ddm-seeds": {"color": COLOURBLIND[2], "ls": ":"},  # the seed-ensemble variant (docirl.dynamics.ddm_seeds)
    # IRL methods (docirl.irl.methods); the literal TSR orientation is dashed
    "bc": {"color": "0.45", "ls": ":"},
    "mlirl": {"color": COLOURBLIND[0], "ls": "-"},
    "mlirl+bc": {"color": COLOURBLIND[9], "ls": "-"},
    "mlirl+bc-nopenalty": {"color": COLOURBLIND[9], "ls": "--"},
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
"""Input probes of notebooks 03-04 (``docirl.measure.analysis.probe_inputs``); not methods."""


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
               final_marker: bool = False, spread: str = "lines", count_in_label: bool = True) -> bool:
    """The mean over seeds thick, in ``method``'s style, and the seeds' spread: ``spread="lines"``
    one thin line per seed, labelled 's<k>' at its end (``place_end_labels`` sets the labels apart
    once the axes is complete), ``"band"`` the seed range (min to max) shaded. ``values`` [S, T]
    on ``x`` [T]; ``final_marker`` puts a dot on the mean's last point; ``count_in_label`` appends
    "(mean of n seeds)" / "(1 seed)" to the legend label (off when the figure says it once).
    Returns whether a spread was drawn (more than one seed)."""
    if spread not in ("lines", "band"):
        raise ValueError(f"seed_lines: spread must be 'lines' or 'band', got {spread!r}")
    values = np.atleast_2d(np.asarray(values, dtype=float))
    x = np.asarray(x, dtype=float)
    if values.size == 0:
        return False
    style = method_style(method)
    seeds = list(range(len(values))) if seeds is None else list(seeds)
    if len(values) > 1 and spread == "band":
        ax.fill_between(x, np.nanmin(values, 0), np.nanmax(values, 0), color=style["color"], alpha=0.18, lw=0)
    elif len(values) > 1:
        pending = ax.__dict__.setdefault("_docirl_end_labels", [])
        for s, v in zip(seeds, values):
            ax.plot(x, v, color=style["color"], ls=style["ls"], lw=0.8, alpha=0.55)
            pending.append((x[-1], v[-1], int(s), style["color"]))
    mean = values.mean(0)
    if count_in_label:
        label = f"{label} (mean of {len(values)} seeds)" if len(values) > 1 else f"{label} (1 seed)"
    ax.plot(x, mean, color=style["color"], ls=style["ls"], lw=2.2, label=label)
    if final_marker:
        ax.plot(x[-1:], mean[-1:], "o", color=style["color"], ms=6, zorder=4)
    return len(values) > 1


def place_end_labels(ax, gap_pt: float = 8.5, fontsize: float = 7.0) -> None:
    """Write the 's<k>' labels ``seed_lines`` left at the ends of the axes' seed lines so that no two
    overlap: the seeds of one colour whose ends lie closer than ``gap_pt`` share one label
    ('s0,1,2'); the labels are then pushed apart vertically to at least ``gap_pt`` (points), each
    joined to its line end by a thin leader when moved. Call after the figure's layout is final
    (positions are measured on the page); the x axis gains a margin on the right for the labels."""
    pending = ax.__dict__.pop("_docirl_end_labels", [])
    pending = [p for p in pending if np.isfinite(p[0]) and np.isfinite(p[1])]
    if not pending:
        return
    lo, hi = ax.get_xlim()
    ticks = [t for t in ax.get_xticks() if lo <= t <= hi]  # the data's ticks, not the margin's
    ax.set_xlim(lo, hi + 0.1 * (hi - lo))
    ax.set_xticks(ticks)
    px_per_pt = ax.figure.dpi / 72.0
    to_px = ax.transData.transform
    items = []  # [y in pixels, x, y, text, colour]
    for colour in dict.fromkeys(p[3] for p in pending):
        ends = sorted((to_px((x, y))[1], x, y, s) for x, y, s, c in pending if c == colour)
        clusters: list[list] = []
        for end in ends:
            if clusters and end[0] - clusters[-1][-1][0] < gap_pt * px_per_pt:
                clusters[-1].append(end)
            else:
                clusters.append([end])
        for cluster in clusters:
            _, x, y, _ = cluster[len(cluster) // 2]
            seeds = sorted(c[3] for c in cluster)
            items.append([float(np.mean([c[0] for c in cluster])), x, y, "s" + ",".join(map(str, seeds)), colour])
    items.sort(key=lambda i: i[0])
    placed = _spread_apart([i[0] for i in items], gap_pt * px_per_pt)
    for (y_px, x, y, text, colour), p in zip(items, placed):
        dy = (p - y_px) / px_per_pt
        leader = dict(arrowstyle="-", color=colour, lw=0.5, shrinkA=0, shrinkB=1) if abs(dy) > 2 else None
        ax.annotate(text, (x, y), xytext=(6, dy), textcoords="offset points", fontsize=fontsize, color=colour,
                    va="center", ha="left", arrowprops=leader)


def _spread_apart(wanted: Sequence[float], gap: float) -> list[float]:
    """Positions as close as possible to the sorted ``wanted`` ones, at least ``gap`` apart: labels
    that would collide form a block, evenly spaced and centred on their wanted positions, and
    blocks that then collide merge."""
    blocks = [[float(w)] for w in wanted]

    def start(block):
        return float(np.mean(block)) - gap * (len(block) - 1) / 2

    merged = True
    while merged:
        merged = False
        for k in range(len(blocks) - 1):
            if start(blocks[k + 1]) < start(blocks[k]) + gap * len(blocks[k]):
                blocks[k:k + 2] = [blocks[k] + blocks[k + 1]]
                merged = True
                break
    return [start(block) + gap * j for block in blocks for j in range(len(block))]


def _seed_note(counts: Sequence[int], spread: str) -> str:
    """The legend title that says once how many seeds each thick line averages and what the spread is."""
    counts = sorted(set(int(c) for c in counts))
    if not counts:
        return ""
    if counts == [1]:
        return "one seed per line (no spread to show)"
    n = f"{counts[0]}" if len(counts) == 1 else f"{counts[0]}–{counts[-1]}"
    return (f"thick: mean of {n} seeds; " + ("band: the seeds' range (min–max)" if spread == "band"
                                               else "thin: one seed (s<k>)"))


def log_ticks(ax, axis: str = "x", suffix: str = "", decades: Optional[float] = None) -> None:
    """A log-scaled axis with plain tick labels at 1, 2, 5 × 10^k ('0.2', '1', '50', plus
    ``suffix``) instead of '2×10⁻¹' labels that overlap; denser (1, 1.5, 2, 3, 5, 7) when the data
    span fewer than one ``decades``, denser still (0.8, 0.9, 1, 1.2, 1.5, 2) under 0.4 of a decade,
    powers of ten only beyond 2.5. ``decades`` defaults to the span of the axis's limits once it is
    log-scaled (call it after drawing)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    target = ax.xaxis if axis == "x" else ax.yaxis
    (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    if decades is None:
        lo, hi = ax.get_xlim() if axis == "x" else ax.get_ylim()
        decades = float(np.log10(hi / lo)) if lo > 0 and hi > lo else 2.0
    if decades < 0.4:
        subs = (1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0)
    else:
        subs = (1.0, 1.5, 2.0, 3.0, 5.0, 7.0) if decades < 1 else (1.0, 2.0, 5.0) if decades < 2.5 else (1.0,)
    target.set_major_locator(LogLocator(base=10, subs=subs))
    target.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}{suffix}"))
    target.set_minor_formatter(NullFormatter())


def _legend_below(fig, axes, ncol: int = 3, extra: Sequence = (), title: str = "", fontsize: float = 9):
    """One legend for the figure, below the axes (never over the data), from every axes's labelled
    artists (each label once), plus ``extra`` (handle, label) pairs; ``title`` above the entries."""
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
                      fontsize=fontsize, frameon=False, title=title or None, title_fontsize=fontsize)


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


def _grid(n: int) -> tuple[int, int]:
    """(rows, columns) of ``n`` panels that keep a figure near a slide's shape: one row up to 3,
    then 2 or 3 columns."""
    if n <= 3:
        return 1, max(n, 1)
    cols = 2 if n == 4 else 3
    return -(-n // cols), cols


def convergence_figure(histories: dict, datasets: Sequence[str], kinds: Sequence[str],
                       ylabel: str = "held-out Pearson r of Δs\n(dimensionless)", labels: Optional[dict] = None):
    """Paper Fig. 3: held-out accuracy against training steps, one panel per dataset, every seed a
    thin line labelled at its end (labels set apart, ``place_end_labels``), the mean thick, each
    model in its own colour and dash pattern (``METHOD_STYLES``). ``histories[(dataset, kind)] =
    (steps [T], values [S, T], seeds)`` (``docirl.experiments.report_inputs.fit_histories``);
    missing entries are skipped. ``labels``: kind -> legend label (default ``MODEL_LABELS``, else
    the kind). The legend, below the panels, says once how many seeds a thick line averages."""
    import matplotlib.pyplot as plt

    rows, cols = _grid(len(datasets))
    fig, axes = plt.subplots(rows, cols, figsize=(max(4.8 * cols, 6.6), 3.5 * rows), squeeze=False)
    counts = []
    for ax, ds in zip(axes.ravel(), datasets):
        for kind in kinds:
            if (ds, kind) not in histories:
                continue
            steps, values, seeds = histories[ds, kind]
            seed_lines(ax, steps, values, kind, (labels or MODEL_LABELS).get(kind, kind), seeds, count_in_label=False)
            counts.append(len(np.atleast_2d(values)))
        ax.set(title=ds, xlabel="training steps (gradient updates)", ylabel=ylabel if ax in axes[:, 0] else "")
        ax.xaxis.set_major_formatter(_si_formatter())
    for ax in axes.ravel()[len(datasets):]:
        ax.axis("off")
    fig.tight_layout()
    for ax in axes.ravel():
        place_end_labels(ax)
    _legend_below(fig, axes, ncol=3, title=_seed_note(counts, "lines"))
    return fig


def _si_formatter():
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda v, _: _si(v) if v else "0")


# ----------------------------------------------------------------------------------------------
# Notebooks 05-06: learning curves
# ----------------------------------------------------------------------------------------------

def learning_curves_figure(curves: dict, datasets: Sequence[str], methods: dict, references: Optional[dict] = None,
                           note: str = "", ylabel: str = "real return (true reward)", spread: str = "lines"):
    """Real return against IRL iterations, one panel per dataset: the mean over seeds thick, its
    last point (the run's final evaluation, the table's number) a dot, the seeds' spread as
    ``seed_lines`` draws it (``spread="lines"``: a thin labelled line per seed; ``"band"``: the
    seed range shaded), and horizontal reference lines labelled with their value in the panel.

    ``curves[(dataset, label)] = (iterations [T], values [S, T], seeds)`` (``docirl.experiments.report_inputs.
    curves_with_final``); ``methods``: label -> method name (for the colour); ``references[dataset]``:
    name (a key of ``REFERENCE_STYLES``) -> return; ``note``: the footnote. The legend sits below
    the panels, its title saying once how many seeds the lines average."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.ticker import MaxNLocator

    rows, cols = _grid(len(datasets))
    width = max(5.2 * cols, 8.0) if len(methods) > 4 else 5.2 * cols
    fig, axes = plt.subplots(rows, cols, figsize=(width, 3.9 * rows), squeeze=False)
    counts = []
    for ax, ds in zip(axes.ravel(), datasets):
        drawn = False
        for label, method in methods.items():
            it, values, seeds = curves.get((ds, label), (np.zeros(0), np.zeros((0, 0)), []))
            if np.size(values):
                seed_lines(ax, it, values, method, label, seeds, final_marker=True, spread=spread, count_in_label=False)
                counts.append(len(np.atleast_2d(values)))
                drawn = True
        for name, value in ((references or {}).get(ds) or {}).items():
            if value is not None and np.isfinite(value):
                ax.axhline(value, lw=1.1, **REFERENCE_STYLES[name])  # named in the panel, not in the legend
                ax.annotate(f"{name}: {value:.0f}", (0.0, value), xycoords=("axes fraction", "data"),
                            xytext=(3, 2), textcoords="offset points", ha="left", va="bottom", fontsize=8,
                            color=REFERENCE_STYLES[name]["color"],
                            bbox=dict(boxstyle="square,pad=0.1", fc="white", ec="none", alpha=0.75))
        if not drawn:
            ax.text(0.5, 0.5, "no finished runs", transform=ax.transAxes, ha="center", color="0.4")
        ax.set(title=ds, xlabel="IRL iteration", ylabel=ylabel if ax in axes[:, 0] else "")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    for ax in axes.ravel()[len(datasets):]:
        ax.axis("off")
    dot = Line2D([], [], marker="o", ls="", color="0.3", ms=6)
    fig.tight_layout()
    for ax in axes.ravel():
        place_end_labels(ax)
    legend = _legend_below(fig, axes, ncol=3, extra=[(dot, "final evaluation (the table's value)")],
                           title=_seed_note(counts, spread))
    if note:
        _footnote(fig, note, legend)
    return fig


# ----------------------------------------------------------------------------------------------
# Notebook 03: uncertainty on and off the data
# ----------------------------------------------------------------------------------------------

def probe_histograms(measured: dict, panels: Sequence[tuple], probes: Sequence[str], title: str = "",
                     note: str = ""):
    """Histograms of uncertainty terms per input probe, each divided by its own median on the
    held-out data, so every panel has the same dimensionless log x axis (1 = typical on-data value)
    whatever the term's native units, and all panels share one x range and one set of bins.

    ``measured[kind][probe]["terms"][term]`` (``probe_uncertainties``); ``panels``: (kind, term,
    title, native unit) tuples, optionally with a fifth element ``(value, label)``: a ceiling the
    term cannot exceed, in native units, drawn as a dashed vertical line (e.g. the ensemble's
    clamped σ, where its values pile up). The on-data median (native units) is printed above each
    panel. Panels fill a grid of at most 3 columns; the slot after the last panel holds the legend
    and ``note``."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    slots = len(panels) + 1
    cols = min(3, slots)
    rows = -(-slots // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.3 * cols, 3.3 * rows + (0.5 if title else 0)), squeeze=False)
    flat = axes.ravel()
    bases, ratios = [], []
    for kind, term, *_ in panels:
        base = float(np.median(measured[kind]["data"]["terms"][term]))
        bases.append(base)
        ratios.append({p: np.asarray(measured[kind][p]["terms"][term], float) / base
                       for p in probes if p in measured[kind]} if base > 0 else {})
    positive = [r[np.isfinite(r) & (r > 0)] for rs in ratios for r in rs.values()]
    ceilings = [panel[4][0] / base for panel, base in zip(panels, bases) if len(panel) > 4 and base > 0
                and np.isfinite(panel[4][0]) and panel[4][0] > 0]  # inside the shared range, so drawn
    finite = np.concatenate(positive + [np.asarray(ceilings, float)]) if positive else np.zeros(0)
    bins = (np.logspace(np.log10(finite.min()), np.log10(finite.max()) + 1e-9, 60) if finite.size else None)
    ceiling_handle = None
    for ax, panel, base, rs in zip(flat, panels, bases, ratios):
        kind, term, name, unit = panel[:4]
        ceiling = panel[4] if len(panel) > 4 else None
        if base <= 0 or bins is None or not any(np.any(r > 0) for r in rs.values()):
            ax.text(0.5, 0.5, "constant or zero on the data", transform=ax.transAxes, ha="center")
        else:
            for p, r in rs.items():
                ax.hist(r[r > 0], bins=bins, histtype="step", lw=1.6, color=PROBE_COLOURS.get(p, "0.5"),
                        label=p.replace("_", " "))
            ax.axvline(1.0, color="0.5", lw=0.8, ls=":")
            if ceiling is not None and np.isfinite(ceiling[0]) and ceiling[0] > 0:
                ceiling_handle = ax.axvline(ceiling[0] / base, color="0.15", lw=1.2, ls="--", label=ceiling[1])
        ax.set_title(name, pad=16)
        ax.text(0.5, 1.01, f"on-data median = {base:.3g} {unit}", transform=ax.transAxes, ha="center", va="bottom",
                fontsize=8, color="0.3")
        ax.set(ylabel="inputs per bin (count)" if ax in axes[:, 0] else "")
        ax.set_xlabel("value / its on-data median (log scale, no unit)")
    if bins is not None:
        for ax in flat[:len(panels)]:
            ax.set_xlim(bins[0], bins[-1])
            log_ticks(ax, "x", suffix="×", decades=float(np.log10(bins[-1] / bins[0])))
    legend_ax = flat[len(panels)]
    for ax in flat[len(panels):]:
        ax.axis("off")
    handles = [Line2D([], [], color=PROBE_COLOURS.get(p, "0.5"), lw=1.6) for p in probes]
    labels = [p.replace("_", " ") for p in probes]
    handles.append(Line2D([], [], color="0.5", lw=0.8, ls=":"))
    labels.append("1×: the term's on-data median")
    if ceiling_handle is not None:
        handles.append(ceiling_handle)
        labels.append(ceiling_handle.get_label())
    legend_ax.legend(handles, labels, loc="upper left", fontsize=9, frameon=False, title="input probe",
                     title_fontsize=9, alignment="left")
    if note:
        import textwrap

        legend_ax.text(0.0, 0.0, textwrap.fill(note, 58), transform=legend_ax.transAxes, ha="left", va="bottom",
                       fontsize=8, color="0.25")
    if title:
        fig.suptitle(title)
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


def forward_variance_figure(t, curves: dict, monte_carlo: dict, n_paths: Optional[int] = None):
    """What the forward SDE adds to a point mass, one panel per SDE on a log y axis: the closed
    forms evaluated on the dense grid ``t`` (``curves[name] = {"analytic_var": [T], "integral_g2":
    [T]}``) as curves, and the Monte Carlo estimates (``monte_carlo[name]``: ``forward_sde_moments``'s
    ``times`` and ``var``) as points. ``n_paths`` names the Monte Carlo's number of paths in the legend."""
    import matplotlib.pyplot as plt

    t = np.asarray(t, dtype=float)
    fig, axes = plt.subplots(1, len(curves), figsize=(4.2 * len(curves), 3.6), squeeze=False)
    for ax, (name, curve) in zip(axes[0], curves.items()):
        ax.plot(t, np.asarray(curve["analytic_var"], float), color=COLOURBLIND[0], lw=2.6,
                label="Var[X_t], closed form")
        ax.plot(t, np.asarray(curve["integral_g2"], float), color=COLOURBLIND[1], ls="--", lw=1.6,
                label="∫₀ᵗ g(s)² ds, closed form (the bound)")  # on top: for VE the two coincide
        mc = monte_carlo[name]
        ax.plot(np.asarray(mc["times"], float), np.asarray(mc["var"], float), "o", color="k", ms=5, zorder=3,
                label="Monte Carlo" + (f" ({n_paths:,} paths)" if n_paths else ""))
        ax.set(title=name, xlabel="diffusion time t (dimensionless, T = 1)", yscale="log")
        ax.set_ylabel("variance of X_t, X_0 a point mass\n(units of X²)" if ax is axes[0][0] else "")
    fig.tight_layout()
    _legend_below(fig, axes, ncol=3, fontsize=9)
    return fig
