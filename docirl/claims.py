"""The claims page ``reports/<budget>/claims.md``: every claim of the paper, the paper's number
beside ours, and a verdict, computed from the committed result files (never typed).

Claims: Table I's orderings (DDM vs ensemble per task and metric), Fig. 2 (model sizes), Fig. 3
(convergence), every Table II comparison (Ours vs ML-IRL and vs CLARE per dataset), every Table III
comparison (each ablation step per task), Theorems 1-4 and Eq. 6-9. Each row reads one output of
``make paper`` (``tables/*.csv`` with its ``.meta.json``; Fig. 2 the executed notebook 02 when no
table holds the counts) and says which one.

Verdicts follow one rule (``VERDICT_RULE``, ``compare_seeds``): the 95% Welch interval of our
difference over the seeds decides *reproduced* / *refuted*, anything else (one seed included) is
*inconclusive*; *not run* when the output or the cell is missing, *not checked* when the output
exists but holds no number the claim can be tested with. Claims about the paper's own mathematics
(theorems, the sign of Eq. 8-9, Eq. 6's dependence on (s, a)) *hold* or *do not hold* by computation
and are listed apart.
"""

from __future__ import annotations

import glob
import json
import math
import os
import re
from dataclasses import dataclass, field
from typing import Iterable, Optional

from docirl.data.registry import parse_dataset_name
from docirl.experiments.report import PAPER_TABLE2, PAPER_TABLE3
from docirl.side_by_side import PAPER_TABLE3_LEVEL, PAPER_TABLE3_ROWS, method_of

REPRODUCED = "reproduced"
REFUTED = "refuted"
INCONCLUSIVE = "inconclusive"
NOT_RUN = "not run"
NOT_CHECKED = "not checked"
OUTSIDE = "outside the budget"
VERDICTS = (REPRODUCED, REFUTED, INCONCLUSIVE, NOT_RUN, NOT_CHECKED, OUTSIDE)
"""Verdicts of an experimental claim (``VERDICT_RULE``). ``OUTSIDE``: the claim's dataset is not in the
budget's plan at all (``in_budget``), as opposed to *not run*, a planned cell still missing; the claims
page lists those once per table instead of as rows."""


def in_budget(budget: str, kind: str, dataset: Optional[str] = None, task: Optional[str] = None) -> bool:
    """Whether ``budget``'s plan covers ``dataset`` (or any dataset of ``task``) for ``kind``
    (``comparison``: Table II; ``ablation``: Table III); an unknown budget name covers everything."""
    from docirl.config import BUDGETS

    if budget not in BUDGETS:
        return True
    planned = BUDGETS[budget].default_datasets(kind)
    return dataset in planned if dataset else any(parse_dataset_name(d)[0] == task for d in planned)
HOLDS = "holds"
DOES_NOT_HOLD = "does not hold"
MATH_VERDICTS = (HOLDS, DOES_NOT_HOLD, NOT_RUN)
"""Verdicts of a claim about the paper's own mathematics (a theorem, the sign of an equation): checked
by computation, not by experiment, and counted apart."""
CI_LEVEL = 0.95
VERDICT_RULE = ("*reproduced* when the 95% confidence interval of our difference (Welch's t over the seeds) has "
                "the paper's sign and excludes 0; *refuted* when it excludes 0 with the other sign; *inconclusive* "
                "otherwise, and always with one seed (no interval); a claim of equality is reproduced when the "
                "interval lies within the paper's printed precision, refuted when it excludes 0. A deterministic "
                "count (Fig. 2's parameters) is reproduced or refuted by the count itself")

TASKS = ("halfcheetah", "walker2d", "hopper", "ant")
"""Table I's tasks in the paper's column order."""


@dataclass
class Cell:
    """A table cell read back: mean, std (None when not given) and number of seeds (None when not said)."""

    mean: float
    std: Optional[float] = None
    n: Optional[int] = None


_CELL = re.compile(r"^\s*(-?\d+(?:\.\d+)?(?:e-?\d+)?)\s*(?:±\s*(\d+(?:\.\d+)?))?\s*(?:\((\d+) seeds?\))?\s*$")


def parse_cell(text) -> Optional[Cell]:
    """'1476.9±847.5 (2 seeds)', '15.5 (1 seed)', '0.240±0.006' or a number -> ``Cell``;
    'not run', empty or NaN -> None. Anything else raises ``ValueError`` naming the text."""
    if text is None or (isinstance(text, float) and math.isnan(text)):
        return None
    if isinstance(text, (int, float)):
        return Cell(float(text))
    text = str(text).strip()
    if text in ("", "not run", "nan"):
        return None
    m = _CELL.match(text)
    if not m:
        raise ValueError(f"table cell {text!r}: expected 'mean', 'mean±std' or 'mean±std (n seeds)'")
    return Cell(float(m.group(1)), float(m.group(2)) if m.group(2) else None, int(m.group(3)) if m.group(3) else None)


def _sign(diff: float, tol: float) -> int:
    return 0 if abs(diff) <= tol else (1 if diff > 0 else -1)


def check(holds: Optional[bool]) -> str:
    """Verdict of a claim tested by one deterministic condition on our numbers (a count; None:
    nothing to test it on)."""
    return NOT_RUN if holds is None else (REPRODUCED if holds else REFUTED)


def check_one_run(holds: Optional[bool]) -> tuple[str, str]:
    """Verdict and note of a claim measured on one run (one seed of a model): *inconclusive* by
    ``VERDICT_RULE`` (no spread over seeds), the note saying which way it points."""
    if holds is None:
        return NOT_RUN, ""
    return INCONCLUSIVE, ("points the paper's way" if holds else "points the other way") + " on one seed"


def _one_run(holds: Optional[bool], note: str = "") -> dict:
    """``verdict`` and ``note`` of a one-run claim (``check_one_run``), ``note`` appended."""
    verdict, why = check_one_run(holds)
    return {"verdict": verdict, "note": "; ".join(x for x in (why, note) if x)}


def math_check(holds: Optional[bool]) -> str:
    """Verdict of a claim about the paper's mathematics, checked by computation."""
    return NOT_RUN if holds is None else (HOLDS if holds else DOES_NOT_HOLD)


def difference_interval(a: Cell, b: Cell, n_a: Optional[int] = None, n_b: Optional[int] = None,
                        level: float = CI_LEVEL) -> Optional[tuple[float, float]]:
    """Welch's t interval of mean(A) - mean(B) from two cells' means, sample stds and seed counts
    (a cell's own ``n``, else ``n_a`` / ``n_b``); None with fewer than 2 seeds or no std on a side."""
    from scipy import stats

    na, nb = a.n or n_a, b.n or n_b
    if a.std is None or b.std is None or not na or not nb or na < 2 or nb < 2:
        return None
    va, vb = a.std ** 2 / na, b.std ** 2 / nb
    diff, se = a.mean - b.mean, math.sqrt(va + vb)
    if se == 0:
        return diff, diff
    df = (va + vb) ** 2 / (va ** 2 / (na - 1) + vb ** 2 / (nb - 1))
    half = float(stats.t.ppf(0.5 + level / 2, df)) * se
    return diff - half, diff + half


