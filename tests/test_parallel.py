"""docirl.parallel: order, thread count, and errors that name the job, in this process and in workers."""

import pytest
import torch

from docirl.parallel import default_workers, run_jobs, torch_threads


@pytest.mark.parametrize("workers", [1, 2])
def test_results_in_job_order_with_the_requested_threads(workers):
    jobs = [{"a": i, "b": -i} for i in range(5)]
    assert run_jobs(dict, jobs, workers=workers, progress=False) == jobs
    before = torch.get_num_threads()
    assert run_jobs(torch.get_num_threads, [{}, {}], workers=workers, threads=1, progress=False) == [1, 1]
    assert torch.get_num_threads() == before


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failing_job_is_named(workers):
    jobs = [{}, {"x": 1}]  # int() is 0; int(x=1) raises TypeError
    with pytest.raises(RuntimeError, match=r"demo: job #1 failed") as info:
        run_jobs(int, jobs, workers=workers, desc="demo", progress=False, label=lambda j: f"#{len(j)}")
    assert isinstance(info.value.__cause__, TypeError)


def test_bad_arguments():
    with pytest.raises(ValueError, match="workers must be >= 1"):
        run_jobs(dict, [{}], workers=0, progress=False)
    with pytest.raises(ValueError, match="threads must be >= 1"):
        run_jobs(dict, [{}], threads=0, progress=False)
    assert default_workers("cuda:0") == 1 and default_workers("cpu", n_jobs=1) == 1
    with torch_threads(1):
        assert torch.get_num_threads() == 1
