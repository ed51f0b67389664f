import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

from docirl import plots  # noqa: E402


def test_diagnostics_grid_draws_seeds_and_means_and_skips_missing_runs():
    it = np.array([1, 2, 3])
    curves = {("hopper-medium-v2", "ML-IRL", "diag_model_error_ratio"): (it, np.array([[1.0, 2.0, 4.0], [1.5, 2.5, 3.0]])),
              ("hopper-medium-v2", "ML-IRL", "diag_return_gap"): (it, np.array([[0.0, -1.0, 2.0]]))}
    fig = plots.diagnostics_grid(curves, ["hopper-medium-v2", "halfcheetah-medium-v2"], ["ML-IRL", "Ours"])
    axes = np.array(fig.axes).reshape(2, len(plots.DIAGNOSTIC_PANELS))
    error, u, gap = axes[0]
    assert len(error.lines) == 2 + 1 + 1  # two seeds, their mean, the reference line at 1
    assert error.get_yscale() == "log" and len(u.lines) == 1  # no U curve: only the reference
    assert len(gap.lines) == 1 + 1 + 1 and gap.get_yscale() == "linear"
    assert all(len(ax.lines) == 1 for ax in axes[1])  # a dataset without runs: reference lines only
