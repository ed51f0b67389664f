"""SAC update throughput on this CPU next to its matmul FLOP bound.

    python bench/sac_throughput.py            # full run (about 2 minutes), writes reports/bench/
    python bench/sac_throughput.py --quick    # seconds; a smoke check, numbers not for citing

For the SAC of docirl.rl.sac (2x256 ReLU actor and twin critics, batch 256, obs 17 / act 6, the
HalfCheetah/Walker2d shape) it measures updates/s on 1 and on 2 torch threads, and in the same run
the machine's matmul rate (torch.mm on a large and on a SAC-sized shape). The FLOPs of one update
are counted analytically (forward + backward of critics, actor and target; see ``update_flops``)
and cross-checked with torch's FlopCounterMode. bound = matmul rate / FLOPs per update; the ratio
measured / bound says how much of the time goes to matmuls. A second timing with tiny (8-wide)
nets measures the per-update cost that does not scale with FLOPs (op dispatch, autograd, Adam,
Polyak, elementwise ops), which explains most of the gap.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time

import torch
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from docirl.rl.sac import SAC, SACConfig  # noqa: E402
from docirl.reporting import busy_cores, cpu_model  # noqa: E402
from docirl.utils import atomic_write_json  # noqa: E402

OBS, ACT, BATCH, HIDDEN = 17, 6, 256, 256


def linear_flops(batch: int, dims: list[int]) -> list[int]:
    """Forward matmul FLOPs 2·B·in·out of each layer of an MLP with widths ``dims``."""
    return [2 * batch * a * b for a, b in zip(dims[:-1], dims[1:])]


def update_flops(obs=OBS, act=ACT, batch=BATCH, hidden=HIDDEN, n_critics=2) -> dict[str, int]:
    """Matmul FLOPs of one ``SAC.update`` (2 hidden layers; backward = 2x forward per layer, minus
    the input gradient of a first layer whose input needs none).

    target:  actor fwd on s' + n critics fwd on (s', a')            F_a + n F_c       (no grad)
    critic:  n critics fwd + bwd (weights; inputs except layer 1)   n (3 F_c - x_c)
    actor:   actor fwd, n critics fwd + bwd w.r.t. inputs only,      F_a + 2 n F_c
             actor bwd (weights; inputs except layer 1)              + 2 F_a - x_a
    """
    fa = linear_flops(batch, [obs, hidden, hidden, 2 * act])
    fc = linear_flops(batch, [obs + act, hidden, hidden, 1])
    F_a, F_c, x_a, x_c = sum(fa), sum(fc), fa[0], fc[0]
    parts = {
        "target": F_a + n_critics * F_c,
        "critic_step": n_critics * (3 * F_c - x_c),
        "actor_step": F_a + 2 * n_critics * F_c + 2 * F_a - x_a,
    }
    parts["total"] = sum(parts.values())
    return parts


def counted_flops(agent: SAC, batch: dict) -> int:
    """FLOPs of one update as torch's FlopCounterMode counts them (mm, addmm, bmm, baddbmm)."""
    with FlopCounterMode(display=False) as counter:
        agent.update(batch)
    return int(counter.get_total_flops())


def random_batch(g: torch.Generator, obs=OBS, act=ACT, batch=BATCH) -> dict:
    return {"observations": torch.randn(batch, obs, generator=g),
            "actions": torch.rand(batch, act, generator=g) * 2 - 1,
            "next_observations": torch.randn(batch, obs, generator=g),
            "rewards": torch.randn(batch, generator=g), "terminals": torch.zeros(batch)}


def time_updates(hidden: int, seconds: float, warmup: int = 20) -> float:
    """Updates per second of a SAC with ``hidden``-wide nets on fixed random batches."""
    torch.manual_seed(0)
    agent = SAC(OBS, ACT, SACConfig(hidden=(hidden, hidden), batch_size=BATCH))
    g = torch.Generator().manual_seed(0)
    batches = [random_batch(g) for _ in range(8)]
    for i in range(warmup):
        agent.update(batches[i % 8])
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        agent.update(batches[n % 8])
        n += 1
    return n / (time.perf_counter() - start)