def interval_verdict(paper_sign: int, interval: Optional[tuple[float, float]], tol: float = 0.0) -> str:
    """``VERDICT_RULE`` on our difference's interval, given the sign of the paper's (0: equal)."""
    if interval is None:
        return INCONCLUSIVE
    lo, hi = interval
    if paper_sign == 0:
        if lo > 0 or hi < 0:
            return REFUTED
        return REPRODUCED if -tol <= lo and hi <= tol else INCONCLUSIVE
    if lo > 0 or hi < 0:
        return REPRODUCED if (1 if lo > 0 else -1) == paper_sign else REFUTED
    return INCONCLUSIVE


def compare_seeds(paper_a: float, paper_b: float, a: Optional[Cell], b: Optional[Cell], tol: float = 0.0,
                  n: Optional[int] = None, lower_is_better: bool = False) -> tuple[str, str]:
    """Verdict and interval note of "A vs B" by ``VERDICT_RULE``: the paper's difference A − B and
    ours, with its Welch interval (``n``: the seeds when the cells do not say; ``lower_is_better``:
    the claim's direction is read on −(A − B), e.g. RMSD)."""
    if a is None or b is None or not (math.isfinite(a.mean) and math.isfinite(b.mean)):
        return NOT_RUN, ""
    sign = -1.0 if lower_is_better else 1.0
    interval = difference_interval(a, b, n, n)
    oriented = None if interval is None else tuple(sorted((sign * interval[0], sign * interval[1])))
    verdict = interval_verdict(_sign(sign * (paper_a - paper_b), tol), oriented, tol)
    if interval is None:
        return verdict, "one seed: no interval"
    return verdict, f"95% CI of ours (A − B): [{interval[0]:+.4g}, {interval[1]:+.4g}]"


def majority(paper_hits: int, paper_total: int, ours: list[str]) -> str:
    """Verdict of "A beats B on most datasets" from our per-dataset interval verdicts of "A above B"
    (``ours``: ``REPRODUCED`` = above, ``REFUTED`` = below, else unclear): reproduced when more than half
    of our datasets are above and the paper's majority says so too, refuted when more than half are
    below (or above, against a paper majority of "no"), inconclusive otherwise; not run without data."""
    if not ours:
        return NOT_RUN
    above, below = ours.count(REPRODUCED), ours.count(REFUTED)
    paper_says = paper_hits * 2 > paper_total
    if 2 * above > len(ours):
        return REPRODUCED if paper_says else REFUTED
    if 2 * below > len(ours):
        return REFUTED if paper_says else REPRODUCED
    return INCONCLUSIVE


@dataclass
class Claim:
    """One row of the claims page."""

    section: str
    """Where the paper makes it: "Table I", "Fig. 2", "Theorem 2", "Eq. 9", ..."""
    claim: str
    """The claim, in the paper's direction."""
    paper: str
    """The paper's number(s)."""
    ours: str
    """Our number(s)."""
    difference: str
    """Ours minus the paper's (of the compared quantity), or why there is none."""
    verdict: str
    """One of ``VERDICTS``."""
    output: str = ""
    """The output that shows it, relative to ``reports/<budget>/``."""
    data: str = ""
    """Same data as the paper, or a stand-in (and which dataset where it differs)."""
    budget: str = ""
    """Our budget as a fraction of the paper's scale."""
    seeds: str = ""
    """Our seeds."""
    commit: str = ""
    """The commit that produced our number."""
    note: str = ""
    """Anything a reader needs to weigh the verdict (interval, orientation, substitutions)."""
    kind: str = "experiment"
    """``experiment`` (``VERDICTS``) or ``mathematics`` (``MATH_VERDICTS``: the paper's own derivations)."""
    source: str = ""
    """Where our number comes from (``number_source``): ledger records, computed at render, a render
    made before the ledger, or closed forms."""


PRE_LEDGER = "a render made before the ledger"
"""``number_source`` of an output whose metadata has no ledger note: its runs' configurations were not
checked against today's (for Tables II and III: made before the tuning protocol froze any setting)."""


def number_source(meta: dict, kind: str = "experiment") -> str:
    """Where an output's numbers come from, by its metadata's ledger note (``docirl.ledger.sources_phrase``):
    ``ledger records`` (at least one cell from the ledger), ``computed at render`` (none), ``PRE_LEDGER``
    (no note), ``closed forms`` (analytic); empty when the output does not exist."""
    if kind == "analytic":
        return "closed forms"
    if not meta:
        return ""
    phrase = str(meta.get("ledger") or "")
    if not phrase:
        return PRE_LEDGER
    return "computed at render" if phrase.startswith("0 of ") else "ledger records"


@dataclass
class Output:
    """A result table read back with its metadata (``table``: a DataFrame; ``None`` when not rendered)."""

    name: str
    table: object = None
    meta: dict = field(default_factory=dict)

    @property
    def exists(self) -> bool:
        return self.table is not None


def read_output(root: str, name: str) -> Output:
    """``tables/<name>.csv`` (first column as index, cells as text) and its meta.json under ``root``."""
    import pandas as pd

    csv = os.path.join(root, "tables", f"{name}.csv")
    if not os.path.exists(csv):
        return Output(name)
    meta_path = os.path.join(root, "tables", f"{name}.meta.json")
    meta = {}
    if os.path.exists(meta_path):
        with open(meta_path) as f:
            meta = json.load(f)
    return Output(name, pd.read_csv(csv, index_col=0, dtype=str).fillna(""), meta)


# ---------------------------------------------------------------------------------------------
# Row context: data, budget, seeds, commit of an output


def data_label(meta: dict, extra: str = "") -> str:
    """'same data (D4RL)' or 'stand-in (not D4RL)' from an output's ``data_source``."""
    source = str(meta.get("data_source", ""))
    if not source:
        return "not run"
    if "analytic" in source:
        text = "no data (analytic)"
    elif "D4RL" in source and "not D4RL" not in source:
        text = "same data (D4RL)"
    else:
        text = "stand-in (not D4RL)"
    return f"{text}; {extra}" if extra else text


def budget_fraction(budget: str, kind: str) -> str:
    """Our ``budget`` against docirl's ``paper`` budget (the paper's scale): data and training."""
    from docirl.config import get_budget

    if kind == "analytic":
        return "n/a (closed forms)"
    b, p = get_budget(budget), get_budget("paper")
    pct = lambda x: f"{100 * x:.2g}%"
    data = f"data {pct(b.dataset_transitions / p.dataset_transitions)}"
    if kind == "dynamics":
        return f"{data}, steps {pct(b.dynamics_train_steps / p.dynamics_train_steps)}"
    return f"{data}, IRL iterations {pct(b.irl_iterations / p.irl_iterations)}"


def _commit(meta: dict) -> str:
    from docirl.provenance import NOT_RECORDED

    return str(meta.get("commit", NOT_RECORDED)) if meta else NOT_RECORDED


def _n_seeds(meta: dict) -> Optional[int]:
    """How many seeds an output's metadata names (None when it does not say)."""
    seeds = meta.get("seeds") if meta else None
    return len(seeds) if isinstance(seeds, list) else None


def _seeds(meta: dict) -> str:
    seeds = meta.get("seeds") if meta else None
    return ", ".join(map(str, seeds)) if isinstance(seeds, list) else str(seeds or "")


