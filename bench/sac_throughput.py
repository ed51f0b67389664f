"""SAC update throughput per seed: precision (fp32 / bf16) x seeds batched (1, 5, 10), side by side.

    python bench/sac_throughput.py            # full run (about 2-3 minutes), writes reports/bench/
    python bench/sac_throughput.py --quick    # seconds; a smoke check, numbers not for citing

For the SAC of docirl.rl (2x256 ReLU actor and twin critics, batch 256 per seed, obs 17 / act 6,
the HalfCheetah/Walker2d shape) it times, in one run, today's single-seed ``SAC`` (fp32 and bf16
autocast, 1 thread; fp32 also on 2 threads) and ``SeedBatchedSAC`` with S = 1, 5, 10 seeds in fp32
and bf16 on 1 thread. The variants are timed round-robin in short windows, so all of them see the
same machine load; each reports the median over the rounds of its wall-clock rate and of its rate
per CPU-second of this process (time.process_time: on one thread this discounts the time the OS
gave other processes; what it cannot discount is the memory bandwidth and cache they share).

Next to them: the matmul rate of each precision (torch.mm 256³ and 2048³, torch.baddbmm on the
batched hidden-layer shape), the FLOPs of one update counted analytically (``update_flops``,
cross-checked with torch's FlopCounterMode), the resulting FLOP bound of each variant, and the
same updates with tiny (8-wide) nets, whose time is the per-update cost that does not scale with
the network (op dispatch, autograd, Python, per-seed noise draws).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time

import torch
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from docirl.rl.batched_sac import SeedBatchedSAC  # noqa: E402
from docirl.rl.sac import SAC, SACConfig  # noqa: E402
from docirl.experiments.reporting import busy_cores, cpu_model  # noqa: E402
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


def random_batch(g: torch.Generator, seeds: int = 0, obs=OBS, act=ACT, batch=BATCH) -> dict:
    """A random SAC batch; with ``seeds`` > 0 a seed-batched one ``[seeds, batch, ...]``."""
    lead = (seeds,) if seeds else ()
    return {"observations": torch.randn(*lead, batch, obs, generator=g),
            "actions": torch.rand(*lead, batch, act, generator=g) * 2 - 1,
            "next_observations": torch.randn(*lead, batch, obs, generator=g),
            "rewards": torch.randn(*lead, batch, generator=g), "terminals": torch.zeros(*lead, batch)}


class Variant:
    """One (implementation, precision, seeds, threads) setting with its agent and fixed batches."""

    def __init__(self, impl: str, precision: str, seeds: int, threads: int, hidden: int = HIDDEN):
        self.impl, self.precision, self.seeds, self.threads, self.hidden = impl, precision, seeds, threads, hidden
        cfg = SACConfig(hidden=(hidden, hidden), batch_size=BATCH, precision=precision)
        torch.manual_seed(0)
        if impl == "SAC":
            if seeds != 1:
                raise ValueError("the single-seed SAC trains one seed")
            self.agent = SAC(OBS, ACT, cfg)
        else:
            self.agent = SeedBatchedSAC(OBS, ACT, list(range(seeds)), cfg)
        g = torch.Generator().manual_seed(0)
        self.batches = [random_batch(g, 0 if impl == "SAC" else seeds) for _ in range(4)]
        self.n = 0
        self.wall: list[float] = []  # per-seed updates/s of each window
        self.cpu: list[float] = []  # per-seed updates per CPU-second of each window

    def key(self) -> str:
        return f"{self.impl}/{self.precision}/S={self.seeds}/threads={self.threads}"

    def window(self, seconds: float) -> None:
        """Updates for about ``seconds``; records the per-seed wall and CPU-time rates."""
        torch.set_num_threads(self.threads)
        n, w0, c0 = 0, time.perf_counter(), time.process_time()
        while time.perf_counter() - w0 < seconds or n < 2:
            self.agent.update(self.batches[self.n % 4])
            self.n += 1
            n += 1
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        self.wall.append(n * self.seeds / wall)
        self.cpu.append(n * self.seeds / max(cpu, 1e-9))
        torch.set_num_threads(1)


def round_robin(variants: list[Variant], rounds: int, seconds: float, warmup: int) -> None:
    """Warm every variant up, then time them in turn, ``rounds`` times ``seconds`` each."""
    for v in variants:
        torch.set_num_threads(v.threads)
        for i in range(warmup):
            v.agent.update(v.batches[i % 4])
        torch.set_num_threads(1)
    for _ in range(rounds):
        for v in variants:
            v.window(seconds)


def matmul_gflops(m: int, k: int, n: int, seconds: float, dtype=torch.float32, groups: int = 0) -> float:
    """GFLOP/s per CPU-second of ``torch.mm`` on [m, k] @ [k, n] (or ``torch.baddbmm`` over ``groups``
    such products with a bias, as a seed-batched layer runs) in ``dtype``, on the current threads."""
    lead = (groups,) if groups else ()
    a, b = torch.randn(*lead, m, k).to(dtype), torch.randn(*lead, k, n).to(dtype)
    bias = torch.randn(*lead, 1, n).to(dtype)
    op = (lambda: torch.baddbmm(bias, a, b)) if groups else (lambda: torch.mm(a, b))
    for _ in range(3):
        op()
    reps, start = 0, time.process_time()  # CPU time of this (one-thread) process, as the CPU rates
    while time.process_time() - start < seconds:
        op()
        reps += 1
    return 2 * m * k * n * max(groups, 1) * reps / (time.process_time() - start) / 1e9


def param_counts(obs=OBS, act=ACT, hidden=HIDDEN, n_critics=2) -> dict[str, int]:
    """Parameters of one seed's actor and of its critics (all ``n_critics``; the targets as many)."""
    def count(dims):
        return sum(a * b + b for a, b in zip(dims[:-1], dims[1:]))
    return {"actor": count([obs, hidden, hidden, 2 * act]),
            "critics": n_critics * count([obs + act, hidden, hidden, 1])}