def matmul_gflops(m: int, k: int, n: int, seconds: float) -> float:
    """GFLOP/s of ``torch.mm`` on [m, k] @ [k, n] (float32)."""
    a, b = torch.randn(m, k), torch.randn(k, n)
    out = torch.empty(m, n)
    for _ in range(3):
        torch.mm(a, b, out=out)
    reps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        torch.mm(a, b, out=out)
        reps += 1
    return 2 * m * k * n * reps / (time.perf_counter() - start) / 1e9


def hardware() -> dict:
    model = cpu_model()
    try:
        load = os.getloadavg()
    except OSError:
        load = (float("nan"),) * 3
    return {"cpu_model": model, "logical_cpus": os.cpu_count(), "torch": torch.__version__,
            "python": platform.python_version(), "platform": platform.platform(),
            "loadavg_1_5_15": [round(x, 2) for x in load], "busy_cores_other": round(busy_cores(), 2)}


def run(quick: bool) -> dict:
    secs = 0.5 if quick else 8.0
    flops = update_flops()
    g = torch.Generator().manual_seed(1)
    counted = counted_flops(SAC(OBS, ACT, SACConfig(hidden=(HIDDEN, HIDDEN))), random_batch(g))
    if abs(counted - flops["total"]) > 0.02 * flops["total"]:
        raise RuntimeError(f"analytic FLOPs {flops['total']} disagree with FlopCounterMode {counted}")
    result = {"date": datetime.datetime.now().isoformat(timespec="seconds"), "quick": quick,
              "hardware": hardware(), "shape": {"obs": OBS, "act": ACT, "batch": BATCH,
                                                 "hidden": [HIDDEN, HIDDEN], "critics": 2},
              "flops_per_update": flops, "flops_counted": counted, "threads": {}}
    for threads in (1, 2):
        torch.set_num_threads(threads)
        big = matmul_gflops(2048, 2048, 2048, secs)
        sac_mm = matmul_gflops(BATCH, HIDDEN, HIDDEN, secs)
        warmup = 3 if quick else 20
        ups = time_updates(HIDDEN, 2 * secs, warmup)
        tiny = time_updates(8, secs, warmup)
        bound = sac_mm * 1e9 / flops["total"]
        overhead = 1.0 / tiny  # seconds per update that do not scale with FLOPs
        result["threads"][str(threads)] = {
            "updates_per_s": ups, "matmul_gflops_2048": big, "matmul_gflops_256x256x256": sac_mm,
            "bound_updates_per_s_sac_mm": bound, "bound_updates_per_s_large_mm": big * 1e9 / flops["total"],
            "ratio_to_bound": ups / bound, "achieved_gflops": ups * flops["total"] / 1e9,
            "tiny_net_updates_per_s": tiny,
            "model_updates_per_s": 1.0 / (overhead + 1.0 / bound),
        }
    return result