def _context(out: Output, budget: str, kind: str, extra: str = "") -> dict:
    return dict(output=f"tables/{out.name}.md" if out.exists else "", data=data_label(out.meta, extra),
                budget=budget_fraction(budget, kind),
                seeds="none (analytic)" if kind == "analytic" else _seeds(out.meta), commit=_commit(out.meta),
                source=number_source(out.meta if out.exists else {}, kind))


def _fmt(x: Optional[float], digits: int = 3) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


# ---------------------------------------------------------------------------------------------
# Table I, Fig. 2, Fig. 3


def _paper_table1(out: Output) -> dict:
    """(model, task) -> (rmsd Cell, pearson Cell) from ``table1-paper`` ('rmsd / pearson' cells)."""
    values = {}
    for label in out.table.index:
        model = "ddm" if "Diffusion" in label else "ensemble"
        for column in out.table.columns:
            rmsd, pearson = str(out.table.loc[label, column]).split("/")
            values[model, column.strip().lower()] = (parse_cell(rmsd), parse_cell(pearson))
    return values


def _table1_model(label: str):
    """``ddm`` / ``ensemble`` / None for a row label of our Table I: the paper's DDM has Bayesian
    layers, so of today's rows (``docirl.measure.table1``) the Bayesian EDM DDM stands for it;
    older tables had one "Diffusion (DDM)" row."""
    if label.startswith("Ensemble"):
        return "ensemble"
    if label in ("Diffusion (DDM)", "DDM (EDM, Bayesian)"):
        return "ddm"
    return None


def _our_table1(out: Output) -> dict:
    """(model, task) -> {'rmsd': Cell, 'pearson': Cell}: the task's medium dataset when there is one
    (one-sample columns where the table has several)."""
    t = out.table.reset_index()
    ours = [c for c in t.columns if not c.startswith("paper")]
    rmsd = next(c for c in ours if "RMSD" in c)
    pearson = next((c for c in ours if "Pearson s'" in c), None) or next(c for c in ours if "Pearson" in c)
    label_col = "model" if "model" in t.columns else "method"
    values = {}
    for _, row in t.iterrows():
        task, level = parse_dataset_name(row["dataset"])
        model = _table1_model(str(row[label_col]))
        if model is None or ((model, task) in values and level != "medium"):
            continue
        values[model, task] = {"rmsd": parse_cell(row[rmsd]), "pearson": parse_cell(row[pearson]),
                               "dataset": row["dataset"]}
    return values


def table1_claims(root: str, budget: str) -> list[Claim]:
    """Per task and metric, which model the paper's Table I has ahead, and whether ours agrees."""
    ours_out, paper_out = read_output(root, "table1-dynamics"), read_output(root, "table1-paper")
    paper = _paper_table1(paper_out) if paper_out.exists else {}
    ours = _our_table1(ours_out) if ours_out.exists else {}
    claims = []
    for task in TASKS:
        for i, (metric, better) in enumerate((("rmsd", "lower"), ("pearson", "higher"))):
            if ("ddm", task) not in paper:  # notebook 02 not rendered: no paper table, no ours
                claims.append(Claim("Table I", f"{task}: DDM vs ensemble, {metric.upper() if metric == 'rmsd' else 'Pearson'}",
                                    "table1-paper not rendered", "not run", "—", NOT_RUN, data="—", seeds="—",
                                    budget=budget_fraction(budget, "dynamics")))
                continue
            pd_, pe = paper["ddm", task][i].mean, paper["ensemble", task][i].mean
            sign = -1 if better == "lower" else 1  # "DDM better" as a positive number
            p = _sign(sign * (pd_ - pe), 0.0005)
            claim = {1: f"DDM {better} {metric.upper() if metric == 'rmsd' else 'Pearson'} than the ensemble",
                     -1: f"ensemble {better} {metric.upper() if metric == 'rmsd' else 'Pearson'} than DDM",
                     0: f"DDM and ensemble equal in {metric.upper() if metric == 'rmsd' else 'Pearson'}"}[p]
            od = ours.get(("ddm", task), {}).get(metric)
            oe = ours.get(("ensemble", task), {}).get(metric)
            verdict, interval = compare_seeds(pd_, pe, od, oe, tol=0.0005, n=_n_seeds(ours_out.meta),
                                              lower_is_better=better == "lower")
            dataset = ours.get(("ddm", task), {}).get("dataset", f"{task} (not run)")
            note = "Pearson on flattened s' (ours also reports Δs)" if metric == "pearson" else "held-out, raw units"
            spread = interval.replace("(A − B)", "(DDM − ensemble)")
            claims.append(Claim(
                "Table I", f"{task}: {claim}", f"DDM {_fmt(pd_)} vs ensemble {_fmt(pe)}",
                f"DDM {_fmt(od and od.mean)} vs ensemble {_fmt(oe and oe.mean)}",
                _diff_of_diffs(pd_ - pe, None if od is None or oe is None else od.mean - oe.mean, 3),
                verdict, note="; ".join(x for x in (note, spread) if x),
                **_context(ours_out, budget, "dynamics", f"ours {dataset}, the paper's level not stated")))
    return claims


def _gap_difference(our_diff: Optional[float], paper_diff: float, same_data: bool) -> str:
    """Ours − the paper's difference, printed only on the same data (D4RL); on the stand-in only
    signs and orderings compare."""
    if our_diff is None:
        return "—"
    if not same_data:
        return "— (stand-in: compare signs only)"
    return f"{our_diff - paper_diff:+.1f} (ours − paper, of the gap)"


def _diff_of_diffs(paper_diff: float, our_diff: Optional[float], digits: int) -> str:
    if our_diff is None:
        return "—"
    return f"DDM − ensemble: paper {paper_diff:+.{digits}f}, ours {our_diff:+.{digits}f}"


_COUNTS_ROW = re.compile(r"^(\S+-v2)((?:\s+\d+)+)\s*$")
def _count_columns(header: str) -> Optional[tuple[int, int]]:
    """Positions of the DDM's and the ensemble's column in a printed counts header, or None: the old
    labelled form ("Diffusion (DDM)", "Ensemble"), or ``parameter_counts``' column names (``ddm``,
    ``ddm_means``, ``ensemble``)."""
    if "Diffusion (DDM)" in header and "Ensemble" in header:
        return (0, 1) if header.index("Diffusion (DDM)") < header.index("Ensemble") else (1, 0)
    tokens = header.split()
    if "ddm" in tokens and "ensemble" in tokens:
        return tokens.index("ddm"), tokens.index("ensemble")
    return None


def parameter_counts(root: str) -> tuple[Optional[dict], str]:
    """dataset -> (DDM, ensemble) parameter counts and where they were read: ``tables/fig2-parameters.csv``
    when rendered, else the table notebook 02 prints beside the figure (its executed copy; the DDM's
    count is all it stores, μ and ρ of every Bayesian weight)."""
    out = read_output(root, "fig2-parameters")
    if out.exists:
        ddm = next(c for c in out.table.columns if "DDM" in c or "Diffusion" in c)
        ens = next(c for c in out.table.columns if "Ensemble" in c)
        return {ds: (int(float(out.table.loc[ds, ddm])), int(float(out.table.loc[ds, ens]))) for ds in out.table.index}, \
            "tables/fig2-parameters.md"
    notebook = _notebook02(root)
    if notebook is None:
        return None, ""
    with open(notebook) as f:
        nb = json.load(f)
    for cell in nb.get("cells", []):
        for o in cell.get("outputs", []):
            lines = "".join(o.get("text", "")).splitlines()
            columns = _count_columns(lines[0]) if lines else None
            if columns is None:
                continue
            counts = {}
            for line in lines[1:]:
                m = _COUNTS_ROW.match(line.strip())
                if m:
                    values = [int(v) for v in m.group(2).split()]
                    if max(columns) < len(values):
                        counts[m.group(1)] = (values[columns[0]], values[columns[1]])
            if counts:
                return counts, f"notebooks/{os.path.basename(notebook)}"
    return None, ""


