"""File helpers: atomic writes with unique temporaries, state-only loading, JSON reading, the
run-directory lock."""

import json
import os
import socket
import subprocess
import sys

import pytest
import torch

from docirl.utils import (AlreadyRunningError, FileFormatError, atomic_torch_save, atomic_write_json,
                          directory_lock, heading_anchor, load_torch_state, lock_path, read_json)


def test_two_writers_of_one_path_do_not_collide(tmp_path, monkeypatch):
    """A second writer finishing while the first is half-way must not truncate or steal the first's
    temporary file (a fixed ``<path>.tmp`` did both: the first then crashed in ``os.replace``)."""
    path = str(tmp_path / "x.json")
    real_dump = json.dump

    def dump_then_interleave(obj, f, **kw):
        real_dump(obj, f, **kw)
        if obj == "first":
            atomic_write_json("second", path)

    monkeypatch.setattr(json, "dump", dump_then_interleave)
    atomic_write_json("first", path)
    assert read_json(path, "a test value") == "first" and os.listdir(tmp_path) == ["x.json"]
    monkeypatch.undo()

    pt = str(tmp_path / "x.pt")
    real_save = torch.save

    def save_then_interleave(obj, f, *args, **kw):
        real_save(obj, f, *args, **kw)
        if obj == {"w": 1}:
            atomic_torch_save({"w": 2}, pt)

    monkeypatch.setattr(torch, "save", save_then_interleave)
    atomic_torch_save({"w": 1}, pt)
    assert load_torch_state(pt, "a test value") == {"w": 1}
    assert sorted(os.listdir(tmp_path)) == ["x.json", "x.pt", "x.pt.sha256"]  # no temporary left


def test_a_failed_write_leaves_no_temporary_and_keeps_the_old_file(tmp_path):
    path = str(tmp_path / "x.json")
    atomic_write_json({"a": 1}, path)
    with pytest.raises(TypeError):
        atomic_write_json({("tuple", "key"): 1}, path)  # JSON has no tuple keys: fails half-way
    assert read_json(path, "a test value") == {"a": 1} and os.listdir(tmp_path) == ["x.json"]


def test_a_pickled_payload_is_refused_and_never_runs(tmp_path, plant_payload):
    """Both a ``torch.save`` zip file and a bare pickle: refused naming the file, the code never runs."""
    for bare in (False, True):
        path = tmp_path / f"checkpoint-{bare}.pt"
        marker = plant_payload(path, bare=bare, step=3)
        with pytest.raises(FileFormatError, match=rf"{path}: refused to load: .*could run code; expected a thing"):
            load_torch_state(str(path), "a thing")
        assert not os.path.exists(marker)


