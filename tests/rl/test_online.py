"""Online SAC training's resume: state-only checkpoints and the run's recorded identity."""

import json
import os

import gymnasium as gym
import pytest

from docirl.rl.online import OnlineConfig, train_online
from docirl.rl.sac import SACConfig
from docirl.utils import FileFormatError

CFG = OnlineConfig(total_steps=60, learning_starts=20, buffer_size=100, eval_every=30, eval_episodes=1,
                   checkpoint_every=30, refill_steps=10, seed=0, sac=SACConfig(hidden=(8, 8), batch_size=8))


def _make():
    return gym.make("InvertedPendulum-v5")


def test_a_planted_checkpoint_does_not_run_on_resume(tmp_path, plant_payload):
    out = str(tmp_path / "run")
    ckpt = os.path.join(out, "checkpoint.pt")
    marker = plant_payload(ckpt, step=10, episodes=1, wall_time=0.0)
    with pytest.raises(FileFormatError, match=rf"{ckpt}: refused to load: .*could run code; expected an online SAC"):
        train_online(_make, out, CFG, progress=False)
    assert not os.path.exists(marker)


def test_a_checkpoint_missing_state_is_named(tmp_path):
    out = str(tmp_path / "run")
    train_online(_make, out, CFG, progress=False)
    import torch

    ckpt = os.path.join(out, "checkpoint.pt")
    state = torch.load(ckpt, weights_only=True)
    del state["numpy_rng"]
    from docirl.utils import atomic_torch_save

    atomic_torch_save(state, ckpt)  # a well-formed file (its checksum matches) that lacks a key
    with pytest.raises(FileFormatError, match=r"checkpoint.pt: missing key\(s\) \['numpy_rng'\]"):
        train_online(_make, out, OnlineConfig(**{**CFG.__dict__, "total_steps": 90}), progress=False)


def test_info_is_recorded_and_a_resume_with_other_info_refused(tmp_path):
    out = str(tmp_path / "run")
    train_online(_make, out, CFG, progress=False, info={"task": "pendulum"})
    cfg = json.load(open(os.path.join(out, "config.json")))
    assert cfg["task"] == "pendulum" and cfg["total_steps"] == 60
    with pytest.raises(ValueError, match=r"config.json: this run was started with \{'task': 'pendulum'\}"):
        train_online(_make, out, CFG, progress=False, info={"task": "hopper"})
    assert sorted(os.listdir(out)) == ["checkpoint.pt", "checkpoint.pt.sha256", "config.json", "curve.csv", "snapshots"]


def test_committed_training_checkpoints_load_as_state_only():
    """The committed ``behaviour_runs/*/checkpoint.pt`` (written before state-only loading) hold only
    tensors, numbers, strings, lists and dicts: they resume without a migration."""
    import glob

    from docirl.experiments.reporting import REPO_ROOT
    from docirl.utils import load_torch_state

    for path in sorted(glob.glob(os.path.join(REPO_ROOT, "behaviour_runs", "*", "checkpoint.pt"))):
        state = load_torch_state(path, "an online SAC checkpoint",
                                 keys=("agent", "step", "episodes", "wall_time", "torch_rng", "numpy_rng"))
        assert state["step"] > 0 and state["agent"]["obs_dim"] in (11, 17, 27), path