def _notebook02(root: str) -> Optional[str]:
    """The executed notebook 02 under ``root`` that drew Fig. 2: the one ``fig2-parameters.meta.json``
    names (a dataset selection renders as ``02_dynamics_models-<datasets>.ipynb``,
    ``docirl.pipeline.output_path``), else the budget's default render, else None."""
    named = _figure_meta(root, "fig2-parameters").get("notebook")
    candidates = [os.path.join(root, "notebooks", os.path.basename(named))] if named else []
    candidates.append(os.path.join(root, "notebooks", "02_dynamics_models.ipynb"))
    return next((c for c in candidates if os.path.exists(c)), None)


def figure_claims(root: str, budget: str) -> list[Claim]:
    """Fig. 2 (the ensemble is much larger than one DDM) and Fig. 3 (convergence)."""
    fig2_meta = _figure_meta(root, "fig2-parameters")
    counts, where = parameter_counts(root)
    ctx = dict(data=data_label(fig2_meta), budget=budget_fraction(budget, "dynamics"), seeds=_seeds(fig2_meta),
               commit=_commit(fig2_meta))
    if counts:
        ratios = {ds: e / d for ds, (d, e) in counts.items()}
        ours = "; ".join(f"{ds.split('-')[0]} {d:,} vs {e:,}" for ds, (d, e) in counts.items())
        fig2 = Claim("Fig. 2", "the ensemble (all members) has many more parameters than one DDM",
                     "figure only (no numbers printed); ensemble = one model × ensemble size", f"DDM vs ensemble: {ours}",
                     f"ensemble / DDM: {min(ratios.values()):.2f}–{max(ratios.values()):.2f}×",
                     check(all(r > 1 for r in ratios.values())), output=f"{where}; figures/fig2-parameters.png",
                     note="'significantly larger' is the paper's word; the ratio is ours", **ctx)
    else:
        fig2 = Claim("Fig. 2", "the ensemble (all members) has many more parameters than one DDM", "figure only",
                     "—", "—", NOT_RUN, **ctx)
    ours1 = read_output(root, "table1-dynamics")
    ours = _our_table1(ours1) if ours1.exists else {}
    end = {t: (ours.get(("ddm", t), {}).get("pearson"), ours.get(("ensemble", t), {}).get("pearson"))
           for t in ("ant", "walker2d")}
    per_task = [compare_seeds(1.0, 0.0, d, e, n=_n_seeds(ours1.meta))[0] for d, e in end.values()]
    fig3_verdict = (NOT_RUN if NOT_RUN in per_task else REFUTED if REFUTED in per_task
                    else REPRODUCED if all(v == REPRODUCED for v in per_task) else INCONCLUSIVE)
    fig3_meta = _figure_meta(root, "fig3-convergence")
    ctx3 = dict(data=data_label(fig3_meta), budget=budget_fraction(budget, "dynamics"), seeds=_seeds(fig3_meta),
                commit=_commit(fig3_meta))
    fig3_end = Claim(
        "Fig. 3", "DDM converges to a higher Pearson than the ensemble on Ant (≈0.9 vs ≈0.7) and Walker2d",
        "Ant 0.884 vs 0.695, Walker2d 0.979 vs 0.966 (Table I)",
        "; ".join(f"{t} {_fmt(d and d.mean)} vs {_fmt(e and e.mean)}" for t, (d, e) in end.items()),
        "—", fig3_verdict, output="figures/fig3-convergence.png; tables/table1-dynamics.md",
        note="final held-out Pearson (s') of the fitted models, read from Table I; by task as Table I's claims", **ctx3)
    fig3_speed = Claim(
        "Fig. 3", "DDM reaches stable accuracy in fewer training steps on Hopper and HalfCheetah",
        "figure only", "figure only: no committed table gives steps to convergence", "—",
        NOT_CHECKED if fig3_meta else NOT_RUN, output="figures/fig3-convergence.png" if fig3_meta else "",
        note="look at the figure; a table of steps-to-plateau would make this checkable", **ctx3)
    return [fig2, fig3_end, fig3_speed]


def _figure_meta(root: str, name: str) -> dict:
    path = os.path.join(root, "figures", f"{name}.meta.json")
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


# ---------------------------------------------------------------------------------------------
# Table II and III


def table2_cells(out: "Output") -> dict:
    """``{(dataset, docirl method): Cell}`` of a rendered Table II (``tables/table2-irl``); the columns
    docirl does not know are left out, and an output that does not exist gives ``{}``."""
    if not out.exists:
        return {}
    methods = {label: method_of(label) for label in out.table.columns}
    return {(ds, method): parse_cell(out.table.loc[ds, label])
            for ds in out.table.index for label, method in methods.items() if method}


def table2_claims(root: str, budget: str) -> list[Claim]:
    """Per dataset of the paper's Table II: Ours vs ML-IRL and Ours vs CLARE, and the overall count."""
    out = read_output(root, "table2-irl")
    ours = table2_cells(out)
    claims, paper_wins, our_verdicts = [], [0, 0], []
    same_data = data_label(out.meta).startswith("same data")
    for level in ("medium", "medium-expert", "expert"):
        for task in ("ant", "halfcheetah", "hopper", "walker2d"):
            ds = f"{task}-{level}-v2"
            published = {m: parse_cell(v) for m, v in PAPER_TABLE2[(level, task)].items()}
            for rival, name in (("mlirl", "Off. ML-IRL"), ("clare", "CLARE")):
                p_ours, p_rival = published["ours"].mean, published[rival].mean
                o_ours, o_rival = ours.get((ds, "ours-stability")), ours.get((ds, rival))
                verdict, interval = compare_seeds(p_ours, p_rival, o_ours, o_rival)
                if verdict == NOT_RUN and not in_budget(budget, "comparison", dataset=ds):
                    verdict = OUTSIDE
                direction = "above" if p_ours > p_rival else "below"
                if rival == "mlirl":
                    paper_wins[0] += p_ours > p_rival
                    paper_wins[1] += 1
                    if verdict not in (NOT_RUN, OUTSIDE):  # "Ours above ML-IRL" by the rule, whatever the paper's direction
                        our_verdicts.append(compare_seeds(1.0, 0.0, o_ours, o_rival)[0])
                our_diff = None if verdict in (NOT_RUN, OUTSIDE) else o_ours.mean - o_rival.mean
                claims.append(Claim(
                    "Table II", f"{ds}: Ours {direction} {name}",
                    f"{p_ours:.1f} vs {p_rival:.1f} ({p_ours - p_rival:+.1f})",
                    "not run" if our_diff is None else f"{o_ours.mean:.1f} vs {o_rival.mean:.1f} ({our_diff:+.1f})",
                    _gap_difference(our_diff, p_ours - p_rival, same_data),
                    verdict, note=interval.replace("(A − B)", f"(Ours − {name})"),
                    **(_context(out, budget, "irl") if our_diff is not None else
                       dict(output=f"tables/{out.name}.md" if out.exists else "", data="—", seeds="—",
                            budget=budget_fraction(budget, "irl")))))
    claims.append(Claim(
        "Eq. 8", "the penalised backup of Eq. 8 (−δU − ηZ, DDM) beats ML-IRL's ensemble penalty on most datasets",
        f"Ours > ML-IRL on {paper_wins[0]} of {paper_wins[1]} datasets",
        (f"by the rule, Ours above ML-IRL on {our_verdicts.count(REPRODUCED)}, below on {our_verdicts.count(REFUTED)}, "
         f"unclear on {our_verdicts.count(INCONCLUSIVE)} of {len(our_verdicts)} datasets run") if our_verdicts else "not run",
        "—", majority(*paper_wins, our_verdicts),
        note="counts over Table II; docirl's Ours adds a BC term (docs/deviations.md)", **_context(out, budget, "irl")))
    return claims


