"""docirl.nets: the bf16 guard on CPUs without bfloat16 matmul units."""

import warnings

import pytest
import torch

from docirl import nets


def test_cpu_bf16_units_are_read_from_the_cpu_flags(tmp_path):
    with_amx, without = tmp_path / "amx", tmp_path / "avx2"
    with_amx.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx2 avx512f amx_bf16 amx_tile\n")
    without.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx2 fma\n")
    assert nets.cpu_has_bf16_units.__wrapped__(str(with_amx))
    assert not nets.cpu_has_bf16_units.__wrapped__(str(without))
    assert not nets.cpu_has_bf16_units.__wrapped__(str(tmp_path / "missing"))


@pytest.mark.parametrize("has_units", [True, False])
def test_bf16_on_a_cpu_without_units_warns_and_fp32_never_does(monkeypatch, has_units):
    monkeypatch.setattr(nets, "cpu_has_bf16_units", lambda: has_units)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with nets.precision_context("cpu", "fp32"):
            pass
        with nets.precision_context("cpu", "bf16"):
            assert torch.is_autocast_cpu_enabled()
    slow = [w for w in caught if issubclass(w.category, nets.SlowPrecisionWarning)]
    assert len(slow) == (0 if has_units else 1)
    if slow:
        assert "amx_bf16" in str(slow[0].message) and "fp32" in str(slow[0].message)
