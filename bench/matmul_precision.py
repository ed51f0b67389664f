"""Does this CPU have bfloat16 matmul units? The matmul rate of fp32 and bf16, one thread.

    python bench/matmul_precision.py    # seconds; writes reports/bench/matmul_precision.{json,md}

docirl's ``bf16`` precision option (autocast) pays off only on CPUs with bfloat16 matmul units
(``docirl.nets.BF16_CPU_FLAGS``: AMX or AVX512-BF16); elsewhere oneDNN emulates bf16 and it runs far
slower than fp32. This times ``torch.mm`` at 256³ and 1024³ in both precisions on one thread
(``sac_throughput.matmul_gflops``, GFLOP per CPU-second) and records the CPU and its flags.
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from sac_throughput import matmul_gflops  # noqa: E402

from docirl.experiments.reporting import busy_cores, cpu_model  # noqa: E402
from docirl.nets import BF16_CPU_FLAGS, cpu_has_bf16_units  # noqa: E402
from docirl.utils import atomic_write_json  # noqa: E402

SIZES = (256, 1024)


def measure(seconds: float = 1.0) -> dict:
    torch.set_num_threads(1)
    other = busy_cores()
    rates = {f"{dt}_{n}": round(matmul_gflops(n, n, n, seconds, dtype), 2)
             for n in SIZES for dt, dtype in (("fp32", torch.float32), ("bf16", torch.bfloat16))}
    return {"cpu": cpu_model(), "cores": os.cpu_count(), "bf16_units": cpu_has_bf16_units(),
            "bf16_flags_looked_for": list(BF16_CPU_FLAGS), "torch": torch.__version__,
            "cpu_capability": torch.backends.cpu.get_cpu_capability(), "busy_cores_other": round(other, 2),
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "gflops_per_cpu_second": rates}


def markdown(r: dict) -> str:
    rows = [f"| {n}³ | {r['gflops_per_cpu_second'][f'fp32_{n}']} | {r['gflops_per_cpu_second'][f'bf16_{n}']} | "
            f"{r['gflops_per_cpu_second'][f'fp32_{n}'] / max(r['gflops_per_cpu_second'][f'bf16_{n}'], 1e-9):.1f} |"
            for n in SIZES]
    verdict = ("has bfloat16 matmul units: bf16 can pay off (measure it: `bench/sac_throughput.py`)"
               if r["bf16_units"] else "has **no** bfloat16 matmul units: bf16 is emulated, keep `fp32`")
    return "\n".join([
        "# Matmul rate per precision (one thread, GFLOP per CPU-second)", "",
        f"{r['cpu']}, {r['cores']} cores, torch {r['torch']} (CPU capability {r['cpu_capability']}), {r['date']}; "
        f"other processes kept {r['busy_cores_other']} cores busy when it started. "
        f"Command: `python bench/matmul_precision.py`.", "",
        "| torch.mm | fp32 | bf16 | fp32 / bf16 |", "|---|---|---|---|", *rows, "",
        f"This CPU {verdict} (flags looked for: {', '.join(r['bf16_flags_looked_for'])}).", ""])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="reports/bench")
    p.add_argument("--seconds", type=float, default=1.0, help="timing window per matmul")
    args = p.parse_args(argv)
    result = measure(args.seconds)
    os.makedirs(args.out, exist_ok=True)
    atomic_write_json(result, os.path.join(args.out, "matmul_precision.json"))
    with open(os.path.join(args.out, "matmul_precision.md.tmp"), "w") as f:
        f.write(markdown(result))
    os.replace(os.path.join(args.out, "matmul_precision.md.tmp"), os.path.join(args.out, "matmul_precision.md"))
    print(markdown(result))


if __name__ == "__main__":
    main()
