"""Comparing two runs' numbers "within float tolerance" (seed-batched against per-seed, Ray against
the local pool)."""

import pytest

RANK_ABS = 0.05
"""Rank statistics (Spearman of the diagnostics) jump when float noise swaps two near-equal values,
so they are compared to this absolute tolerance instead (one swap among n = 20 rows moves Spearman
by 0.0015)."""


def same_number(key: str, got, want, rel: float, abs_: float) -> bool:
    """``got`` equals ``want``: exactly for non-floats, to ``RANK_ABS`` for a Spearman column, else
    to the relative / absolute tolerance."""
    if not isinstance(want, float):
        return got == want
    if "spearman" in key:
        return got == pytest.approx(want, abs=RANK_ABS, nan_ok=True)
    return got == pytest.approx(want, rel=rel, abs=abs_)