def weight_traffic_bytes(precision: str) -> int:
    """Bytes of memory one seed-update moves for its weights alone (not activations): fused Adam
    reads weight, gradient and two moments and writes three (28 B per parameter of actor and
    critics); the Polyak average reads target and critic and writes the target (12 B per critic
    parameter); in bf16 the casts of the actor (once), critics (twice) and targets (once) read 4 B
    and write 2 B each, and every bf16 weight gradient is written, read back and written as fp32 (8 B)."""
    n = param_counts()
    pa, pc = n["actor"], n["critics"]
    total = 28 * (pa + pc) + 12 * pc
    if precision == "bf16":
        total += 6 * (pa + 3 * pc) + 8 * (pa + pc)
    return total


def copy_gbps(seconds: float, mib: int = 64) -> float:
    """Memory bandwidth of one thread: GB read + written per CPU-second by ``copy_`` of a ``mib`` MiB
    float32 tensor."""
    src = torch.randn(mib * 2**18)
    dst = torch.empty_like(src)
    dst.copy_(src)
    reps, start = 0, time.process_time()
    while time.process_time() - start < seconds:
        dst.copy_(src)
        reps += 1
    return 2 * src.numel() * 4 * reps / (time.process_time() - start) / 1e9


class OtherCores:
    """Cores other processes kept busy between ``start()`` and ``stop()`` (``/proc/stat``)."""

    @staticmethod
    def _snapshot() -> tuple[float, float, float]:
        with open("/proc/stat") as f:
            fields = [float(x) for x in f.readline().split()[1:]]
        idle = fields[3] + (fields[4] if len(fields) > 4 else 0.0)
        return sum(fields) - idle, time.process_time(), time.perf_counter()

    def start(self) -> None:
        try:
            self.t0 = self._snapshot()
        except (OSError, ValueError, IndexError):
            self.t0 = None

    def stop(self) -> float:
        if self.t0 is None:
            return float("nan")
        (b0, o0, w0), (b1, o1, w1) = self.t0, self._snapshot()
        return max(0.0, ((b1 - b0) / os.sysconf("SC_CLK_TCK") - (o1 - o0)) / (w1 - w0))


def hardware() -> dict:
    model = cpu_model()
    try:
        load = os.getloadavg()
    except OSError:
        load = (float("nan"),) * 3
    return {"cpu_model": model, "logical_cpus": os.cpu_count(), "torch": torch.__version__,
            "python": platform.python_version(), "platform": platform.platform(),
            "loadavg_1_5_15": [round(x, 2) for x in load], "busy_cores_other": round(busy_cores(), 2)}


