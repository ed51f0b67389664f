"""What every backend of ``docirl.experiments.parallel`` shares: the per-job torch thread count and the one
progress bar over a grid of jobs (the local pool of ``docirl.experiments.parallel``, Ray in
``docirl.experiments.parallel_ray``); a leaf module, so neither backend imports the other."""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

import torch
from tqdm.auto import tqdm


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` torch intra-op threads, restoring the previous count afterwards."""
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


class GridProgress:
    """One progress bar over a grid of jobs: jobs done as the bar, running and failed as its postfix."""

    def __init__(self, total: int, desc: str, progress: bool):
        self.bar = tqdm(total=total, desc=desc, disable=not progress)
        self.running = self.failed = 0
        self.last = ""

    def _show(self) -> None:
        last = f" | last: {self.last}" if self.last else ""
        self.bar.set_postfix_str(f"running {self.running}, failed {self.failed}{last}")

    def set_running(self, n: int) -> None:
        if n != self.running:
            self.running = n
            self._show()

    def done(self, label: str) -> None:
        self.last = label
        self.bar.update(1)
        self._show()

    def fail(self, label: str) -> None:
        self.failed += 1
        self.last = f"{label} FAILED"
        self._show()

    def close(self) -> None:
        self.bar.close()