@pytest.mark.parametrize("content", ["truncated", "empty", "junk"])
def test_broken_torch_files_name_the_file(tmp_path, content):
    path = tmp_path / "weights.pt"
    torch.save({"w": torch.zeros(200)}, str(path))
    good = path.read_bytes()
    path.write_bytes({"truncated": good[: len(good) // 2], "empty": b"", "junk": b"not a torch file"}[content])
    with pytest.raises(FileFormatError, match=rf"{path}: not a readable torch file .*expected a state_dict"):
        load_torch_state(str(path), "a state_dict")
    with pytest.raises(FileNotFoundError, match="missing.pt: no such file; expected a state_dict"):
        load_torch_state(str(tmp_path / "missing.pt"), "a state_dict")


def test_missing_keys_and_truncated_json_name_the_file(tmp_path):
    pt = str(tmp_path / "c.pt")
    torch.save({"step": 1}, pt)
    with pytest.raises(FileFormatError, match=r"c.pt: missing key\(s\) \['agent'\]; expected a checkpoint"):
        load_torch_state(pt, "a checkpoint", keys=("step", "agent"))
    path = tmp_path / "summary.json"
    path.write_text('{"method": "ours", "final_ret')
    with pytest.raises(FileFormatError, match=rf"{path}: not valid JSON \(.* at line 1, column \d+; truncated\?\)"):
        read_json(str(path), "a summary")
    path.write_text('["a list"]')
    with pytest.raises(FileFormatError, match="expected a summary .*found a list"):
        read_json(str(path), "a summary", keys=("method",))


def test_a_directory_in_use_is_refused_and_a_stale_lock_taken_over(tmp_path):
    run = str(tmp_path / "seed0")
    with directory_lock(run, "IRL run") as held:
        assert held == lock_path(run) == run + ".lock"
        assert open(held).read().split()[1] == str(os.getpid())
        with pytest.raises(AlreadyRunningError, match=rf"{run}: already running \(IRL run locked by process "
                                                      rf"{os.getpid()}"):
            with directory_lock(run, "IRL run"):
                pass
    assert not os.path.exists(lock_path(run))  # released
    # a lock left by a killed process (its pid no longer exists) is stale: taken over
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    with open(lock_path(run), "w") as f:
        f.write(f"{socket.gethostname()} {dead.pid}\n")
    with directory_lock(run):
        assert open(lock_path(run)).read().split()[1] == str(os.getpid())
    with pytest.raises(RuntimeError, match="boom"):  # released on an exception too
        with directory_lock(run):
            raise RuntimeError("boom")
    assert not os.path.exists(lock_path(run))


def test_mean_pm_std_formats_population_or_sample_std():
    from docirl.utils import mean_pm_std

    assert mean_pm_std([1.0, 3.0]) == "2.000±1.000"  # population std (ddof 0)
    assert mean_pm_std([1.0, 3.0], digits=1, ddof=1) == "2.0±1.4"
    assert mean_pm_std([2.5], digits=2) == "2.50 (1 seed)"


def test_json_normalised_is_what_json_reads_back():
    from docirl.utils import json_normalised

    assert json_normalised({"b": (1, 2), "a": {"x": 1.5}}) == {"a": {"x": 1.5}, "b": [1, 2]}
    assert json_normalised({"p": object}) == {"p": str(object)}


@pytest.mark.parametrize("umask, expected", [(0o022, 0o644), (0o002, 0o664), (0o077, 0o600)])
def test_atomic_writes_get_the_mode_the_umask_gives_not_mkstemps_private_one(tmp_path, monkeypatch, umask, expected):
    import stat
    from docirl import utils

    monkeypatch.setattr(utils, "_UMASK", umask)
    path = str(tmp_path / "shared.json")
    atomic_write_json({"a": 1}, path)
    assert stat.S_IMODE(os.stat(path).st_mode) == expected


def _contend(run, out, delay, rounds):
    """Child process: take ``run``'s lock ``rounds`` times (after ``delay`` between opening the lock
    file and locking it: the window of the old stale-lock race), log when it held it."""
    import fcntl
    import time

    import docirl.utils as u

    real = fcntl.flock

    def slow(fd, op):
        time.sleep(delay)
        return real(fd, op)

    fcntl.flock = slow
    with open(out, "a") as log:
        for _ in range(rounds):
            try:
                with u.directory_lock(run):
                    start = time.monotonic()
                    time.sleep(0.02)
                    log.write(f"{start} {time.monotonic()}\n")
                    log.flush()
            except u.AlreadyRunningError:
                time.sleep(0.005)


def test_two_processes_never_hold_one_lock_at_once(tmp_path):
    """The old O_EXCL lock with a stale-lock takeover let a slow process unlink a lock another had just
    taken; with a delay injected between opening and locking, the intervals must still not overlap."""
    import multiprocessing as mp

    run = str(tmp_path / "seed0")
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    with open(lock_path(run), "w") as f:  # start from a lock left by a killed process, as in the race
        f.write(f"{socket.gethostname()} {dead.pid}\n")
    ctx = mp.get_context("fork")
    logs = [str(tmp_path / f"held{i}.txt") for i in range(2)]
    procs = [ctx.Process(target=_contend, args=(run, logs[i], d, 25)) for i, d in enumerate((0.0, 0.03))]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
        assert p.exitcode == 0
    spans = sorted(tuple(map(float, line.split())) for log in logs if os.path.exists(log) for line in open(log))
    assert len(spans) >= 10 and all(os.path.exists(log) for log in logs)  # both got it, often
    assert all(a_end <= b_start for (_, a_end), (b_start, _) in zip(spans, spans[1:]))
    assert not os.path.exists(lock_path(run))


def test_a_flipped_bit_in_a_checked_file_is_refused_naming_it(tmp_path):
    """checkpoint.pt / weights.pt / summary.json: a sha256 recorded at write time, verified before
    parsing (a one-bit flip in a checkpoint once loaded silently and changed the resumed run)."""
    pt, js = str(tmp_path / "checkpoint.pt"), str(tmp_path / "summary.json")
    atomic_torch_save({"w": torch.arange(100.0)}, pt)
    atomic_write_json({"final_return_mean": 13.56}, js, checksum=True)
    for path in (pt, js):
        with open(path, "r+b") as f:
            f.seek(os.path.getsize(path) // 2)
            byte = f.read(1)
            f.seek(-1, 1)
            f.write(bytes([byte[0] ^ 0x01]))
    with pytest.raises(FileFormatError, match="checkpoint.pt: its bytes do not match the sha256"):
        load_torch_state(pt, "a checkpoint")
    with pytest.raises(FileFormatError, match="summary.json: its bytes do not match the sha256"):
        read_json(js, "a summary")


def test_a_kill_between_the_renames_leaves_a_file_that_verifies(tmp_path, monkeypatch):
    """The sidecar lists the old and the new digest while the file is renamed: a kill right before
    or right after the file's rename leaves a pair that verifies."""
    import docirl.utils as u

    pt = str(tmp_path / "state.pt")
    atomic_torch_save({"step": 1}, pt)
    real_replace = os.replace

    def die_before_the_files_rename(src, dst):
        if dst == pt:
            raise KeyboardInterrupt
        return real_replace(src, dst)

    monkeypatch.setattr(u.os, "replace", die_before_the_files_rename)
    with pytest.raises(KeyboardInterrupt):
        atomic_torch_save({"step": 2}, pt)
    monkeypatch.undo()
    assert load_torch_state(pt, "a state") == {"step": 1}
    with open(pt + ".sha256") as f:
        assert len(f.read().split()) == 2  # the old digest and the one that was never renamed in


def test_a_failed_torch_write_names_the_file_and_keeps_the_old_one(tmp_path, monkeypatch):
    pt = str(tmp_path / "checkpoint.pt")
    atomic_torch_save({"step": 1}, pt)

    def full_disk(obj, f, *a, **k):
        raise RuntimeError("[enforce fail at inline_container.cc:672] . PytorchStreamWriter failed writing file")

    monkeypatch.setattr(torch, "save", full_disk)
    with pytest.raises(OSError, match="checkpoint.pt: could not be written .*file-size limit"):
        atomic_torch_save({"step": 2}, pt)
    monkeypatch.undo()
    assert load_torch_state(pt, "a state") == {"step": 1}
    assert sorted(os.listdir(tmp_path)) == ["checkpoint.pt", "checkpoint.pt.sha256"]


def test_heading_anchor_is_github_s():
    assert heading_anchor("Recorded so far (Tables II and III, the frozen settings)") == \
        "recorded-so-far-tables-ii-and-iii-the-frozen-settings"
    assert heading_anchor(" ddm-posterior ") == "ddm-posterior" and heading_anchor("A  b\tc") == "a--b-c"
