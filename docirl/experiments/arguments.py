"""Checks of the command lines' arguments, made before anything is written or locked: each returns
the problem (naming the argument and what was expected) or None."""

from __future__ import annotations

import re
from typing import Optional

SEED_MAX = 2**31 - 1
"""The largest seed: every generator a run seeds (numpy, torch, the environments) takes it."""
DEVICE_PATTERN = re.compile(r"^(cpu|cuda(:\d+)?)$")


def seed_error(seed: int, flag: str = "--seed") -> Optional[str]:
    if not 0 <= int(seed) <= SEED_MAX:
        return f"{flag} {seed}: expected an integer from 0 to {SEED_MAX}"
    return None


def device_error(device: str, flag: str = "--device") -> Optional[str]:
    """``cpu``, or ``cuda`` / ``cuda:<k>`` when torch sees such a GPU."""
    if not DEVICE_PATTERN.match(str(device)):
        return f"{flag} {device!r}: expected cpu, cuda or cuda:<index>"
    if device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            return f"{flag} {device!r}: torch sees no CUDA device here (torch {torch.__version__}); use --device cpu"
        index = int(device.partition(":")[2] or 0)
        if index >= torch.cuda.device_count():
            return f"{flag} {device!r}: only {torch.cuda.device_count()} CUDA device(s) here"
    return None


def run_argument_error(method: str, dataset: str, budget: str, seed: int, device: str, threads: int = 1) -> Optional[str]:
    """The first problem with ``python -m docirl.experiments.runs``'s arguments, or None."""
    from docirl.config import ALL_DATASETS, BUDGETS
    from docirl.irl.methods import canonical_method

    if budget not in BUDGETS:
        return f"--budget {budget!r}: expected one of {sorted(BUDGETS)}"
    if dataset not in ALL_DATASETS:
        return f"--dataset {dataset!r}: expected one of {list(ALL_DATASETS)}"
    try:
        canonical_method(method)
    except KeyError as exc:
        return f"--method: {exc.args[0]}"
    if threads < 1:
        return f"--threads {threads}: expected >= 1"
    return seed_error(seed) or device_error(device)
