"""The runs command line refuses a bad argument before it writes or locks anything."""

import os

import pytest

from docirl.experiments import runs
from docirl.experiments.arguments import device_error, seed_error


@pytest.mark.parametrize("argv, message", [
    (["--dataset", "../../../../x"], "--dataset"),
    (["--dataset", "foo"], "--dataset"),
    (["--method", "nope"], "--method"),
    (["--seed", "-1"], "--seed -1"),
    (["--seed", "12345678901234567890"], "--seed"),
    (["--device", "tpu"], "--device 'tpu'"),
    (["--budget", "nope"], "--budget"),
    (["--threads", "0"], "--threads"),
])
def test_a_bad_argument_is_named_and_nothing_is_written(tmp_path, argv, message):
    base = {"--method": "mlirl", "--dataset": "hopper-medium-v2", "--budget": "smoke", "--seed": "0"}
    for flag, value in zip(argv[::2], argv[1::2]):
        base[flag] = value
    args = [x for kv in base.items() for x in kv] + ["--out", str(tmp_path / "results")]
    with pytest.raises(SystemExit, match=message.replace("'", ".")):
        runs.main(args)
    assert not os.path.exists(tmp_path / "results")
    # where the run of a dataset named ``../../../../x`` would land: <results>/smoke/irl/../../../../x/...
    escaped = os.path.normpath(runs.run_dir(str(tmp_path / "results"), "smoke", base["--dataset"], "mlirl", 0))
    assert not os.path.exists(escaped)


def test_cuda_without_a_gpu_is_refused_by_name(monkeypatch):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert "torch sees no CUDA device" in device_error("cuda")
    assert device_error("cpu") is None and seed_error(0) is None and seed_error(2**31 - 1) is None