def median(xs: list[float]) -> float:
    return float(statistics.median(xs))


def run(quick: bool) -> dict:
    secs = 0.3 if quick else 1.5
    rounds = 2 if quick else 6
    warmup = 3 if quick else 10
    flops = update_flops()
    g = torch.Generator().manual_seed(1)
    counted = counted_flops(SAC(OBS, ACT, SACConfig(hidden=(HIDDEN, HIDDEN))), random_batch(g))
    if abs(counted - flops["total"]) > 0.02 * flops["total"]:
        raise RuntimeError(f"analytic FLOPs {flops['total']} disagree with FlopCounterMode {counted}")
    hw = hardware()  # busy cores of other processes in the 2 s before the run
    torch.set_num_threads(1)
    during = OtherCores()
    during.start()
    mm = {}
    for name, dtype in (("fp32", torch.float32), ("bf16", torch.bfloat16)):
        mm[name] = {"mm_256x256x256": matmul_gflops(BATCH, HIDDEN, HIDDEN, secs, dtype),
                    "mm_2048x2048x2048": matmul_gflops(2048, 2048, 2048, secs, dtype),
                    "baddbmm_20x256x256x256": matmul_gflops(BATCH, HIDDEN, HIDDEN, secs, dtype, groups=20)}
    bandwidth = copy_gbps(secs)
    seeds_list = (1, 5, 10)
    variants = [Variant("SAC", "fp32", 1, 1), Variant("SAC", "bf16", 1, 1), Variant("SAC", "fp32", 1, 2)]
    variants += [Variant("SeedBatchedSAC", p, s, 1) for p in ("fp32", "bf16") for s in seeds_list]
    round_robin(variants, rounds, secs, warmup)
    # the same updates with 8-wide nets: the per-update cost that does not scale with the network
    tiny = [Variant("SAC", "fp32", 1, 1, hidden=8)]
    tiny += [Variant("SeedBatchedSAC", p, s, 1, hidden=8) for p in ("fp32", "bf16") for s in seeds_list]
    round_robin(tiny, max(2, rounds // 2), secs / 2, warmup)
    other_during = during.stop()
    tiny_cpu = {(v.impl, v.precision, v.seeds): median(v.cpu) for v in tiny}

    base = next(v for v in variants if (v.impl, v.precision, v.threads) == ("SAC", "fp32", 1))
    base_wall, base_cpu = median(base.wall), median(base.cpu)
    entries = []
    for v in variants:
        rate_mm = mm[v.precision]["baddbmm_20x256x256x256" if v.impl != "SAC" else "mm_256x256x256"] * v.threads
        t_cpu = tiny_cpu.get((v.impl, v.precision, v.seeds))
        entries.append({
            "impl": v.impl, "precision": v.precision, "seeds": v.seeds, "threads": v.threads,
            "updates_per_s_per_seed": median(v.wall), "updates_per_cpu_s_per_seed": median(v.cpu),
            "wall_rates_per_round": v.wall, "cpu_rates_per_round": v.cpu, "updates_timed": v.n,
            "speedup_vs_sac_fp32_1thread_wall": median(v.wall) / base_wall,
            "speedup_vs_sac_fp32_1thread_cpu": median(v.cpu) / base_cpu,
            "flop_bound_updates_per_s_per_seed": rate_mm * 1e9 / flops["total"],
            "tiny_net_updates_per_cpu_s_per_seed": t_cpu,
        })
    one_thread = [e for e in entries if e["threads"] == 1]
    best_wall = max(one_thread, key=lambda e: e["updates_per_s_per_seed"])
    best_cpu = max(one_thread, key=lambda e: e["updates_per_cpu_s_per_seed"])
    return {"date": datetime.datetime.now().isoformat(timespec="seconds"), "quick": quick,
            "hardware": {**hw, "busy_cores_other_during_run": round(other_during, 2)},
            "shape": {"obs": OBS, "act": ACT, "batch_per_seed": BATCH, "hidden": [HIDDEN, HIDDEN], "critics": 2},
            "timing": {"rounds": rounds, "seconds_per_window": secs, "warmup_updates": warmup,
                       "statistic": "median over rounds"},
            "flops_per_update_per_seed": flops, "flops_counted": counted, "matmul_gflops": mm,
            "copy_bandwidth_gbps": bandwidth, "params_per_seed": param_counts(),
            "weight_traffic_bytes_per_seed_update": {p: weight_traffic_bytes(p) for p in ("fp32", "bf16")},
            "variants": entries,
            "floor": {"baseline": "SAC fp32 1 thread", "baseline_updates_per_s": base_wall,
                      "baseline_updates_per_cpu_s": base_cpu,
                      "best_wall": {k: best_wall[k] for k in ("impl", "precision", "seeds", "threads")},
                      "best_wall_speedup": best_wall["speedup_vs_sac_fp32_1thread_wall"],
                      "best_cpu": {k: best_cpu[k] for k in ("impl", "precision", "seeds", "threads")},
                      "best_cpu_speedup": best_cpu["speedup_vs_sac_fp32_1thread_cpu"],
                      "required": 3.0, "aim": 5.0}}


def markdown(r: dict) -> str:
    hw, f, mm, fl = r["hardware"], r["flops_per_update_per_seed"], r["matmul_gflops"], r["floor"]
    busy = max(hw["busy_cores_other"], hw["busy_cores_other_during_run"])
    lines = [
        "# SAC update throughput per seed: precision x seeds batched", "",
        f"Date {r['date']} · `bench/sac_throughput.py{' --quick' if r['quick'] else ''}`", "",
        *(["**Quick smoke run: timings too short to cite.**", ""] if r["quick"] else []),
        *([f"**The machine was busy: other processes used {hw['busy_cores_other']:.2f} cores in the 2 s "
           f"before the run and {hw['busy_cores_other_during_run']:.2f} cores on average during it (of "
           f"{hw['logical_cpus']}). All variants were timed round-robin under the same load, so their "
           "ratios are comparable; absolute rates are lower than on an idle machine.**", ""]
          if busy > 0.2 else []),
        f"Hardware: {hw['cpu_model']}, {hw['logical_cpus']} logical CPUs, torch {hw['torch']}, "
        f"Python {hw['python']}; load average at the start {hw['loadavg_1_5_15']}.", "",
        f"Shape: obs {r['shape']['obs']}, act {r['shape']['act']}, batch {r['shape']['batch_per_seed']} per "
        f"seed, 2x{HIDDEN} ReLU actor and twin critics. Matmul FLOPs of one update of one seed "
        f"(analytic): {f['total'] / 1e6:.1f} M (FlopCounterMode: {r['flops_counted'] / 1e6:.1f} M).", "",
        f"Timing: {r['timing']['rounds']} rounds, each variant {r['timing']['seconds_per_window']} s per "
        "round in turn (round-robin), median over rounds. *wall*: updates x seeds per second of wall "
        "clock; *CPU*: per CPU-second of this process.", "",
        "## Matmul rate of each precision (one thread, GFLOP per CPU-second)", "",
        "| precision | mm 256³ | mm 2048³ | baddbmm 20 x 256³ (a batched hidden layer, S=10 critics) |",
        "|---|---|---|---|",
    ]
    for p, m in mm.items():
        lines.append(f"| {p} | {m['mm_256x256x256']:.0f} | {m['mm_2048x2048x2048']:.0f} | "
                     f"{m['baddbmm_20x256x256x256']:.0f} |")
    lines += [
        "", "## Updates per second per seed", "",
        "| implementation | precision | seeds S | threads | wall upd/s/seed | CPU upd/s/seed | x SAC fp32 (wall) "
        "| x SAC fp32 (CPU) | FLOP bound upd/s/seed | tiny-net CPU upd/s/seed |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in r["variants"]:
        tiny = e["tiny_net_updates_per_cpu_s_per_seed"]
        lines.append(
            f"| {e['impl']} | {e['precision']} | {e['seeds']} | {e['threads']} | {e['updates_per_s_per_seed']:.1f} | "
            f"{e['updates_per_cpu_s_per_seed']:.1f} | {e['speedup_vs_sac_fp32_1thread_wall']:.2f} | "
            f"{e['speedup_vs_sac_fp32_1thread_cpu']:.2f} | {e['flop_bound_updates_per_s_per_seed']:.0f} | "
            f"{'' if tiny is None else f'{tiny:.0f}'} |")
    bw, bc = fl["best_wall"], fl["best_cpu"]
    lines += [
        "", "## Against the floor", "",
        f"Baseline: today's `SAC`, fp32, one thread: {fl['baseline_updates_per_s']:.1f} updates/s wall "
        f"({fl['baseline_updates_per_cpu_s']:.1f} per CPU-second). Best one-thread variant by wall clock: "
        f"{bw['impl']} {bw['precision']} S={bw['seeds']}, **{fl['best_wall_speedup']:.2f}x** per seed; by CPU "
        f"time: {bc['impl']} {bc['precision']} S={bc['seeds']}, **{fl['best_cpu_speedup']:.2f}x** "
        f"(floor {fl['required']:.0f}x, aim {fl['aim']:.0f}x): the floor is "
        f"**{'met' if max(fl['best_wall_speedup'], fl['best_cpu_speedup']) >= fl['required'] else 'not met'}** "
        "in this run.", "",
    ]
    lines += reading(r)
    return "\n".join(lines)


def reading(r: dict) -> list[str]:
    """Where the time goes, from the numbers of this run."""
    by = {(e["impl"], e["precision"], e["seeds"], e["threads"]): e for e in r["variants"]}
    base = by[("SAC", "fp32", 1, 1)]
    out = ["## Where the remaining time goes", ""]
    tr, bw = r["weight_traffic_bytes_per_seed_update"], r["copy_bandwidth_gbps"]
    for key in (("SAC", "fp32", 1, 1), ("SeedBatchedSAC", "bf16", 5, 1), ("SeedBatchedSAC", "bf16", 10, 1)):
        e = by[key]
        ms = 1e3 / e["updates_per_cpu_s_per_seed"]
        mm_ms = 1e3 / e["flop_bound_updates_per_s_per_seed"]
        fixed_ms = 1e3 / e["tiny_net_updates_per_cpu_s_per_seed"]
        rest = ms - mm_ms - fixed_ms
        out.append(f"- {key[0]} {key[1]} S={key[2]}: {ms:.2f} ms of CPU per seed-update = matmuls at the "
                   f"measured rate {mm_ms:.2f} ms + fixed per-update cost (tiny nets) {fixed_ms:.2f} ms + "
                   f"the rest {rest:.2f} ms (negative: the matmuls ran faster in the update than in the "
                   "isolated timing, or overlap with the fixed cost)." if rest < 0 else
                   f"- {key[0]} {key[1]} S={key[2]}: {ms:.2f} ms of CPU per seed-update = matmuls at the "
                   f"measured rate {mm_ms:.2f} ms + fixed per-update cost (tiny nets) {fixed_ms:.2f} ms + "
                   f"the rest {rest:.2f} ms.")
    out += [
        "",
        "The fixed cost (op dispatch, autograd, Python, three optimiser calls) is what batching seeds "
        "divides by S: it is paid once per batched update. bf16 makes the matmuls several times faster "
        "(table above). What is left, *the rest*, grows with S x network size and is memory traffic "
        "rather than arithmetic. Each seed-update moves every float32 weight several times: fused Adam "
        "(28 bytes per parameter), the Polyak average of the targets and, in bf16, the per-step casts to "
        "bfloat16 and the float32 copies of the bfloat16 weight gradients: "
        f"{tr['fp32'] / 1e6:.1f} MB in fp32 and {tr['bf16'] / 1e6:.1f} MB in bf16 for "
        f"{r['params_per_seed']['actor'] + r['params_per_seed']['critics']} parameters per seed "
        f"(`weight_traffic_bytes`), i.e. {1e3 * tr['bf16'] / (bw * 1e9):.2f} ms per seed-update at the "
        f"{bw:.1f} GB/s one thread copied at in this run; on top come the elementwise passes over the "
        "256-wide activations (bias, ReLU and its backward). These run at memory bandwidth, which the "
        "other processes on the machine share, so this part rises most under load. Reducing it further "
        "needs fused kernels (bias + ReLU + cast in one pass, a compiled update) or lower-precision "
        "optimiser state (which would change results).",
        "",
        f"Two threads: today's SAC runs {by[('SAC', 'fp32', 1, 2)]['updates_per_s_per_seed'] / base['updates_per_s_per_seed']:.2f}x "
        "its one-thread wall rate on two threads; with two cores, seed batching on one thread per "
        "process and one process per core (docirl.experiments.parallel) uses both better.",
        "",
    ]
    return out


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
