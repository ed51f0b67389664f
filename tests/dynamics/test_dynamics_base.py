"""Shared protocol helpers: validation, normalisers, checkpoints, metrics."""

import json

import numpy as np
import pytest
import torch

from docirl.data.transitions import Transitions
from docirl.dynamics.base import (DynamicsNormalizers, as_batch, check_transitions,
                                  prediction_metrics, read_checkpoint, validate_obs_act, write_checkpoint)
from docirl.utils import FileFormatError, atomic_torch_save


def make_data(rng, n=50, obs_dim=3, act_dim=2):
    obs = rng.normal(size=(n, obs_dim)).astype(np.float32)
    z = np.zeros(n, bool)
    return Transitions(obs, rng.normal(size=(n, act_dim)).astype(np.float32),
                       (obs + 0.1 + rng.normal(size=(n, obs_dim)) * 0.01).astype(np.float32),
                       np.zeros(n, np.float32), z, z)


def test_validation_errors():
    with pytest.raises(ValueError, match=r"obs must have shape \[B, 3\]"):
        validate_obs_act(np.zeros((4, 2)), np.zeros((4, 2)), 3, 2)
    with pytest.raises(ValueError, match="act contains NaN"):
        validate_obs_act(np.zeros((4, 3)), np.full((4, 2), np.nan), 3, 2)
    with pytest.raises(ValueError, match="same batch size"):
        validate_obs_act(np.zeros((4, 3)), np.zeros((5, 2)), 3, 2)
    t = as_batch(np.ones((2, 3), np.float64), "obs", 3)
    assert t.dtype == torch.float32 and t.shape == (2, 3)


def test_check_transitions(rng):
    data = make_data(rng)
    check_transitions(data, "train", 3, 2)
    with pytest.raises(ValueError, match="train.actions must have 4 columns"):
        check_transitions(data, "train", 3, 4)
    data.next_observations[0, 0] = np.nan
    with pytest.raises(ValueError, match="train.next_observations contains NaN"):
        check_transitions(data, "train")


@pytest.mark.parametrize("kind", ["delta", "next"])
def test_normalizers_round_trip(rng, kind):
    data = make_data(rng)
    norm = DynamicsNormalizers.fit(data, kind)
    obs, nxt = torch.as_tensor(data.observations), torch.as_tensor(data.next_observations)
    z = norm.targets(obs, nxt)
    assert torch.allclose(z.mean(0), torch.zeros(3), atol=1e-5)
    assert torch.allclose(z.std(0, unbiased=False), torch.ones(3), atol=1e-4)
    assert torch.allclose(norm.next_obs(obs, z), nxt, atol=1e-5)
    assert torch.allclose(norm.next_obs(obs, z[None].expand(2, -1, -1))[1], nxt, atol=1e-5)
    back = DynamicsNormalizers.from_dict(norm.to_dict())
    assert torch.equal(back.inputs(obs, torch.as_tensor(data.actions)), norm.inputs(obs, torch.as_tensor(data.actions)))
    with pytest.raises(ValueError, match="target_kind"):
        DynamicsNormalizers.fit(data, "residual")


def _norm_extra(rng):
    return {"obs_dim": 3, "act_dim": 2, "steps_done": 0,
            "normalizers": DynamicsNormalizers.fit(make_data(rng), "delta").to_dict()}


def test_checkpoint_kind_mismatch(tmp_path, rng):
    write_checkpoint(str(tmp_path), "ddm_edm", {"a": 1}, {"w": torch.ones(2)}, extra=_norm_extra(rng))
    meta, state = read_checkpoint(str(tmp_path), "ddm_edm")
    assert meta["config"] == {"a": 1} and torch.equal(state["w"], torch.ones(2))
    with pytest.raises(ValueError, match="expected 'ensemble'"):
        read_checkpoint(str(tmp_path), "ensemble")
    with pytest.raises(FileNotFoundError):
        read_checkpoint(str(tmp_path / "missing"), "ddm_edm")


def test_broken_checkpoints_name_the_file_and_what_was_expected(tmp_path, rng):
    """Truncated weights.pt (torch's zip error), truncated model.json (bare JSONDecodeError) and a
    model.json without normalizers (KeyError) each raise an error naming the file and the key."""
    d = str(tmp_path)
    write_checkpoint(d, "ddm_edm", {"a": 1}, {"w": torch.ones(100)}, extra=_norm_extra(rng))
    weights, meta = tmp_path / "weights.pt", tmp_path / "model.json"
    good_weights, good_meta = weights.read_bytes(), meta.read_text()
    weights.write_bytes(good_weights[: len(good_weights) // 2])
    with pytest.raises(FileFormatError, match=rf"{weights}: its bytes do not match the sha256"):
        read_checkpoint(d, "ddm_edm")  # the checksum beside it catches the truncation first
    side = tmp_path / "weights.pt.sha256"
    good_side = side.read_text()
    side.unlink()  # a file written before checksums: torch's own error, named
    with pytest.raises(FileFormatError, match=rf"{weights}: not a readable torch file \(truncated or corrupt"):
        read_checkpoint(d, "ddm_edm")
    weights.write_bytes(good_weights)
    side.write_text(good_side)
    meta.write_text(good_meta[:40])
    with pytest.raises(FileFormatError, match=rf"{meta}: not valid JSON .*line \d+, column \d+"):
        read_checkpoint(d, "ddm_edm")
    broken = json.loads(good_meta)
    del broken["normalizers"]
    meta.write_text(json.dumps(broken))
    with pytest.raises(FileFormatError, match=rf"{meta}: missing key\(s\) \['normalizers'\]"):
        read_checkpoint(d, "ddm_edm")
    broken = json.loads(good_meta)
    del broken["normalizers"]["obs_std"]
    meta.write_text(json.dumps(broken))
    with pytest.raises(FileFormatError, match=r"\['normalizers'\]: missing key\(s\) \['obs_std'\]"):
        read_checkpoint(d, "ddm_edm")
    meta.write_text(good_meta)
    atomic_torch_save({"w": [1, 2]}, str(weights))  # well-formed, checksum and all, but not tensors
    with pytest.raises(FileFormatError, match=f"{weights}: expected a state_dict"):
        read_checkpoint(d, "ddm_edm")


def test_prediction_metrics():
    obs = torch.zeros(100, 2)
    nxt = torch.randn(100, 2, generator=torch.Generator().manual_seed(0))
    m = prediction_metrics(nxt, obs, nxt)
    assert m["rmsd"] == 0 and abs(m["pearson"] - 1) < 1e-9 and abs(m["pearson_delta"] - 1) < 1e-9
    m = prediction_metrics(-nxt, obs, nxt)
    assert abs(m["pearson"] + 1) < 1e-9