TABLE3_STEPS = (
    ("Off. ML-IRL+DDM", "Off. ML-IRL original", "the DDM improves ML-IRL"),
    ("Ours", "Off. ML-IRL+DDM", "TSR improves ML-IRL + DDM (Ours = ML-IRL + DDM + TSR)"),
    ("Ours", "Off. ML-IRL original", "Ours improves on ML-IRL"),
    ("CLARE+DDM", "CLARE original", "the DDM improves CLARE"),
    ("CLARE+DDM+TSR", "CLARE+DDM", "TSR improves CLARE + DDM"),
    ("CLARE+DDM+TSR", "CLARE original", "DDM + TSR improve CLARE (the paper's largest gain)"),
)
"""Table III's comparisons: (row A, row B, what "A above B" means)."""


def table3_claims(root: str, budget: str) -> list[Claim]:
    """Each ablation step per task of the paper's Table III, on our ablation dataset of that task."""
    out = read_output(root, "table3-ablation")
    ours = {}  # (task, method) -> (Cell, dataset)
    if out.exists:
        for ds in out.table.columns:
            task, level = parse_dataset_name(ds)
            for label in out.table.index:
                method = method_of(label)
                if method and ((task, method) not in ours or level == PAPER_TABLE3_LEVEL):
                    ours[task, method] = (parse_cell(out.table.loc[label, ds]), ds)
    claims = []
    for a, b, meaning in TABLE3_STEPS:
        for task in ("ant", "halfcheetah", "walker2d"):
            pa, pb = parse_cell(PAPER_TABLE3[a][task]).mean, parse_cell(PAPER_TABLE3[b][task]).mean
            (oa, ds), (ob, _) = ours.get((task, PAPER_TABLE3_ROWS[a]), (None, None)), \
                ours.get((task, PAPER_TABLE3_ROWS[b]), (None, None))
            verdict, interval = compare_seeds(pa, pb, oa, ob)
            if verdict == NOT_RUN and not in_budget(budget, "ablation", task=task):
                verdict = OUTSIDE
            extra = ""
            if ds and parse_dataset_name(ds)[1] != PAPER_TABLE3_LEVEL:
                extra = f"ours on {ds}, the paper on {task}-{PAPER_TABLE3_LEVEL}-v2"
            ctx = _context(out, budget, "irl", extra) if verdict not in (NOT_RUN, OUTSIDE) else \
                dict(output=f"tables/{out.name}.md" if out.exists else "", data="—", seeds="—",
                     budget=budget_fraction(budget, "irl"))
            diff = None if verdict in (NOT_RUN, OUTSIDE) else oa.mean - ob.mean
            claims.append(Claim(
                "Table III", f"{task}: {meaning} ({a} {'above' if pa > pb else 'below'} {b})",
                f"{pa:.1f} vs {pb:.1f} ({pa - pb:+.1f})",
                "not run" if diff is None else f"{oa.mean:.1f} vs {ob.mean:.1f} ({diff:+.1f})",
                _gap_difference(diff, pa - pb, data_label(out.meta).startswith("same data")), verdict,
                note="; ".join(x for x in (interval,
                                           "TSR in docirl's stability orientation; ML-IRL + DDM and Ours with docirl's BC term"
                                           if diff is not None else "") if x), **ctx))
    return claims


# ---------------------------------------------------------------------------------------------
# Theorems 1-4 and Eq. 6, 7, 9


def _bounds(out: Output) -> list[dict]:
    """Rows of ``aleatoric-bounds``: family (VE / VP / sub-VP), label, closed form, quadrature, sup g²."""
    rows = []
    for label in out.table.index:
        family = "sub-VP" if label.startswith("sub-VP") else label.split()[0]
        r = out.table.loc[label]
        rows.append({"family": family, "label": label, "closed": float(r["closed form"]),
                     "quad": float(r["quadrature"]), "sup": float(r["sup g²"])})
    return rows


def theorem_claims(root: str, budget: str) -> list[Claim]:
    """Theorems 1-4 (the bounds of Eq. 6 for VE, VP and sub-VP SDEs, T = 1) against notebook 01's
    closed forms and quadrature."""
    out = read_output(root, "aleatoric-bounds")
    ctx = {**_context(out, budget, "analytic"), "kind": "mathematics"}
    if not out.exists:
        return [Claim(f"Theorem {i}", text, "", "not run", "—", NOT_RUN, **ctx)
                for i, text in enumerate(("∫g² ≤ κ²T", "VE bound in [0, 1]", "VP: ∫β ≤ MT", "sub-VP: g² ≤ 1"), 1)]
    rows = _bounds(out)
    exact = max(abs(r["closed"] - r["quad"]) / max(abs(r["quad"]), 1e-12) for r in rows)
    bounded = all(r["quad"] <= r["sup"] * 1.0 + 1e-9 for r in rows)
    ve = [r for r in rows if r["family"] == "VE"]
    vp = [r for r in rows if r["family"] == "VP"]
    sub = [r for r in rows if r["family"] == "sub-VP"]
    first = lambda rs: rs[0] if rs else None
    claims = [
        Claim("Theorem 1", "bounded g ⇒ U_aleatoric = ∫₀ᵀ g² ≤ κ²T (Eq. 6, 12)", "proof, no number",
              f"∫g² ≤ sup g² · T on all {len(rows)} schedules; closed forms match quadrature to {exact:.1e}", "—",
              math_check(bounded and exact < 1e-6), **ctx),
        Claim("Theorem 2", "VE: ∫₀¹ g² = σ_min²((σ_max/σ_min)² − 1) (Eq. 21)", "Eq. 21 (a formula)",
              "; ".join(f"{r['label']}: {r['closed']:.4g}" for r in ve[:3]), "—",
              math_check(bool(ve) and all(abs(r["closed"] - r["quad"]) <= 1e-6 * max(1, r["quad"]) for r in ve)), **ctx),
        Claim("Theorem 2", "VE: the aleatoric uncertainty is bounded within [0, 1]", "within [0, 1]",
              f"{first(ve)['label']}: {first(ve)['closed']:.6g}" if ve else "not run",
              f"{first(ve)['closed'] - 1:+.6g} above 1" if ve else "—",
              math_check(all(r["closed"] <= 1 for r in ve) if ve else None),
              note="only σ_max ≤ 1 gives ≤ 1; the derivation itself gives σ_max² − σ_min²", **ctx),
        Claim("Theorem 3", "VP: ∫₀ᵀ β ≤ M·T (Eq. 22)", "proof, no number",
              "; ".join(f"{r['label']}: {r['closed']:.4g} ≤ {r['sup']:.4g}" for r in vp[:2]), "—",
              math_check(all(r["closed"] <= r["sup"] + 1e-9 for r in vp) if vp else None), **ctx),
        Claim("Theorem 4", "sub-VP: g(t)² ≤ 1 (Eq. 26)", "g² ≤ 1",
              f"sup g² = {first(sub)['sup']:.4g} ({first(sub)['label']})" if sub else "not run",
              f"{first(sub)['sup'] - 1:+.4g} above 1" if sub else "—",
              math_check(all(r["sup"] <= 1 for r in sub) if sub else None),
              note="the true bound is g² ≤ β(t) ≤ β_max", **ctx),
        Claim("Theorem 4", "sub-VP: ∫₀ᵀ g² ≤ M·T (Eq. 27)", "proof, no number",
              "; ".join(f"{r['label']}: {r['closed']:.4g} ≤ {r['sup']:.4g}" for r in sub[:2]), "—",
              math_check(all(r["closed"] <= r["sup"] + 1e-9 for r in sub) if sub else None), **ctx),
    ]
    return claims