def markdown(r: dict) -> str:
    hw, f = r["hardware"], r["flops_per_update"]
    lines = [
        "# SAC update throughput vs the matmul FLOP bound", "",
        f"Date {r['date']} · `bench/sac_throughput.py{' --quick' if r['quick'] else ''}`", "",
        *(["**Quick smoke run: timings too short to cite.**", ""] if r["quick"] else []),
        *([f"**The machine was busy (other processes used {hw['busy_cores_other']:.2f} cores just before "
           "the run): these numbers are contaminated; rerun on an idle machine.**", ""]
          if hw["busy_cores_other"] > 0.2 else []),
        f"Hardware: {hw['cpu_model']}, {hw['logical_cpus']} logical CPUs, torch {hw['torch']}, "
        f"Python {hw['python']}; cores used by other processes in the 2 s before the run: "
        f"{hw['busy_cores_other']:.2f} (load average {hw['loadavg_1_5_15']}, which lags by minutes).", "",
        f"Shape: obs {r['shape']['obs']}, act {r['shape']['act']}, batch {r['shape']['batch']}, "
        f"2x{HIDDEN} ReLU actor and twin critics (one batched baddbmm ensemble).", "",
        f"Matmul FLOPs per update (analytic): target {f['target'] / 1e6:.1f} M + critic step "
        f"{f['critic_step'] / 1e6:.1f} M + actor step {f['actor_step'] / 1e6:.1f} M = "
        f"**{f['total'] / 1e6:.1f} MFLOP** (FlopCounterMode: {r['flops_counted'] / 1e6:.1f} M).", "",
        "| threads | updates/s | achieved GFLOP/s | mm 2048³ GFLOP/s | mm 256³ GFLOP/s | bound (256³) upd/s "
        "| ratio | tiny-net upd/s | overhead + FLOPs model upd/s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for t, m in r["threads"].items():
        lines.append(
            f"| {t} | {m['updates_per_s']:.1f} | {m['achieved_gflops']:.1f} | {m['matmul_gflops_2048']:.1f} | "
            f"{m['matmul_gflops_256x256x256']:.1f} | {m['bound_updates_per_s_sac_mm']:.1f} | "
            f"{m['ratio_to_bound']:.2f} | {m['tiny_net_updates_per_s']:.1f} | {m['model_updates_per_s']:.1f} |")
    one, two = r["threads"]["1"], r["threads"]["2"]
    residual = 1.0 / one["updates_per_s"] - 1.0 / one["model_updates_per_s"]
    lines += [
        "", "## Reading it", "",
        f"The bound assumes every FLOP runs at the SAC-sized torch.mm rate. The measured update reaches "
        f"{one['ratio_to_bound']:.0%} of it on one thread ({two['ratio_to_bound']:.0%} on two). The gap "
        "is per-update work that does not scale with FLOPs: the same update with 8-wide nets "
        f"(negligible FLOPs) still runs only {one['tiny_net_updates_per_s']:.0f}/s, i.e. "
        f"{1e3 / one['tiny_net_updates_per_s']:.2f} ms of op dispatch, autograd bookkeeping, three Adam "
        "steps, the Polyak lerp, tanh/log-prob elementwise work and Python per update. Adding that "
        f"fixed cost to the FLOP time (last column) predicts {one['model_updates_per_s']:.0f}/s against "
        f"{one['updates_per_s']:.0f}/s measured; the remaining {1e3 * residual:+.2f} ms per update is "
        "the part of the matmuls that runs below the square 256³ rate (the backward pass's transposed "
        "operands, the thin 23→256 and 256→1 / 256→12 layers) and the elementwise work on "
        "256-wide activations that the tiny nets do not have.", "",
        f"Two threads: large matmuls speed up {two['matmul_gflops_2048'] / one['matmul_gflops_2048']:.2f}x, "
        f"256³ matmuls {two['matmul_gflops_256x256x256'] / one['matmul_gflops_256x256x256']:.2f}x, SAC "
        f"updates {two['updates_per_s'] / one['updates_per_s']:.2f}x: small per-call work and the fixed "
        "per-update cost split poorly across threads, so with two cores two one-thread runs side by "
        "side tend to give more total updates than one two-thread run (not measured here).", "",
    ]
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="short timings (a smoke check)")
    parser.add_argument("--out", default="reports/bench", help="folder for sac_throughput.md/.json")
    args = parser.parse_args(argv)
    result = run(args.quick)
    os.makedirs(args.out, exist_ok=True)
    atomic_write_json(result, os.path.join(args.out, "sac_throughput.json"))
    md_path = os.path.join(args.out, "sac_throughput.md")
    with open(md_path + ".tmp", "w") as f:
        f.write(markdown(result))
    os.replace(md_path + ".tmp", md_path)
    print(markdown(result))


if __name__ == "__main__":
    main()
