"""TSR (Eq. 9) and the ensemble heuristics (Eq. 8's delta U + eta Z: tests/irl/test_penalty.py)."""

import math

import pytest
import torch

from docirl.uncertainty import ensemble_heuristics, tsr, tsr_literal, tsr_stability_penalty


def test_tsr_orientation():
    var = torch.tensor([0.0, 0.1, 1.0, 10.0])
    lit, pen = tsr_literal(var), tsr_stability_penalty(var)
    # as printed, Z = exp(-Var) is largest (1) for the most stable transition: subtracting eta Z
    # penalises stable transitions hardest
    assert lit[0] == 1 and (lit[1:] < lit[:-1]).all()
    # the intended penalty grows with the variance, 0 when stable, bounded by 1
    assert pen[0] == 0 and (pen[1:] > pen[:-1]).all() and (pen < 1).all()
    assert torch.allclose(lit + pen, torch.ones(4))
    assert torch.equal(tsr(var, "literal"), lit) and torch.equal(tsr(var), pen)
    with pytest.raises(ValueError, match="kind"):
        tsr(var, "inverse")
    with pytest.raises(ValueError, match="NaN"):
        tsr_literal(torch.tensor([float("nan")]))
    with pytest.raises(ValueError, match=">= 0"):
        tsr_stability_penalty(torch.tensor([-0.1]))


def test_ensemble_heuristics():
    means = torch.tensor([[[0.0, 0.0]], [[2.0, 0.0]]])  # [E=2, B=1, d=2]
    stds = torch.tensor([[[1.0, 0.0]], [[0.0, 3.0]]])
    h = ensemble_heuristics(means, stds)
    assert math.isclose(float(h["mopo_max_std"]), 3.0)
    # mean_d [mean_i sigma^2 + Var_i mu] = mean([0.5 + 1, 4.5 + 0]) = 3
    assert math.isclose(float(h["ensemble_var"]), 3.0, rel_tol=1e-6)
    assert math.isclose(float(h["ensemble_std"]), math.sqrt(3.0), rel_tol=1e-6)
    assert math.isclose(float(ensemble_heuristics(means, stds, unbiased=True)["ensemble_var"]), 3.5, rel_tol=1e-6)
    with pytest.raises(ValueError, match=r"\[E, B, d\]"):
        ensemble_heuristics(means[0], stds[0])
    with pytest.raises(ValueError, match="NaN"):
        ensemble_heuristics(means * float("nan"), stds)