SHIFTED = ("random_actions", "perturbed_states")
"""The probes of notebooks 03 and 04 that leave the data: uniformly random actions, perturbed states."""


def _datasets_with(root: str, prefix: str) -> list[str]:
    names = sorted(os.path.basename(p)[len(prefix) + 1: -len(".csv")]
                   for p in glob.glob(os.path.join(root, "tables", f"{prefix}-*.csv")))
    return names


def _same_target_claim(same: "Output", label: str, budget: str, ds: str) -> Claim:
    """Sec. III-B on one target: Eq. 8's U and the ensemble's best heuristic ranking the *DDM's* expected
    error on another policy's visits (notebook 03's ``uncertainty-common-target`` table), the error
    Ours' penalty faces."""
    t = same.table.reset_index()
    column = next((c for c in t.columns if c.startswith("ddm error, ") and not c.endswith("pooled")), None)
    u = t[(t["model"] == "ddm") & (t["term"] == "U")]
    ens = t[t["model"] == "ensemble"]
    d = float(u.iloc[0][column]) if column and len(u) else None
    e, eterm = max(((float(v), term) for v, term in zip(ens[column], ens["term"]) if v == v),
                   default=(None, None)) if column else (None, None)
    return Claim(
        "Sec. III-B", f"{label}: on the DDM's own error where another policy goes, the DDM's U (Eq. 8) ranks it at "
                      f"least as well as the ensemble's heuristics",
        "qualitative (no number)",
        f"Spearman with the DDM's expected error on {column.split(', ')[1] if column else '?'}: U {_fmt(d)} vs "
        f"ensemble {eterm} {_fmt(e)}",
        "—" if d is None or e is None else f"{d - e:+.3f} (U − ensemble)",
        **_one_run(None if d is None or e is None else d >= e,
                  "docirl's controlled check: both uncertainties rank the same target, the error Ours' rollouts make"),
        **_context(same, budget, "dynamics", f"ours {ds}"))


def uncertainty_claims(root: str, budget: str) -> list[Claim]:
    """Eq. 6 (a function of (s, a)?), Eq. 7 (epistemic variance rises off the data), the DDM's U
    against ensemble heuristics (Sec. III-B), and Eq. 9 (which transitions TSR penalises), per dataset."""
    claims = []
    datasets = _datasets_with(root, "uncertainty-ood") or [None]
    for ds in datasets:
        ood = read_output(root, f"uncertainty-ood-{ds}") if ds else Output("uncertainty-ood")
        cal = read_output(root, f"uncertainty-calibration-{ds}") if ds else Output("uncertainty-calibration")
        ctx = _context(ood, budget, "dynamics", f"ours {ds}" if ds else "")
        label = ds or "no dataset"
        if not ood.exists:
            claims += [Claim("Eq. 6", "U_aleatoric enters U(s, a)", "", "not run", "—", NOT_RUN, **ctx),
                       Claim("Eq. 7", "U_epistemic is higher off the data", "", "not run", "—", NOT_RUN, **ctx)]
            continue
        t = ood.table.reset_index()
        probes = [c for c in SHIFTED if c in t.columns]
        row = lambda model, term: t[(t["model"] == model) & (t["term"] == term)]
        bound = row("ddm", "aleatoric_bound")
        if len(bound):
            vals = [float(bound.iloc[0][c]) for c in ["data", *probes]]
            claims.append(Claim(
                "Eq. 6", f"{label}: U_aleatoric (Eq. 6) is part of the per-transition uncertainty U(s, a) of Eq. 8",
                "U = U_aleatoric + U_epistemic, a function of (s, a)",
                "Eq. 6 on data / " + " / ".join(probes) + ": " + " / ".join(f"{v:.4g}" for v in vals), "—",
                math_check(len(set(vals)) > 1), note="∫g² does not depend on (s, a): it cannot rank transitions; "
                                                     "docirl's Ours uses a state-dependent aleatoric term instead",
                **{**ctx, "kind": "mathematics"}))
        epi = row("ddm", "epistemic")
        if len(epi):
            ratios = {c: float(epi.iloc[0][f"{c} / data"]) for c in probes}
            claims.append(Claim(
                "Eq. 7", f"{label}: U_epistemic (Eq. 7, BNN variance) is higher where the model lacks data",
                "qualitative", "median ratio to data: " + ", ".join(f"{c} {v:.2f}×" for c, v in ratios.items()),
                "—", **_one_run(all(v > 1 for v in ratios.values())), **ctx))
        if cal.exists:
            c = cal.table.reset_index()
            ddm = c[(c["model"] == "ddm") & c["term"].isin(["aleatoric", "epistemic", "U"])]
            ens = c[c["model"] == "ensemble"]
            score = lambda frame: max(((float(v), term) for v, term in zip(frame["pooled"], frame["term"]) if v != ""),
                                      default=(None, None))
            (d, dterm), (e, eterm) = score(ddm), score(ens)
            claims.append(Claim(
                "Sec. III-B", f"{label}: the DDM's uncertainty (Eq. 6–7) ranks model errors better than ensemble heuristics",
                "qualitative (no number)",
                f"Spearman with the error, pooled: DDM {dterm} {_fmt(d)} vs ensemble {eterm} {_fmt(e)}",
                "—" if d is None or e is None else f"{d - e:+.3f} (DDM − ensemble)",
                **_one_run(None if d is None or e is None else d >= e, "best term of each model"),
                **{**_context(cal, budget, "dynamics", f"ours {ds}")}))
        same = read_output(root, f"uncertainty-common-target-{ds}") if ds else Output("uncertainty-common-target")
        if same.exists:
            claims.append(_same_target_claim(same, label, budget, ds))
    for ds in _datasets_with(root, "tsr") or [None]:
        tsr = read_output(root, f"tsr-{ds}") if ds else Output("tsr")
        ctx = _context(tsr, budget, "dynamics", f"ours {ds}" if ds else "")
        if not tsr.exists:
            claims.append(Claim("Eq. 9", "TSR penalises unstable transitions", "", "not run", "—", NOT_RUN, **ctx))
            continue
        t = tsr.table.reset_index()
        sampler_note = ""
        if "sampler" in t.columns:  # one block per sampler: the first is the one Ours' penalty uses
            sampler = t["sampler"].iloc[0]
            t, sampler_note = t[t["sampler"] == sampler], f"sampler {sampler}; "
        t = t.set_index("probe")
        var = next(c for c in t.columns if "Var[s']" in c and "median" in c)
        literal = next(c for c in t.columns if "literal" in c)
        stability = next(c for c in t.columns if "stability" in c and "/" not in c)
        t = t.loc[[p for p in ("data", *SHIFTED) if p in t.index]]
        shifted = [p for p in t.index if p != "data"]
        v = {p: float(t.loc[p, var]) for p in t.index}
        lit = {p: float(t.loc[p, literal]) for p in t.index}
        stab = {p: float(t.loc[p, stability]) for p in t.index}
        claims.append(Claim(
            "Eq. 9", f"{ds}: the DDM's Var[s'] (TSR) is larger on shifted inputs than on the data", "qualitative",
            "median Var[s']: " + ", ".join(f"{p} {v[p]:.4g}" for p in t.index), "—",
            **_one_run(all(v[p] > v["data"] for p in shifted), sampler_note.rstrip("; ")), **ctx))
        claims.append(Claim(
            "Eq. 8–9", f"{ds}: −ηZ with Z = exp(−Var[s']) as printed penalises unstable transitions more",
            "penalise the variance (text)", "mean Z per unit η: " + ", ".join(f"{p} {lit[p]:.4f}" for p in t.index),
            "—", math_check(all(lit[p] > lit["data"] for p in shifted)),
            note=(sampler_note + "exp(−Var) falls as Var rises, so −ηZ penalises stable transitions more; "
                  "1 − exp(−Var) (docirl's default 'stability'): " + ", ".join(f"{p} {stab[p]:.4f}" for p in t.index)),
            **{**ctx, "kind": "mathematics"}))
    return claims


