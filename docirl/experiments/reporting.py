"""Figures and tables with provenance: every output gets a ``.meta.json`` sidecar saying which
budget, data source, seeds, hardware and date produced it; ``reports/index.md`` is built from them.
"""

from __future__ import annotations

import datetime as _dt
import os
from typing import Any, Iterable, Optional

from docirl.provenance import cpu_isa, cpu_label, cpu_model  # cpu_model: offered from here as before
from docirl.utils import atomic_path, atomic_write_json, read_json

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def hardware_description(device: str = "cpu") -> str:
    """A one-line description of the machine (CPU model with the ISA its kernels dispatch to, cores, torch
    device)."""
    text = f"{cpu_label({'cpu': cpu_model(), 'isa': cpu_isa()})}, {os.cpu_count()} cores"
    if str(device).startswith("cuda"):
        import torch

        if torch.cuda.is_available():
            text += f", GPU {torch.cuda.get_device_name(0)}"
    return text


def busy_cores(seconds: float = 2.0) -> float:
    """How many cores OTHER processes kept busy over the next ``seconds`` (Linux ``/proc/stat``).

    The machine-wide busy time minus this process's own CPU time, in cores (0 = idle machine,
    1 = one core fully used by someone else). Benchmarks record it instead of the load average,
    which lags by minutes. NaN where ``/proc/stat`` is not available.
    """
    import time

    def snapshot() -> tuple[float, float]:
        with open("/proc/stat") as f:
            fields = [float(x) for x in f.readline().split()[1:]]
        idle = fields[3] + (fields[4] if len(fields) > 4 else 0.0)  # idle + iowait
        return sum(fields) - idle, time.process_time()

    try:
        tick = os.sysconf("SC_CLK_TCK")
        (busy0, own0), t0 = snapshot(), time.perf_counter()
        time.sleep(seconds)
        (busy1, own1), t1 = snapshot(), time.perf_counter()
    except (OSError, ValueError, IndexError):
        return float("nan")
    return max(0.0, ((busy1 - busy0) / tick - (own1 - own0)) / (t1 - t0))


def resolve_out_dir(out_dir: Optional[str], budget: str) -> str:
    """``out_dir`` or, when None, ``reports/interactive/<budget>`` (not tracked by git)."""
    path = out_dir or os.path.join(REPO_ROOT, "reports", "interactive", budget)
    for sub in ("figures", "tables"):
        os.makedirs(os.path.join(path, sub), exist_ok=True)
    return path


def provenance(budget: str, data_source: str, seeds: Iterable[int], device: str = "cpu",
               **extra: Any) -> dict:
    """The provenance record attached to every figure and table."""
    return {
        "budget": budget, "data_source": data_source, "seeds": list(seeds),
        "hardware": hardware_description(device), "device": str(device),
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), **extra,
    }


def save_figure(fig, name: str, out_dir: str, meta: dict, caption: str) -> None:
    """Save ``fig`` as ``figures/<name>.png`` and ``.pdf`` plus ``<name>.meta.json`` (``meta``
    completed by ``docirl.provenance.complete``: commit, notebook, command, wall-clock time, and
    ``caption``), then, inside a notebook kernel, show the figure with its caption beneath it
    (``show_figure``).

    ``caption`` says what is plotted, in which units, and what to look at; an empty one raises
    ``ValueError`` naming the figure, before anything is written."""
    from docirl.provenance import complete

    caption = check_caption(caption, name)
    meta = complete(meta)
    base = os.path.join(out_dir, "figures", name)
    paths = []
    for ext in ("png", "pdf"):  # unique temporaries: two notebooks saving one name never collide
        with atomic_path(f"{base}.{ext}", suffix=f".{ext}") as tmp:
            fig.savefig(tmp, dpi=150, bbox_inches="tight", format=ext,
                        metadata={"CreationDate": None} if ext == "pdf" else None)
        paths.append(f"{base}.{ext}")
    atomic_write_json({**meta, "kind": "figure", "caption": caption,
                       "files": [os.path.basename(p) for p in paths]}, f"{base}.meta.json")
    if _in_notebook():
        show_figure(fig, caption)


