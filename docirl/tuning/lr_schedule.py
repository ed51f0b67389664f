"""The DDM's learning-rate schedule, measured on a tuning seed (``DDMConfig.lr_schedule``).

    python -m docirl.tuning.lr_schedule --dataset hopper-medium-v2 --budget cpu --seed 100

Fits the budget's DDM (plain by default, ``--bayesian`` for the Bayesian one) once per schedule
(``constant``, ``cosine``) on the split of seed 0 with the initialisation seed ``--seed`` (a tuning
seed: no reported number uses it), and prints each fit's held-out one-sample and mean-prediction
metrics (``docirl.measure.table1.table1_metrics``) and its wall-clock, as JSON lines. The committed
measurement that chose ``DDMConfig.lr_schedule``: docs/measurement-log.md#ddm-lr-schedule.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Optional

import torch

from docirl.config import Budget, get_budget
from docirl.tuning.choices import check_tuning_seeds

SCHEDULES = ("constant", "cosine")


def measure(dataset: str, budget: Budget, seed: int, bayesian: bool = False, steps: Optional[int] = None,
            rows: Optional[int] = None) -> list[dict]:
    """One dict per schedule: its metrics, fit seconds and the settings."""
    from docirl.paper.data import load_dataset, train_heldout_split
    from docirl.dynamics.ddm import DDM
    from docirl.paper.model_configs import ddm_config_for
    from docirl.measure.table1 import table1_metrics

    b = budget
    check_tuning_seeds([seed], b)
    data = load_dataset(dataset, b, seed=0)
    train, heldout = train_heldout_split(data, b, 0)
    out = []
    for schedule in SCHEDULES:
        cfg = ddm_config_for(b, bayesian=bayesian, lr_schedule=schedule, seed=int(seed))
        model = DDM(data.obs_dim, data.act_dim, cfg)
        start = time.perf_counter()
        model.fit(train, steps=steps, progress=False)
        out.append({"dataset": dataset, "budget": b.name, "seed": int(seed), "bayesian": bayesian,
                    "lr_schedule": schedule, "steps": model.steps_done, "fit_s": time.perf_counter() - start,
                    **table1_metrics(model, heldout, rows=rows, seed=0)})
    return out


def main(argv: Optional[list[str]] = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dataset", default="hopper-medium-v2")
    p.add_argument("--budget", default="cpu")
    p.add_argument("--seed", type=int, default=100)
    p.add_argument("--bayesian", action="store_true")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    for row in measure(args.dataset, get_budget(args.budget), args.seed, args.bayesian):
        print(json.dumps(row))


if __name__ == "__main__":
    main()
