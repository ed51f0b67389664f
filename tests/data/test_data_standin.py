"""The built-in stand-in: exact sizes, determinism, caching, policy and generator records."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from docirl.data import StandinConfig, generate_standin, load_dataset, read_hdf5, rollout, standin_demonstrations
from docirl.data.generate import cache_dir


def test_rollout_has_the_exact_count_and_closes_the_last_episode(make_policy):
    data = rollout("hopper", make_policy("hopper"), n_transitions=157, seed=0, progress=False)
    assert len(data) == 157
    assert data.terminals[-1] or data.timeouts[-1]
    # inside a trajectory the next state is the following row's state
    for s in data.episode_slices():
        np.testing.assert_array_equal(data.next_observations[s][:-1], data.observations[s][1:])
    assert np.all(np.abs(data.actions) <= 1.0)
    assert data.terminals.any()  # a random hopper falls over: real terminations are recorded


def test_episodes_are_capped_by_max_episode_steps(make_policy):
    cfg = StandinConfig(max_episode_steps=15)
    data = rollout("halfcheetah", make_policy("halfcheetah"), n_transitions=40, config=cfg, progress=False)
    lengths = [s.stop - s.start for s in data.episode_slices()]
    assert lengths == [15, 15, 10]
    assert data.timeouts.sum() == 3 and not data.terminals.any()


@pytest.mark.parametrize("accepts_rng", [True, False])
def test_rollout_is_deterministic_given_the_seed_and_stochastic_by_default(make_policy, accepts_rng):
    policy = make_policy("hopper", accepts_rng=accepts_rng)
    torch.manual_seed(123)  # the global torch state must neither matter nor be changed
    before = torch.get_rng_state()
    a = rollout("hopper", policy, n_transitions=80, seed=3, progress=False)
    assert torch.equal(torch.get_rng_state(), before)
    b = rollout("hopper", policy, n_transitions=80, seed=3, progress=False)
    c = rollout("hopper", policy, n_transitions=80, seed=4, progress=False)
    torch.manual_seed(999)
    d = rollout("hopper", policy, n_transitions=80, seed=3, progress=False)
    np.testing.assert_array_equal(a.actions, d.actions)
    np.testing.assert_array_equal(a.observations, b.observations)
    np.testing.assert_array_equal(a.actions, b.actions)
    assert not np.array_equal(a.observations, c.observations)
    assert a.meta["stochastic_actions"]
    det = rollout("hopper", policy, n_transitions=80, seed=3, config=StandinConfig(stochastic=False),
                  progress=False)
    expected = policy.act(det.observations, deterministic=True)
    np.testing.assert_allclose(det.actions, expected, atol=1e-6)
    assert not np.allclose(a.actions[:1], policy.act(a.observations[:1], deterministic=True))


def test_action_noise_changes_actions_and_stays_in_bounds(make_policy):
    policy = make_policy("walker2d")
    cfg = StandinConfig(stochastic=False, action_noise=0.5)
    data = rollout("walker2d", policy, n_transitions=50, config=cfg, progress=False)
    clean = policy.act(data.observations, deterministic=True)
    assert np.abs(data.actions - clean).max() > 0.1
    assert np.all(np.abs(data.actions) <= 1.0)


def test_a_policy_without_the_deterministic_flag_is_used_deterministically(make_policy):
    inner = make_policy("hopper")

    class Plain:
        info = {"kind": "plain"}

        def act(self, obs):
            return inner.act(obs, deterministic=True)

    data = rollout("hopper", Plain(), n_transitions=20, progress=False)
    assert not data.meta["stochastic_actions"]
    np.testing.assert_allclose(data.actions, inner.act(data.observations, deterministic=True), atol=1e-6)


def test_cache_is_written_reused_and_records_settings(isolated_data_dirs, make_policy):
    assert cache_dir() == isolated_data_dirs["cache"]
    policy = make_policy("hopper")
    first = generate_standin("hopper", "medium", 120, seed=1, policy=policy, progress=False)
    calls = policy.calls
    assert calls == 120
    second = generate_standin("hopper", "medium", 120, seed=1, policy=policy, progress=False)
    assert policy.calls == calls  # read from the cache, no new rollout
    np.testing.assert_array_equal(first.observations, second.observations)
    stored = read_hdf5(first.meta["path"], "hopper").meta["stored"]
    assert stored["policy_info"] == policy.info
    assert stored["generator"] == {"stochastic": True, "action_noise": 0.0, "max_episode_steps": 1000}
    assert stored["seed"] == 1 and stored["n_transitions"] == 120 and stored["gym_id"] == "Hopper-v5"
    assert str(isolated_data_dirs["cache"]) in first.meta["path"]
    # a different seed, size or generator setting is a different file
    generate_standin("hopper", "medium", 120, seed=2, policy=policy, progress=False)
    generate_standin("hopper", "medium", 121, seed=1, policy=policy, progress=False)
    generate_standin("hopper", "medium", 120, seed=1, policy=policy, config=StandinConfig(action_noise=0.1),
                     progress=False)
    assert len(list((isolated_data_dirs["cache"] / "standin").glob("*.hdf5"))) == 4


def test_a_leftover_tmp_file_is_never_read(isolated_data_dirs, make_policy):
    policy = make_policy("hopper")
    data = generate_standin("hopper", "expert", 60, policy=policy, progress=False)
    final = data.meta["path"]
    # simulate a crash of an earlier writer: its temporary file sits next to a missing final file
    tmp = f"{final}.12345.tmp"
    os.replace(final, tmp)
    again = generate_standin("hopper", "expert", 60, policy=policy, progress=False)
    assert policy.calls == 120  # regenerated instead of reading the temporary file
    np.testing.assert_array_equal(again.observations, data.observations)


def test_medium_expert_concatenates_the_two_levels(random_policies):
    data = generate_standin("hopper", "medium-expert", 101, progress=False)
    assert len(data) == 101 and data.meta["level"] == "medium-expert"
    assert {k[1] for k in random_policies} == {"medium", "expert"}
    med = generate_standin("hopper", "medium", 50, progress=False)
    exp = generate_standin("hopper", "expert", 51, progress=False)
    np.testing.assert_array_equal(data.observations, np.concatenate([med.observations, exp.observations]))
    assert data.timeouts[49] or data.terminals[49]
    assert set(data.meta["policy_info"]) == {"medium", "expert"}


def test_missing_policy_gives_an_actionable_error(monkeypatch):
    import docirl.policies

    def no_policy(task, level):
        raise FileNotFoundError(f"no {level} policy for {task}")

    monkeypatch.setattr(docirl.policies, "load", no_policy, raising=False)
    with pytest.raises(RuntimeError, match=r"stand-in hopper-medium.*no medium policy for hopper.*D4RL or Minari"):
        generate_standin("hopper", "medium", 10, progress=False)


def test_standin_demonstrations_are_capped_and_cached(make_policy):
    policy = make_policy("walker2d")
    demos = standin_demonstrations("walker2d", 4, 12, seed=0, policy=policy, progress=False)
    lengths = [s.stop - s.start for s in demos.episode_slices()]
    assert len(lengths) == 4 and max(lengths) <= 12
    calls = policy.calls
    standin_demonstrations("walker2d", 4, 12, seed=0, policy=policy, progress=False)
    assert policy.calls == calls


def test_load_dataset_standin_is_sized_by_the_budget(random_policies, tiny_sizes):
    data = load_dataset("hopper-medium-v2", tiny_sizes)
    assert data.meta["source"] == "standin" and data.meta["budget"] == "tiny"
    assert len(data) == tiny_sizes.standin_transitions
    assert "built-in stand-in" in data.meta["description"] and "(provisional)" in data.meta["description"]
    assert "not D4RL data" in data.meta["description"]
    me = load_dataset("hopper-medium-expert-v2", tiny_sizes)
    assert len(me) == 2 * tiny_sizes.standin_transitions
    np.testing.assert_array_equal(me.observations[: len(data)], data.observations)


def test_a_rollout_with_non_finite_values_is_not_cached(isolated_data_dirs, make_policy, monkeypatch):
    import docirl.data.generate as gen

    real = gen.rollout

    def broken(*args, **kwargs):
        data = real(*args, **kwargs)
        data.rewards[5] = np.nan
        return data

    monkeypatch.setattr(gen, "rollout", broken)
    with pytest.raises(ValueError, match=r"stand-in rollout hopper-medium \(not cached\): 'rewards' holds 1 NaN"):
        generate_standin("hopper", "medium", 30, policy=make_policy("hopper"), progress=False)
    assert not list((isolated_data_dirs["cache"]).rglob("*.hdf5"))


def test_works_with_docirl_behaviour_policies(tmp_path):
    from docirl.policies import BehaviourPolicy
    from docirl.rl.sac import TanhGaussianActor

    torch.manual_seed(0)
    policy = BehaviourPolicy(TanhGaussianActor(11, 3, (8,)), {"task": "hopper", "level": "expert",
                                                              "provisional": True, "return_mean": 1.0})
    a = generate_standin("hopper", "expert", 64, seed=5, policy=policy, cache=tmp_path / "a", progress=False)
    b = generate_standin("hopper", "expert", 64, seed=5, policy=policy, cache=tmp_path / "b", progress=False)
    assert a.meta["stochastic_actions"] and a.meta["policy_info"]["provisional"]
    np.testing.assert_array_equal(a.actions, b.actions)
    assert not np.allclose(a.actions, policy.act(a.observations, deterministic=True))


def _zero_bytes(path, offset, count=4096):
    with open(path, "r+b") as f:
        f.seek(offset)
        f.write(b"\0" * count)


def test_a_corrupted_cache_file_is_detected_and_regenerated(isolated_data_dirs, make_policy):
    """4 KiB zeroed inside the cached observations: read_hdf5 names the file; the stand-in warns and
    regenerates the same data instead of returning a silently different dataset."""
    import h5py

    from docirl.data.d4rl import DatasetChecksumError

    policy = make_policy("hopper")
    data = generate_standin("hopper", "medium", 400, policy=policy, progress=False)
    path = data.meta["path"]
    with h5py.File(path, "r") as f:
        offset = f["observations"].id.get_offset()
    _zero_bytes(path, offset + 512)
    with pytest.raises(DatasetChecksumError, match=f"{path}.*do not match the sha256"):
        read_hdf5(path, "hopper")
    calls = policy.calls
    with pytest.warns(UserWarning, match="corrupt stand-in cache file"):
        again = generate_standin("hopper", "medium", 400, policy=policy, progress=False)
    assert policy.calls == calls + 400  # rolled out again
    np.testing.assert_array_equal(again.observations, data.observations)
    _zero_bytes(path, 0, 64)  # the hdf5 superblock: caught by the whole-file checksum before h5py parses it
    with pytest.warns(UserWarning, match="corrupt stand-in cache file.*do not match the sha256"):
        generate_standin("hopper", "medium", 400, policy=policy, progress=False)
    assert policy.calls == calls + 800
    read_hdf5(path, "hopper")  # the regenerated file verifies


def test_a_cache_file_without_checksum_gets_one_on_first_read(isolated_data_dirs, make_policy):
    """Files cached before checksums existed are kept (not regenerated) and verified from then on."""
    import h5py

    from docirl.data.d4rl import CHECKSUM_ATTR, has_checksum

    policy = make_policy("hopper")
    data = generate_standin("hopper", "expert", 120, policy=policy, progress=False)
    path = data.meta["path"]
    with h5py.File(path, "r+") as f:
        del f.attrs[CHECKSUM_ATTR]
    os.remove(path + ".sha256")  # a file of before either checksum existed
    calls = policy.calls
    again = generate_standin("hopper", "expert", 120, policy=policy, progress=False)
    assert policy.calls == calls and has_checksum(path)
    np.testing.assert_array_equal(again.observations, data.observations)
    assert again.meta["policy_info"] == data.meta["policy_info"]


def test_damage_anywhere_in_a_cache_file_is_regenerated_quickly_and_never_read(isolated_data_dirs, make_policy):
    """Damaged bytes in the metadata or anywhere else (once a hang in h5py's attribute reader): the
    whole-file checksum is checked before h5py opens the file, so each is regenerated in seconds."""
    import time

    policy = make_policy("hopper")
    data = generate_standin("hopper", "medium", 400, policy=policy, progress=False)
    path = data.meta["path"]
    size = os.path.getsize(path)
    for offset in (size // 3, size // 2, size - 200):
        with open(path, "r+b") as f:  # flip 16 bytes (zeroing could leave zero padding unchanged)
            f.seek(offset)
            block = f.read(16)
            f.seek(offset)
            f.write(bytes(b ^ 0xFF for b in block))
        start = time.perf_counter()
        with pytest.warns(UserWarning, match="corrupt stand-in cache file"):
            again = generate_standin("hopper", "medium", 400, policy=policy, progress=False)
        assert time.perf_counter() - start < 10
        np.testing.assert_array_equal(again.observations, data.observations)
        assert again.meta["policy_info"] == data.meta["policy_info"]


def test_a_changed_byte_in_the_stored_metadata_is_caught(isolated_data_dirs, make_policy):
    """docirl_meta (e.g. a key turned into 'ta\\udc8ck') is covered by the whole-file checksum."""
    policy = make_policy("hopper")
    data = generate_standin("hopper", "medium", 400, policy=policy, progress=False)
    path = data.meta["path"]
    raw = bytearray(open(path, "rb").read())
    at = raw.find(b'"task"')
    assert at > 0  # the JSON of docirl_meta is in the file
    raw[at + 3] ^= 0x40
    open(path, "wb").write(bytes(raw))
    with pytest.warns(UserWarning, match="corrupt stand-in cache file"):
        again = generate_standin("hopper", "medium", 400, policy=policy, progress=False)
    assert again.meta["task"] == "hopper"
