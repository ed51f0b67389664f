"""Minari datasets built offline with ``minari.create_dataset_from_buffers``, read as Transitions."""

from __future__ import annotations

import numpy as np
import pytest
from tests.data.data_builders import make_minari as _make_minari

from docirl.data import MinariDatasetNotFound, load_dataset, resolve_source
from docirl.config import get_budget
from docirl.paper.data import data_sizes


def test_minari_episodes_become_transitions():
    # episode 0 terminates, 1 is truncated, 2 ends with neither flag set (closed by docirl)
    bufs = _make_minari("hopper", "medium", [5, 7, 4], [(True, False), (False, True), (False, False)])
    data = load_dataset("hopper-medium-v2", source="minari")
    assert data.meta["source"] == "minari" and data.meta["level"] == "medium"
    assert data.meta["path"].endswith("mujoco/hopper/medium-v0/data")
    assert "Minari mujoco/hopper/medium-v0" in data.meta["description"]
    assert len(data) == 16 and data.meta["n_episodes"] == 3
    np.testing.assert_array_equal(data.observations[:5], bufs[0].observations[:-1])
    np.testing.assert_array_equal(data.next_observations[:5], bufs[0].observations[1:])
    np.testing.assert_array_equal(data.actions[5:12], bufs[1].actions)
    np.testing.assert_allclose(data.rewards[12:], bufs[2].rewards, rtol=1e-6)
    assert np.flatnonzero(data.terminals).tolist() == [4]
    assert np.flatnonzero(data.timeouts).tolist() == [11, 15]
    assert [s.stop - s.start for s in data.episode_slices()] == [5, 7, 4]


def test_auto_prefers_minari_over_the_standin():
    _make_minari("walker2d", "expert", [6], [(False, True)])
    assert resolve_source("walker2d-expert-v2") == "minari"
    assert load_dataset("walker2d-expert-v2").meta["source"] == "minari"
    assert resolve_source("walker2d-medium-v2") == "standin"  # that one is absent


def test_auto_prefers_d4rl_over_minari(isolated_data_dirs, make_arrays):
    import h5py

    _make_minari("hopper", "expert", [6], [(False, True)])
    with h5py.File(isolated_data_dirs["d4rl"] / "hopper_expert-v2.hdf5", "w") as f:
        for k, v in make_arrays("hopper", n=20).items():
            f.create_dataset(k, data=v)
    assert load_dataset("hopper-expert-v2").meta["source"] == "d4rl"
    assert load_dataset("hopper-expert-v2", source="minari").meta["source"] == "minari"


def test_medium_expert_is_the_union_of_medium_and_expert():
    med = _make_minari("halfcheetah", "medium", [4, 4], [(False, True)] * 2, seed=1)
    exp = _make_minari("halfcheetah", "expert", [3], [(False, False)], seed=2)
    data = load_dataset("halfcheetah-medium-expert-v2", source="minari")
    assert len(data) == 11 and data.meta["n_episodes"] == 3
    assert data.meta["dataset_ids"] == ["mujoco/halfcheetah/medium-v0", "mujoco/halfcheetah/expert-v0"]
    np.testing.assert_array_equal(data.observations[:4], med[0].observations[:-1])
    np.testing.assert_array_equal(data.observations[8:], exp[0].observations[:-1])
    assert data.timeouts[-1]


def test_ant_105_dims_are_cut_to_27():
    bufs = _make_minari("ant", "medium", [5], [(False, True)], obs_dim=105)
    data = load_dataset("ant-medium-v2", source="minari")
    assert data.obs_dim == 27 and data.meta["file_obs_dim"] == 105
    np.testing.assert_array_equal(data.observations, bufs[0].observations[:-1, :27])


def test_wrong_width_in_minari_names_the_dataset():
    _make_minari("hopper", "medium", [5], [(False, True)], obs_dim=17)
    with pytest.raises(ValueError, match=r"Minari mujoco/hopper/medium-v0: 'observations' has width 17"):
        load_dataset("hopper-medium-v2", source="minari")


def test_missing_minari_dataset_raises_a_specific_error_without_download(isolated_data_dirs):
    with pytest.raises(MinariDatasetNotFound, match="mujoco/hopper/expert-v0"):
        load_dataset("hopper-expert-v2", source="minari")
    # medium-expert needs both parts
    _make_minari("hopper", "medium", [3], [(False, True)])
    with pytest.raises(MinariDatasetNotFound, match=r"\['mujoco/hopper/expert-v0'\]"):
        load_dataset("hopper-medium-expert-v2", source="minari")
    assert isinstance(MinariDatasetNotFound("x"), FileNotFoundError)


def test_a_broken_minari_store_is_named_and_never_shadows_the_stand_in(isolated_data_dirs, random_policies):
    """Garbage files in the local Minari store: a named error when Minari is asked for, a warning
    naming the store (and the working stand-in) when the source is resolved automatically."""
    from docirl.data import load_dataset
    from docirl.data.d4rl import DatasetFormatError
    from docirl.data.minari_source import minari_data_path, minari_ids

    for dataset_id in minari_ids("hopper", "medium"):
        store = minari_data_path(dataset_id)
        store.mkdir(parents=True)
        (store / "main_data.hdf5").write_bytes(b"not an hdf5 file" * 64)
    with pytest.raises(DatasetFormatError, match="Minari store .*cannot be read"):
        load_dataset("hopper-medium-v2", data_sizes(get_budget("smoke")), source="minari")
    with pytest.warns(UserWarning, match="Minari store .*using docirl's stand-in"):
        data = load_dataset("hopper-medium-v2", data_sizes(get_budget("smoke")))
    assert data.meta["source"] == "standin" and len(data) > 0
