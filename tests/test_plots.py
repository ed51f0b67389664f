import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

from docirl import plots  # noqa: E402
from docirl.config import get_budget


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


def test_seed_labels_never_overlap_and_seeds_that_end_together_share_one():
    steps = np.linspace(100, 1000, 10)
    hist = {("hopper-medium-v2", kind): (steps, top + 0.002 * np.arange(3)[:, None] + 0 * steps, [0, 1, 2])
            for kind, top in (("ddm", 0.95), ("ddm-plain", 0.951), ("ensemble", 0.8))}
    fig = plots.convergence_figure(hist, ["hopper-medium-v2"], ["ddm", "ddm-plain", "ensemble"])
    ax = fig.axes[0]
    fig.canvas.draw()
    texts = [t for t in ax.texts if t.get_text().startswith("s")]
    assert sorted(t.get_text() for t in texts) == ["s0,1,2"] * 3  # one label per model
    boxes = [t.get_window_extent() for t in texts]
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
    colours = {plots.method_style(k)["color"] for k in ("ddm", "ddm-plain", "ensemble", "score-ve", "score-vp",
                                                        "score-subvp")}
    assert len(colours) == 6  # every Table I model in a colour of its own


def test_learning_curves_band_shades_the_seed_range_and_says_one_seed_otherwise():
    it = np.array([1.0, 2.0, 3.0])
    methods = {"Ours (+BC)": "ours-stability"}
    two = {("hopper-medium-v2", "Ours (+BC)"): (it, np.array([[1.0, 2.0, 3.0], [2.0, 3.0, 5.0]]), [0, 1])}
    fig = plots.learning_curves_figure(two, ["hopper-medium-v2"], methods, spread="band")
    ax = fig.axes[0]
    assert len(ax.collections) == 1 and not ax.texts  # the band, no per-seed lines or labels
    assert "band" in fig.legends[0].get_title().get_text()
    one = {("hopper-medium-v2", "Ours (+BC)"): (it, np.array([[1.0, 2.0, 3.0]]), [0])}
    fig = plots.learning_curves_figure(one, ["hopper-medium-v2"], methods, spread="band")
    assert "one seed" in fig.legends[0].get_title().get_text() and not fig.axes[0].collections


def test_diagnostics_legend_names_each_methods_u_beside_its_dataset():
    it = np.array([1, 2, 3])
    curves = {("hopper-medium-v2", m, "diag_u_ratio"): (it, np.array([[1.0, 2.0, 3.0]])) for m in ("mlirl", "ours-stability")}
    labels = {("hopper-medium-v2", "mlirl"): plots.u_quantity("mlirl", "hopper-medium-v2", get_budget("smoke")),
              ("hopper-medium-v2", "ours-stability"): plots.u_quantity("Ours (+BC)", "hopper-medium-v2", get_budget("smoke"))}
    fig = plots.diagnostics_grid(curves, ["hopper-medium-v2"], ["mlirl", "ours-stability"], labels)
    text = [t.get_text() for t in fig.legends[0].get_texts()]
    assert text == ["mlirl\n  U = ensemble std", "ours-stability\n  U = DDM aleatoric + epistemic"]
    assert plots.u_quantity("bc", "hopper-medium-v2", get_budget("smoke")) is None
    assert all(ax.get_legend() is None for ax in fig.axes)  # no legend over the data


def test_probe_histograms_share_one_x_range_and_draw_a_ceiling():
    rng = np.random.default_rng(0)
    measured = {"ddm": {p: {"terms": {"U": rng.lognormal(s, 0.3, 200)}} for p, s in (("data", -5), ("other_policy", -3))},
                "ensemble": {p: {"terms": {"m": np.minimum(rng.lognormal(s, 0.3, 200), 2.0)}}
                             for p, s in (("data", 0), ("other_policy", 0.5))}}
    panels = [("ddm", "U", "DDM U", "z-units²"), ("ensemble", "m", "max σ", "raw units", (2.0, "ceiling"))]
    fig = plots.probe_histograms(measured, panels, ["data", "other_policy"], note="a note")
    first, second, legend_slot = fig.axes[:3]
    assert first.get_xlim() == second.get_xlim()
    median = np.median(measured["ensemble"]["data"]["terms"]["m"])
    assert any(np.allclose(line.get_xdata(), 2.0 / median) for line in second.lines)
    assert legend_slot.get_legend() is not None and any("a note" in t.get_text() for t in legend_slot.texts)


def test_forward_variance_figure_draws_the_closed_forms_on_the_dense_grid():
    t = np.linspace(0.05, 1.0, 200)
    curves = {"VE": {"analytic_var": t ** 2, "integral_g2": t ** 2}}
    mc = {"VE": {"times": np.array([0.5, 1.0]), "var": np.array([0.25, 1.0])}}
    ax = plots.forward_variance_figure(t, curves, mc, n_paths=100).axes[0]
    assert [len(line.get_xdata()) for line in ax.lines] == [200, 200, 2]
    assert "units" in ax.get_ylabel() and "t" in ax.get_xlabel()
