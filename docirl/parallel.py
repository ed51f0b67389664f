"""Independent jobs (IRL runs, dynamics fits) side by side in worker processes.

On a CPU, one SAC or dynamics-model job barely profits from a second torch thread (small matmuls,
fixed per-step cost: ``bench/sac_throughput.py`` measures 1.4x from two threads), so N one-thread
jobs in N processes finish about N times sooner than the same jobs one after another. Every job
runs with exactly ``threads`` torch threads, in a worker process or in this one, so its numbers do
not depend on how many workers ran it (a different thread count may change float reduction order).

Workers are started with ``spawn`` (forking a process that already runs torch threads can
deadlock); ``fn`` must therefore be importable (a module-level function of a package).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from typing import Any, Callable, Iterator, Optional, Sequence

import torch
from tqdm.auto import tqdm


def default_workers(device: str = "cpu", n_jobs: Optional[int] = None) -> int:
    """Processes to use: one per CPU core on the CPU, one on a GPU (jobs share the device)."""
    n = 1 if str(device).startswith("cuda") else max(1, os.cpu_count() or 1)
    return max(1, min(n, n_jobs)) if n_jobs else n


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` torch intra-op threads, restoring the previous count afterwards."""
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _call(fn: Callable[..., Any], kwargs: dict, threads: int) -> Any:
    with torch_threads(threads):
        return fn(**kwargs)


def run_jobs(fn: Callable[..., Any], jobs: Sequence[dict], workers: Optional[int] = None, threads: int = 1,
             desc: str = "jobs", progress: bool = True, label: Callable[[dict], str] = str) -> list[Any]:
    """``[fn(**job) for job in jobs]``, ``workers`` at a time, each with ``threads`` torch threads.

    Results come back in the order of ``jobs``. A failing job stops the pool and raises a
    ``RuntimeError`` naming the job (``label(job)``), chained to the worker's exception.
    ``workers=1`` runs in this process (still with ``threads`` threads).
    """
    if threads < 1:
        raise ValueError(f"run_jobs: threads must be >= 1, got {threads}")
    jobs = list(jobs)
    workers = default_workers(n_jobs=len(jobs)) if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"run_jobs: workers must be >= 1, got {workers}")
    bar = tqdm(total=len(jobs), desc=desc, disable=not progress)
    results: list[Any] = [None] * len(jobs)
    try:
        if workers == 1 or len(jobs) <= 1:
            for i, job in enumerate(jobs):
                try:
                    results[i] = _call(fn, job, threads)
                except Exception as exc:
                    raise RuntimeError(f"{desc}: job {label(job)} failed: {exc}") from exc
                bar.update(1)
            return results
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(_call, fn, job, threads): i for i, job in enumerate(jobs)}
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    results[i] = fut.result()
                except Exception as exc:
                    for other in futures:
                        other.cancel()
                    raise RuntimeError(f"{desc}: job {label(jobs[i])} failed: {exc}") from exc
                bar.update(1)
                bar.set_postfix_str(label(jobs[i]))
        return results
    finally:
        bar.close()
