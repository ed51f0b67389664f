"""Train a behaviour policy with SAC in the real environment (resumable).

    python -m docirl.policies.train --task hopper --out runs/behaviour/hopper [--steps N]

Run it again with the same arguments after an interruption and it resumes from
``<out>/checkpoint.pt``. The task is recorded in ``<out>/config.json``: resuming the run with
another ``--task`` is refused, and ``docirl.policies.select`` checks it.
"""

from __future__ import annotations

import argparse

import torch

from docirl.envs import get_task, make_env
from docirl.rl.online import OnlineConfig, train_online


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", required=True, help="hopper, halfcheetah, walker2d or ant")
    parser.add_argument("--out", required=True, help="run directory (created; resumed if present)")
    parser.add_argument("--steps", type=int, default=1_000_000, help="total environment steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    parser.add_argument("--save-buffer", action="store_true", help="also checkpoint the replay buffer")
    parser.add_argument("--stop-after-hours", type=float, default=None,
                        help="checkpoint and exit after this much wall time")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    spec = get_task(args.task)  # validates the name
    config = OnlineConfig(total_steps=args.steps, seed=args.seed, save_buffer=args.save_buffer)
    train_online(lambda: make_env(spec.name), args.out, config,
                 stop_after_seconds=None if args.stop_after_hours is None else args.stop_after_hours * 3600,
                 info={"task": spec.name, "env_id": spec.gym_id})


if __name__ == "__main__":
    main()
