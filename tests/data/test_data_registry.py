"""The dataset registry: names, source resolution, expert demonstrations, train / held-out split."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from docirl.data import (
    DATASETS,
    expert_demonstrations,
    first_steps,
    load_dataset,
    parse_dataset_name,
    resolve_source,
    train_heldout_split,
)
from docirl.data.transitions import Transitions


def _write_d4rl(directory, name, arrays):
    with h5py.File(directory / name, "w") as f:
        for k, v in arrays.items():
            f.create_dataset(k, data=v)


def test_the_paper_datasets_are_registered():
    assert len(DATASETS) == 12
    assert "walker2d-medium-expert-v2" in DATASETS and "ant-expert-v2" in DATASETS
    assert parse_dataset_name("walker2d-medium-expert-v2") == ("walker2d", "medium-expert")
    assert parse_dataset_name("ant-medium-v2") == ("ant", "medium")


@pytest.mark.parametrize("bad", ["hopper-random-v2", "hopper-medium-v0", "humanoid-medium-v2", "hopper"])
def test_unknown_names_list_the_valid_ones(bad):
    with pytest.raises(KeyError, match="hopper-medium-expert-v2") as err:
        load_dataset(bad)
    assert bad in str(err.value)


def test_unknown_source_is_rejected():
    with pytest.raises(ValueError, match=r"unknown source 'web'.*'standin'"):
        load_dataset("hopper-medium-v2", source="web")


def test_empty_stores_resolve_to_the_standin():
    assert resolve_source("hopper-medium-v2") == "standin"
    assert resolve_source("hopper-medium-v2", source="d4rl") == "d4rl"


def test_expert_demonstrations_from_the_standin(random_policies, tiny_sizes):
    demos = expert_demonstrations("hopper", tiny_sizes, n_trajectories=3, max_steps=20)
    lengths = [s.stop - s.start for s in demos.episode_slices()]
    assert len(lengths) == 3 and all(1 <= n <= 20 for n in lengths)
    assert demos.meta["source"] == "standin" and demos.meta["name"] == "hopper-expert-v2"
    assert demos.meta["n_trajectories"] == 3 and demos.meta["max_steps"] == 20
    assert set(random_policies) == {("hopper", "expert")}  # only the expert policy was used
    # the sizes' defaults: expert_trajectories x expert_steps
    default = expert_demonstrations("hopper-medium-v2", tiny_sizes)
    assert len(default.episode_slices()) == tiny_sizes.expert_trajectories
    assert default.meta["max_steps"] == tiny_sizes.expert_steps


def test_expert_demonstrations_from_d4rl_are_first_steps_of_expert_trajectories(isolated_data_dirs, make_arrays):
    arrays = make_arrays("hopper", n=100, episode_len=25)
    arrays["terminals"][29] = True  # trajectory 2 ends early (row 29, after 5 steps)
    arrays["timeouts"][49] = False  # ... and the timeout that would close it goes away
    _write_d4rl(isolated_data_dirs["d4rl"], "hopper_expert-v2.hdf5", arrays)
    demos = expert_demonstrations("hopper-medium-expert-v2", n_trajectories=3, max_steps=10)
    assert demos.meta["source"] == "d4rl" and "first 10 steps" in demos.meta["description"]
    assert [s.stop - s.start for s in demos.episode_slices()] == [10, 5, 10]
    np.testing.assert_array_equal(demos.observations[:10], arrays["observations"][:10])
    np.testing.assert_array_equal(demos.observations[10:15], arrays["observations"][25:30])
    np.testing.assert_array_equal(demos.observations[15:], arrays["observations"][30:40])
    assert demos.terminals[14] and demos.timeouts[9] and demos.timeouts[24]
    with pytest.raises(ValueError, match="asked for 9 trajectories, it holds 4"):
        expert_demonstrations("hopper", n_trajectories=9, max_steps=10)


def test_expert_demonstrations_reject_bad_sizes():
    with pytest.raises(ValueError, match="must be >= 1"):
        expert_demonstrations("hopper", n_trajectories=0, max_steps=10)


def test_first_steps_keeps_whole_short_trajectories(make_arrays):
    data = Transitions(**make_arrays("walker2d", n=30, episode_len=6))
    cut = first_steps(data, 5, 4)
    assert [s.stop - s.start for s in cut.episode_slices()] == [4] * 5
    whole = first_steps(data, 2, 100)
    assert len(whole) == 12


def test_split_is_disjoint_by_trajectory(tiny_sizes, make_arrays):
    data = Transitions(**make_arrays("hopper", n=400, episode_len=10))
    data.observations[:, 0] = np.repeat(np.arange(40), 10)  # tag every row with its trajectory id
    train, held = train_heldout_split(data, tiny_sizes, seed=0)
    train_ids, held_ids = set(train.observations[:, 0]), set(held.observations[:, 0])
    assert not train_ids & held_ids and len(train_ids | held_ids) == 40
    assert len(held_ids) == round(tiny_sizes.heldout_fraction * 40)
    assert all(s.stop - s.start == 10 for s in held.episode_slices())  # whole trajectories only
    again, _ = train_heldout_split(data, tiny_sizes, seed=0)
    np.testing.assert_array_equal(again.observations, train.observations)