# ---------------------------------------------------------------------------------------------
# The page


def all_claims(root: str, budget: str) -> list[Claim]:
    """Every claim, in the paper's order."""
    return (table1_claims(root, budget) + figure_claims(root, budget) + table2_claims(root, budget)
            + table3_claims(root, budget) + theorem_claims(root, budget) + uncertainty_claims(root, budget))


def _md(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


COLUMNS = ("section", "claim", "paper", "ours", "difference", "data", "budget", "seeds", "verdict", "output",
           "commit", "source", "note")


def ledger_lines(root: str) -> list[str]:
    """A Markdown block: for every table under ``root`` whose metadata says which of its cells came
    from the ledger (``docirl.ledger.sources_phrase``), that phrase; and how many tables were
    rendered before the ledger existed (no such note)."""
    import glob

    from docirl.utils import read_json

    noted, older = [], 0
    for path in sorted(glob.glob(os.path.join(root, "tables", "*.meta.json"))):
        meta = read_json(path, "an output's .meta.json")
        if meta.get("ledger"):
            noted.append(f"- `{os.path.basename(path)[:-len('.meta.json')]}`: {meta['ledger']}")
        else:
            older += 1
    if not noted and not older:
        return []
    return (["**Where the numbers come from** (`ledger/`, docs/ledger.md):", ""] + noted
            + [f"- {older} tables carry no ledger note (rendered before the ledger, or computed without one)", ""])


def baseline_lines(root: str) -> list[str]:
    """A Markdown block from ``<root>/clare-diagnosis.json`` (``docirl.tuning.clare_diagnosis``): whether
    CLARE as docirl runs it meets the baseline's floor on the tuning seeds (a check of docirl's baseline,
    not a claim of the paper, so not counted above); empty when the page does not exist."""
    from docirl.utils import read_json

    path = os.path.join(root, "clare-diagnosis.json")
    if not os.path.exists(path):
        return []
    found = read_json(path, "the CLARE diagnosis", keys=("floor", "summary"))
    return ["**The CLARE baseline's own floor** (docirl's check, not a claim of the paper; tuning seeds): "
            f"its learned reward correlates positively with the true reward and it is not below behaviour "
            f"cloning on hopper: {found['summary']}. The measurements and why: "
            "[clare-diagnosis.md](clare-diagnosis.md).", ""] + ([found["finding"], ""] if found.get("finding") else [])


TABLE2_STEPS: tuple[tuple[str, str, str], ...] = (
    ("mlirl", "bc", "IRL adds to cloning the demonstrations"),
    ("mlirl+bc", "mlirl", "the BC term helps the ensemble ML-IRL"),
    ("mlirl+bc", "mlirl+bc-nopenalty", "the ensemble's penalty λ u helps ML-IRL + BC"),
    ("mlirl+ddm-nopenalty", "mlirl+bc-nopenalty", "the DDM helps ML-IRL + BC (no penalty on either model)"),
    ("ours-stability", "mlirl+ddm-nopenalty", "the penalty U + TSR helps (the paper's claim, isolated)"),
    ("ours-seeds-epistemic", "mlirl+ddm-nopenalty", "a U that tracks the model's error (Ours-E) helps"),
    ("ours-seeds-epistemic", "ours-stability", "Ours-E above Ours"),
    ("clare", "bc", "CLARE adds to cloning the demonstrations"),
)
"""docirl's one-change steps between Table II's columns: (method A, method B, what "A above B" means)."""

STEP_WORDS = {REPRODUCED: "A above B", REFUTED: "A below B", INCONCLUSIVE: "inconclusive", NOT_RUN: "not run"}
"""``VERDICT_RULE``'s verdicts read for a hypothesis "A above B" that is docirl's, not the paper's."""


def step_rows(cells: dict, datasets: Iterable[str]) -> list[dict]:
    """``TABLE2_STEPS`` on ``cells`` (``{(dataset, docirl method): Cell}``): per dataset and step, the means,
    the difference and ``VERDICT_RULE``'s verdict on "A above B" (Welch's 95% interval over the seeds,
    ``compare_seeds``; ``STEP_WORDS``)."""
    from docirl.irl.methods import TABLE2_METHODS

    label = {m: lab for lab, m in TABLE2_METHODS.items()}
    rows = []
    for ds in datasets:
        for a, b, meaning in TABLE2_STEPS:
            ca, cb = cells.get((ds, a)), cells.get((ds, b))
            verdict, interval = compare_seeds(1.0, 0.0, ca, cb)
            rows.append({"dataset": ds, "step": meaning, "A": label.get(a, a), "B": label.get(b, b),
                         "A vs B": ("not run" if verdict == NOT_RUN
                                    else f"{ca.mean:.1f} vs {cb.mean:.1f} ({ca.mean - cb.mean:+.1f})"),
                         "verdict": STEP_WORDS[verdict], "interval": interval or "—"})
    return rows


def cells_from_seeds(per_seed) -> dict:
    """``{(dataset, docirl method): Cell}`` from a long frame of final returns (dataset, method = a Table II
    label, seed, value): mean, sample std (None with one seed) and the number of seeds."""
    from docirl.irl.statistics import finite_values, sample_std

    out = {}
    for (ds, lab), g in per_seed.groupby(["dataset", "method"], sort=False):
        method, values = method_of(lab), finite_values(g["value"])
        if method and len(values):
            out[ds, method] = Cell(float(values.mean()), sample_std(values) if len(values) > 1 else None, len(values))
    return out


STEP_RULE = ("Each step changes one thing between two of Table II's columns; the verdict is the rule above read "
             "on *A above B* (it holds when the 95% interval of A − B excludes 0 above it, *A below B* when "
             "below, *inconclusive* otherwise and with one seed)")
"""How ``step_rows``' verdicts read (the claims page and notebook 05 print it)."""


def step_lines(root: str, budget: str) -> list[str]:
    """A Markdown block of ``step_rows`` on the rendered Table II (``tables/table2-irl``). These are
    docirl's controls, not claims of the paper, so they are not counted above; empty when Table II has not
    been rendered."""
    out = read_output(root, "table2-irl")
    if not out.exists:
        return []
    ctx = _context(out, budget, "irl")
    cols = ("dataset", "step", "A", "B", "A vs B", "verdict", "interval")
    lines = ["## docirl's one-change steps in Table II (not claims of the paper)", "",
             f"{STEP_RULE}. Source: [tables/{out.name}.md](tables/{out.name}.md) "
             f"({ctx['source'] or 'numbers of unknown source'}, commit {ctx['commit']}; seeds {ctx['seeds']}; "
             f"data {ctx['data']}).", "",
             "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_md(str(r[c])) for c in cols) + " |" for r in step_rows(table2_cells(out), out.table.index)]
    return lines + [""]


def _rows(claims: list) -> list[str]:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for c in claims:
        cells = [getattr(c, k) for k in COLUMNS]
        cells[COLUMNS.index("verdict")] = f"**{c.verdict}**"
        if c.output:
            links = [f"[{p.strip()}]({p.strip()})" for p in c.output.split(";")]
            cells[COLUMNS.index("output")] = ", ".join(links)
        lines.append("| " + " | ".join(_md(x) for x in cells) + " |")
    return lines


def pre_ledger_lines(claims: Iterable[Claim]) -> list[str]:
    """A Markdown paragraph counting, per section, the run claims whose number comes from ``PRE_LEDGER``;
    empty when there are none."""
    from docirl.campaign_records import records_anchor

    sections: dict[str, int] = {}
    for c in claims:
        if c.source == PRE_LEDGER and c.verdict not in (NOT_RUN, OUTSIDE):
            sections[c.section] = sections.get(c.section, 0) + 1
    if not sections:
        return []
    return [f"**Superseded numbers:** {sum(sections.values())} claims with a verdict (" + ", ".join(
        f"{k}: {v}" for k, v in sections.items()) + f") read outputs of {PRE_LEDGER} (column *source*): "
        "nothing checked their runs' configurations against today's code, and for Tables II and III those "
        "runs predate the tuning protocol ([tuning.md](tuning.md)). They stand until the campaign's ledger "
        f"records replace them; the records so far: [campaign.md](campaign.md#{records_anchor()}).", ""]


def outside_lines(claims: Iterable[Claim], budget: str) -> list[str]:
    """One line per section for the claims whose data the budget does not plan (``OUTSIDE``): how many,
    and on which datasets or tasks (each claim's text starts with its dataset or task); empty when none."""
    per: dict[str, list[str]] = {}
    for c in claims:
        if c.verdict == OUTSIDE:
            per.setdefault(c.section, []).append(c.claim.split(":", 1)[0])
    if not per:
        return []
    return ([f"**Outside the `{budget}` budget** (its plan has no cells for these datasets; the `paper` budget "
             "has them), listed once instead of as rows:", ""]
            + [f"- {section}: {len(names)} claims, on {', '.join(dict.fromkeys(names))}" for section, names in per.items()]
            + [""])


def render(claims: Iterable[Claim], budget: str, sources: Iterable[str] = (), baselines: Iterable[str] = ()) -> str:
    """The Markdown page: the verdict counts, the rule, where the numbers come from (``sources``:
    ``ledger_lines``), the baselines' own checks (``baselines``: ``baseline_lines``), the experimental
    claims, then the claims about the paper's mathematics."""
    from docirl.provenance import NOT_RECORDED

    claims = list(claims)
    experiments = [c for c in claims if c.kind != "mathematics"]
    mathematics = [c for c in claims if c.kind == "mathematics"]
    counts = {v: sum(c.verdict == v for c in experiments) for v in VERDICTS}
    math_counts = {v: sum(c.verdict == v for c in mathematics) for v in MATH_VERDICTS}
    unrecorded = sum(c.commit == NOT_RECORDED for c in claims if c.verdict not in (NOT_RUN, OUTSIDE))
    lines = [f"# Claims of the paper, checked at the `{budget}` budget", "",
             "Generated by `docirl.claims` from the result files under this folder (`python -m docirl.pipeline "
             f"index --budget {budget}`, the last step of `make paper BUDGET={budget}`); nothing here is typed.", "",
             "**Experiments:** " + ", ".join(f"{n} {v}" for v, n in counts.items()) + f" ({len(experiments)} claims). "
             "**The paper's mathematics:** " + ", ".join(f"{n} {v}" for v, n in math_counts.items())
             + f" ({len(mathematics)} claims, below the experiments).", "",
             f"**Verdict rule**, the same for every experimental claim: {VERDICT_RULE}. A claim about the paper's "
             "own derivations (a theorem, the sign of an equation) *holds* or *does not hold* by computation and "
             "is not counted as an experiment. *not run*: the output or the cell is missing at this budget; "
             "*not checked*: the output exists but holds no number the claim can be tested on. "
             "**Stand-in data is not D4RL**: only signs and orderings compare with the paper there, so "
             "\"ours − paper\" is printed only for the same data. *budget* is ours as a fraction of the paper's "
             "scale (docirl's `paper` budget).", ""]
    if unrecorded:
        lines += [f"**Provenance:** {unrecorded} rows come from outputs rendered before docirl recorded the commit "
                  "in each output (`commit: not recorded`); their date and seeds are in each output's "
                  "`.meta.json`.", ""]
    lines += pre_ledger_lines(claims)
    lines += list(sources)
    lines += list(baselines)
    lines += outside_lines(experiments, budget)
    lines += ["## Experiments", ""] + _rows([c for c in experiments if c.verdict != OUTSIDE])
    lines += ["", "## The paper's mathematics", ""] + _rows(mathematics)
    return "\n".join(lines) + "\n"


def page_text(root: str, budget: str) -> str:
    """The claims page of ``root`` (``reports/<budget>``): ``render`` of every claim with the ledger,
    baseline and one-change-step blocks."""
    return render(all_claims(root, budget), budget, ledger_lines(root), baseline_lines(root) + step_lines(root, budget))


def write_claims(root: str, budget: str) -> str:
    """Write ``<root>/claims.md`` (``root``: ``reports/<budget>``) atomically; returns its path."""
    from docirl.utils import atomic_path

    path = os.path.join(root, "claims.md")
    text = page_text(root, budget)
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(text)
    return path
