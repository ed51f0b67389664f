import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

from docirl import plots  # noqa: E402


def test_diagnostics_grid_draws_seeds_and_means_and_skips_missing_runs():
    it = np.array([1, 2, 3])
    curves = {("hopper-medium-v2", "mlirl", "diag_model_error_ratio"): (it, np.array([[1.0, 2.0, 4.0], [1.5, 2.5, 3.0]])),
              ("hopper-medium-v2", "mlirl", "diag_return_gap"): (it, np.array([[0.0, -1.0, 2.0]]))}
    fig = plots.diagnostics_grid(curves, ["hopper-medium-v2", "halfcheetah-medium-v2"], ["mlirl", "ours-stability"])
    axes = np.array(fig.axes).reshape(2, len(plots.DIAGNOSTIC_PANELS))
    error, u, rank, gap = axes[0]
    assert len(error.lines) == 2 + 1 + 1  # two seeds, their mean, the reference line at 1
    assert error.get_yscale() == "log" and len(u.lines) == 1  # no U curve: only the reference
    assert len(rank.lines) == 1 and rank.get_yscale() == "linear"  # Spearman: a line at 0, linear axis
    assert len(gap.lines) == 1 + 1 + 1 and gap.get_yscale() == "linear"
    assert all(len(ax.lines) == 1 for ax in axes[1])  # a dataset without runs: reference lines only


def test_method_style_is_shared_by_names_and_table_labels_and_refuses_unknown_methods():
    from docirl.experiments.report import TABLE2_METHODS, TABLE3_ROWS

    for label, name in {**TABLE2_METHODS, **TABLE3_ROWS}.items():
        assert plots.method_style(label) == plots.method_style(name)
    assert plots.method_style("Diffusion (DDM)") == plots.method_style("ddm")
    assert plots.method_style("mlirl")["color"] != plots.method_style("clare")["color"]
    assert plots.method_style("ours-literal")["ls"] != plots.method_style("ours-stability")["ls"]
    import pytest

    with pytest.raises(KeyError, match="no colour for method 'nope'"):
        plots.method_style("nope")


def test_parameter_figure_labels_every_bar_without_an_offset():
    import pandas as pd

    counts = pd.DataFrame({"ddm": [712_000, 725_000], "ddm_means": [360_000, 366_000], "ensemble": [898_000, 930_000]},
                          index=pd.Index(["hopper-medium-v2", "halfcheetah-medium-v2"], name="dataset"))
    fig = plots.parameter_figure(counts)
    ax = fig.axes[0]
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.texts]
    assert {"712k", "360k", "930k"} <= set(labels) and len(labels) == 6
    assert ax.yaxis.get_offset_text().get_text() == ""
    assert [t.get_text() for t in ax.get_xticklabels()] == ["hopper\nmedium-v2", "halfcheetah\nmedium-v2"]
    assert ax.get_legend() is None and len(fig.legends) == 1  # below the axes, not over the bars
    assert any("2 numbers per weight" in t.get_text() for t in fig.texts)


def test_convergence_and_learning_curves_draw_seeds_means_and_references():
    steps = np.array([10.0, 20.0, 30.0])
    hist = {("hopper-medium-v2", "ddm"): (steps, np.array([[0.1, 0.5, 0.6], [0.2, 0.4, 0.7]]), [0, 1]),
            ("hopper-medium-v2", "ensemble"): (steps, np.array([[0.3, 0.5, 0.6]]), [0])}
    ax = plots.convergence_figure(hist, ["hopper-medium-v2"], ["ddm", "ensemble"]).axes[0]
    assert len(ax.lines) == 2 + 1 + 1  # DDM: two seeds and the mean; ensemble: its one seed
    assert [t.get_text() for t in ax.texts] == ["s0", "s1"]
    assert ax.lines[2].get_color() == plots.method_style("ddm")["color"]

    curves = {("hopper-medium-v2", "Ours (+BC)"): (steps, np.array([[1.0, 2.0, 3.0], [2.0, 3.0, 5.0]]), [0, 1])}
    refs = {"hopper-medium-v2": {"random policy": -5.0, "behaviour data": 2.5, "expert": 10.0}}
    fig = plots.learning_curves_figure(curves, ["hopper-medium-v2"], {"Ours (+BC)": "ours-stability"}, refs)
    ax = fig.axes[0]
    ys = [np.asarray(line.get_ydata(), float) for line in ax.lines]
    assert any(y.shape == (1,) and y[0] == 4.0 for y in ys)  # the final-evaluation dot on the mean
    assert sum(y.shape == (2,) and np.allclose(y, 10.0) for y in ys) == 1  # the expert reference line
    assert len(ax.lines) == 2 + 1 + 1 + 3


def test_probe_histograms_share_a_dimensionless_axis():
    rng = np.random.default_rng(0)
    measured = {"ddm": {p: {"terms": {"U": rng.lognormal(s, 0.3, 200)}} for p, s in (("data", -5), ("other_policy", -4))}}
    fig = plots.probe_histograms(measured, [("ddm", "U", "DDM U", "z-units²")], ["data", "other_policy"])
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and "median" in ax.get_xlabel() and ax.get_ylabel().startswith("inputs")
    assert len(ax.patches) == 2  # one step histogram per probe
    assert any("z-units²" in t.get_text() for t in ax.texts)


def test_g2_figure_marks_where_a_claimed_bound_fails():
    t = np.linspace(0.01, 1.0, 100)
    fig = plots.g2_figure(t, {"sub-VP": 20 * t ** 2, "VP": 0.5 + 0 * t}, claimed={"sub-VP": (1.0, "Theorem 4: g² ≤ 1")})
    ax = fig.axes[0]
    assert any(np.asarray(line.get_ydata(), float).shape == (2,) and np.allclose(line.get_ydata(), 1.0)
               for line in ax.lines)
    (span,) = ax.patches  # where sub-VP's g² exceeds 1: from the first t with 20 t² > 1
    assert np.isclose(span.get_x(), t[np.argmax(20 * t ** 2 > 1.0)])


def test_log_ticks_take_the_span_from_the_axis_so_wide_axes_get_decades_only():
    import matplotlib.pyplot as plt

    fig, (wide, narrow) = plt.subplots(1, 2)
    wide.plot([5e-4, 1.0], [0, 1])
    narrow.plot([0.5, 5.0], [0, 1])
    plots.log_ticks(wide, "x")
    plots.log_ticks(narrow, "x")
    inside = lambda ax: [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]  # noqa: E731
    assert all(np.isclose(np.log10(t), round(np.log10(t))) for t in inside(wide))  # 0.001, 0.01, 0.1, 1
    assert any(not np.isclose(np.log10(t), round(np.log10(t))) for t in inside(narrow))  # 1, 2, 5 steps
    plt.close(fig)