def check_caption(caption: Any, name: str) -> str:
    """``caption`` stripped; a figure ``name`` without one (None, not a string, or blank) raises
    ``ValueError``."""
    if not isinstance(caption, str) or not caption.strip():
        raise ValueError(f"save_figure: figure {name!r} needs a caption (what is plotted, its units, what to "
                         f"look at), got {caption!r}")
    return caption.strip()


def show_figure(fig, caption: str) -> None:
    """Display ``fig`` and then ``caption`` as Markdown beneath it, and close ``fig`` so the inline
    backend does not display it a second time at the end of the cell."""
    import matplotlib.pyplot as plt
    from IPython.display import Markdown, display

    display(fig)
    display(Markdown(caption))
    plt.close(fig)


def _in_notebook() -> bool:
    """Whether this process is a Jupyter kernel (where ``display`` shows rich output)."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"


def save_table(df, name: str, out_dir: str, meta: dict, caption: str = "") -> None:
    """Save a pandas DataFrame as ``tables/<name>.md``, ``.tex`` and ``.csv`` plus metadata
    (``meta`` completed by ``docirl.provenance.complete``)."""
    from docirl.provenance import PAPER_SOURCE, complete

    meta = complete(meta)
    base = os.path.join(out_dir, "tables", name)
    if meta.get("data_source") == PAPER_SOURCE:
        note = f"Published numbers: {meta['data_source']}; copied at budget `{meta['budget']}`, {meta['date']}."
    else:
        note = (f"Budget `{meta['budget']}`, data: {meta['data_source']}, seeds {meta['seeds']}, "
                f"{meta['hardware']}, {meta['date']}, commit {meta['commit']}; regenerate: `{meta['command']}`.")
        if meta.get("ledger"):
            note += f" Ledger: {meta['ledger']}."
    outputs = {
        "md": (f"{caption}\n\n" if caption else "") + markdown_table(df) + f"\n\n{note}\n",
        "tex": _latex(df, caption or name),
        "csv": df.to_csv(index=True),
    }
    paths = []
    for ext, text in outputs.items():
        with atomic_path(f"{base}.{ext}", suffix=f".{ext}") as tmp, open(tmp, "w") as f:
            f.write(text)
        paths.append(f"{base}.{ext}")
    atomic_write_json({**meta, "kind": "table", "caption": caption,
                       "files": [os.path.basename(p) for p in paths]}, f"{base}.meta.json")


def markdown_table(df) -> str:
    """A DataFrame as a Markdown table, its index the first column."""
    cols = [str(df.index.name or "")] + [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for idx, row in df.iterrows():
        lines.append("| " + " | ".join([str(idx)] + [_cell(v) for v in row.values]) + " |")
    return "\n".join(lines)


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _latex(df, caption: str) -> str:
    esc = lambda s: str(s).replace("_", r"\_").replace("%", r"\%").replace("±", r"$\pm$")
    cols = [esc(df.index.name or "")] + [esc(c) for c in df.columns]
    rows = [" & ".join([esc(i)] + [esc(_cell(v)) for v in r.values]) + r" \\" for i, r in df.iterrows()]
    return "\n".join([
        r"\begin{table}[t]", r"\centering", rf"\caption{{{esc(caption)}}}",
        r"\begin{tabular}{" + "l" * len(cols) + "}", r"\hline", " & ".join(cols) + r" \\", r"\hline",
        *rows, r"\hline", r"\end{tabular}", r"\end{table}", "",
    ])


def read_meta(path: str) -> dict:
    return read_json(path, "an output's .meta.json", keys=("files",))


def results_root(path: Optional[str] = None) -> str:
    """Where compute cells write results: ``path``, else ``$DOCIRL_RESULTS``, else
    ``<repo>/results`` (never deleted by ``make clean``)."""
    return os.path.abspath(path or os.environ.get("DOCIRL_RESULTS") or os.path.join(REPO_ROOT, "results"))
