import math

import numpy as np
import pytest

from docirl.dynamics.analysis import tsr_table


def _measured(var_data, var_off, rng):
    return {"data": {"terms": {"tsr_var": np.full(50, var_data)}, "error": rng.random(50)},
            "random-action": {"terms": {"tsr_var": np.linspace(var_off / 2, var_off * 1.5, 50)},
                              "error": np.linspace(0, 1, 50)}}


def test_tsr_table_per_sampler_and_probe():
    rng = np.random.default_rng(0)
    table = tsr_table({"variance": _measured(0.1, 1.0, rng), "rollout": _measured(0.001, 0.01, rng)})
    assert list(table.index.names) == ["sampler", "probe"] and len(table) == 4
    v = table.loc[("variance", "data")]
    assert v["median Var[s']"] == pytest.approx(0.1)
    assert v["literal exp(-Var)"] == pytest.approx(math.exp(-0.1))
    assert v["stability 1-exp(-Var)"] == pytest.approx(1 - math.exp(-0.1))
    assert v["stability / on data"] == pytest.approx(1.0) and math.isnan(v["Spearman(Var, error)"])  # constant
    off = table.loc[("variance", "random-action")]
    expected = np.mean(1 - np.exp(-np.linspace(0.5, 1.5, 50))) / (1 - math.exp(-0.1))
    assert off["stability / on data"] == pytest.approx(expected) and off["Spearman(Var, error)"] == pytest.approx(1.0)
    # a shrunk spread makes the penalty almost zero everywhere
    assert table.loc[("rollout", "random-action"), "stability 1-exp(-Var)"] < 0.02
