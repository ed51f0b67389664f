"""The closing "what we see" cells of notebooks 00-06, written from the computed tables.

Each builder takes the numbers a notebook has just computed and returns Markdown sentences, so a
conclusion stays true when the numbers change: what the data is, which bound is larger, which model
or method comes out ahead, by how much, and whether that is the paper's ordering. Every number in a
sentence comes from the inputs. They compare means; with few seeds a difference smaller than the
seeds' spread is called so, and with one seed no spread is claimed. Missing or non-finite inputs are
named in the text rather than raised. Nothing here reads files or trains anything.

Wording rules the builders share: a factor below 1 is a fall ("falls to 0.8×"), within ``TIE`` of 1
it is level; a fraction of a peak or a ratio to a reference is only formed when both numbers are
positive, otherwise the sentence gives the difference; two numbers within ``TIE`` of each other are
"about equal"; a run whose last value is its peak "ends at its peak".
"""

from __future__ import annotations

import math
import re
from typing import Iterable, Mapping, Optional

import numpy as np

TIE = 0.01
"""Relative difference below which two numbers are called "about equal"."""

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_MISSING = (np.zeros(0), np.zeros((0, 0)))


def leading_number(cell) -> float:
    """The first number of a table cell: ``"0.136±0.007"`` -> 0.136, ``"812.5 (1 seed)"`` -> 812.5,
    a number -> itself, ``"not run"`` / None / NaN -> NaN."""
    if cell is None:
        return math.nan
    if isinstance(cell, (int, float, np.floating, np.integer)):
        return float(cell)
    match = _NUMBER.search(str(cell))
    return float(match.group()) if match else math.nan


def _finite(*values) -> bool:
    """Whether every value is a finite number (None and non-numbers are not)."""
    try:
        return all(v is not None and np.isfinite(float(v)) for v in values)
    except (TypeError, ValueError):
        return False


def _f(v: float, digits: int = 3) -> str:
    """A number for a sentence: thousands with separators ('1,234'), hundreds without decimals,
    smaller ones to ``digits`` significant digits; 'n/a' when not finite."""
    if not _finite(v):
        return "n/a"
    v = float(v)
    a = abs(v)
    if a >= 1000:
        return f"{v:,.0f}"
    if a >= 100:
        return f"{v:.0f}"
    text = f"{v:.{digits}g}"
    if "e" in text:  # 1.2e-05 -> 1.2e-5
        mantissa, exponent = text.split("e")
        text = f"{mantissa}e{int(exponent)}"
    return text


def _signed(d: float) -> str:
    """A difference with its sign, formatted as ``_f``: '+1,234', '+12.3', '-0.042'; '0'; 'n/a' when not finite."""
    if not _finite(d):
        return "n/a"
    if d == 0:
        return "0"
    return ("+" if d > 0 else "-") + _f(abs(d))


def _pct(v: float, against: Optional[float] = None) -> str:
    """A fraction as a percentage ('39%'); with ``against`` (a threshold), as many decimals as it
    takes for the two not to print alike, so '80%' never reads as below an 80% test."""
    if not _finite(v):
        return "n/a"
    digits = 0
    if against is not None and _finite(against) and v != against:
        while digits < 4 and f"{v:.{digits}%}" == f"{against:.{digits}%}":
            digits += 1
    return f"{v:.{digits}%}"


def _times(v: float, digits: int = 3) -> str:
    """A factor: '1.7×' ('n/a' when not finite)."""
    return f"{_f(v, digits)}×" if _finite(v) else "n/a"


def _change(factor: float, past: bool = True) -> str:
    """A factor (end / start) as words: "grew 1.7×" / "fell to 0.3×" / "stayed level" (or, with
    ``past=False``, "rises 1.7×" / "falls to 0.3×" / "stays level"); within ``TIE`` of 1 it is level."""
    if not _finite(factor):
        return "changed by an unmeasured factor" if past else "changes by an unmeasured factor"
    if abs(factor - 1) < TIE:
        return f"stayed level ({_times(factor)})" if past else f"stays level ({_times(factor)})"
    if factor > 1:
        return f"grew {_times(factor)}" if past else f"rises {_times(factor)}"
    return f"fell to {_times(factor)}" if past else f"falls to {_times(factor)}"


def _seeds(n: int) -> str:
    return "one seed" if n == 1 else f"{n} seeds"


def _span(values, fmt) -> str:
    """'a–b' of the smallest and largest finite ``values``, one value when they print alike, 'n/a'
    when none is finite."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return "n/a"
    lo, hi = fmt(float(v.min())), fmt(float(v.max()))
    return lo if lo == hi else f"{lo}–{hi}"


def _relative(a: float, b: float) -> float:
    """(a - b) / |b| (NaN when b is 0 or either is not finite)."""
    if not _finite(a, b) or b == 0:
        return math.nan
    return (a - b) / abs(b)


def compare(a: float, b: float, higher_is_better: bool, tie: float = TIE) -> int:
    """+1 if ``a`` is better than ``b``, -1 if worse, 0 if within ``tie`` (relative) or undefined."""
    if _finite(a, b) and a == b:
        return 0
    r = _relative(a, b)
    if not np.isfinite(r):
        if _finite(a, b) and b == 0:  # a relative difference to 0 is undefined; the sign is not
            return 1 if (a > b) == higher_is_better else -1
        return 0
    if abs(r) < tie:
        return 0
    return 1 if (r > 0) == higher_is_better else -1


def _best(keys, value):
    """The key with the largest finite ``value(key)``; None when no value is finite."""
    scored = [(float(value(k)), k) for k in keys if _finite(value(k))]
    return max(scored, key=lambda s: s[0])[1] if scored else None


def _get(frame, row, column) -> float:
    """``frame.loc[row, column]`` as a float, NaN when the row or the column is missing."""
    try:
        return float(frame.loc[row, column])
    except (KeyError, TypeError, ValueError):
        return math.nan


def _seed_mean(values: np.ndarray) -> np.ndarray:
    """Mean over seeds (axis 0) of the finite values; NaN where a column has none."""
    values = np.atleast_2d(np.asarray(values, float))
    finite = np.isfinite(values)
    count = finite.sum(axis=0)
    total = np.where(finite, values, 0.0).sum(axis=0)
    return np.divide(total, count, out=np.full(values.shape[1], np.nan), where=count > 0)


def _task(dataset: str) -> str:
    return dataset.split("-")[0]


# ----------------------------------------------------------------------------------------------
# Notebook 00: the datasets
# ----------------------------------------------------------------------------------------------

def _count(n, one: str, many: str) -> str:
    return f"{_f(n)} {one if n == 1 else many}"


def _relation(mean: float, reference: float) -> str:
    """'the data's mean is 122 below it' / '... above it' / '... about equal to it' (``TIE``)."""
    if compare(mean, reference, higher_is_better=True) == 0:
        return "about equal to the data's mean"
    return f"the data's mean is {_f(abs(mean - reference))} {'above' if mean > reference else 'below'} it"


def dataset_overview(datasets: Mapping[str, Mapping]) -> str:
    """Notebook 00 in sentences, one item per dataset: where the data comes from, its size, the
    returns of its trajectories, and those returns against D4RL's random and expert references and
    against the behaviour policies that produced it.

    ``datasets[name]`` holds ``source`` (``docirl.data.stats.source_label``), ``summary``
    (``docirl.data.stats.summary``), optionally ``random`` and ``expert`` (D4RL's reference returns of
    the task, ``docirl.envs.get_task(task).ref_min_score`` / ``ref_max_score``) and ``behaviour``
    (label -> evaluation return of each behaviour policy, ``docirl.data.stats.behaviour_returns``;
    empty for D4RL and Minari files) and ``expert_policy`` (the evaluation return of docirl's expert
    policy for the task, for stand-in data; else the behaviour policy whose label names the expert).
    A ratio to the expert is only formed when both returns are positive; otherwise the difference
    is given."""
    if not datasets:
        return "No dataset was loaded, so there is nothing to describe."
    lines = []
    for name, entry in datasets.items():
        entry = entry or {}
        info = entry.get("summary") or {}
        source = entry.get("source") or "unknown source"
        head = f"- **{name}** ({source}): "
        n, trajectories = info.get("transitions"), info.get("trajectories")
        if not _finite(n) or not _finite(trajectories):
            lines.append(head + "no size recorded (the summary has no transition or trajectory count).")
            continue
        size = f"{_count(n, 'transition', 'transitions')} in {_count(trajectories, 'trajectory', 'trajectories')}"
        ends = []
        if _finite(info.get("mean_length")):
            ends.append(f"mean length {_f(info['mean_length'])} steps")
        if _finite(info.get("terminals")) and _finite(info.get("timeouts")):
            ends.append(f"{_f(info['terminals'])} ending in a terminal state, {_f(info['timeouts'])} at the time limit")
        if ends:
            size += f" ({'; '.join(ends)})"
        dims = [f"{_f(info[k])}-dimensional {w}" for k, w in (("obs_dim", "states"), ("act_dim", "actions"))
                if _finite(info.get(k))]
        text = head + size + (", " + " and ".join(dims) if dims else "") + "."
        mean = info.get("return_mean")
        if not _finite(mean):
            lines.append(text + " No trajectory returns recorded.")
            continue
        mean = float(mean)
        if trajectories == 1:
            text += f" Its one trajectory returns {_f(mean)} (one trajectory: no spread measured)."
        else:
            text += f" Trajectory returns {_f(mean)}"
            if _finite(info.get("return_std")):
                text += f" ± {_f(info['return_std'])} (mean ± std over {_f(trajectories)} trajectories)"
            if _finite(info.get("return_min"), info.get("return_max")):
                text += f", from {_f(info['return_min'])} to {_f(info['return_max'])}"
            text += "."
        lo, hi = entry.get("random"), entry.get("expert")
        if _finite(lo, hi) and hi != lo:
            score = 100 * (mean - lo) / (hi - lo)
            text += (f" D4RL-normalised score {_f(score)} (0 is D4RL's random-policy return, {_f(lo)}; 100 its expert "
                     f"return, {_f(hi)})" + (": below the random policy." if score < 0 else
                                             ": above the expert." if score > 100 else "."))
        elif _finite(lo, hi):
            text += f" D4RL's random and expert references are equal ({_f(lo)}), so no normalised score."
        else:
            text += " No D4RL reference returns for this task, so no normalised score."
        behaviour = {k: float(v) for k, v in (entry.get("behaviour") or {}).items() if _finite(v)}
        if behaviour:
            text += " Evaluation return of the behaviour " + ("policy" if len(behaviour) == 1 else "policies") + ": " + "; ".join(
                f"{label} {_f(r)}, {_relation(mean, r)}" for label, r in behaviour.items()) + "."
        expert = entry.get("expert_policy")
        if not _finite(expert):
            expert = next((r for label, r in behaviour.items() if "expert" in label), None)
        if _finite(expert):
            expert = float(expert)
            text += (f" docirl's expert policy returns {_f(expert)} in evaluation; "
                     + (f"the data's mean return is {_pct(mean / expert)} of it." if mean > 0 and expert > 0 else
                        _relation(mean, expert) + " (no ratio: the two returns are not both positive)."))
        elif not behaviour:
            text += " No behaviour policy of docirl's is recorded for this data, so the only expert reference is D4RL's."
        lines.append(text)
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# Notebook 01: the aleatoric bounds
# ----------------------------------------------------------------------------------------------

QUADRATURE_TOL = 1e-6
"""Relative difference below which a closed form and its quadrature (or two variances that are
equal in theory) are called equal."""

_CLAIMS = {
    "theorem1_holds": "Theorem 1, ∫g² ≤ κ²T",
    "thm2_claim_within_0_1": "Theorem 2's claim that VE's bound lies within [0, 1]",
    "thm2_eq21_matches": "Eq. 21, VE's derivation, equals the closed form",
    "thm3_holds": "Theorem 3, VP's ∫g² ≤ β_max T",
    "thm4_claim_g2_le_1": "Theorem 4's claim that sub-VP's g² ≤ 1",
    "thm4_g2_le_beta_max": "sub-VP's g² ≤ β_max (the corrected Theorem 4)",
    "thm4_integral_le_MT": "sub-VP's ∫g² ≤ β_max T (Eq. 27)",
}
"""How a ``theorem_checks`` flag reads in a sentence; a flag not listed here reads as its name."""


def _family(name: str) -> tuple[str, str]:
    """'sub-VP (β 0.1→20)' -> ('sub-VP', '(β 0.1→20)'): the SDE family and its settings."""
    family, _, settings = str(name).partition(" ")
    return family, settings


def _f_apart(v: float, other: float, digits: int = 4) -> str:
    """``v`` as ``_f`` with as many more significant digits as it takes not to print as ``other``."""
    text = _f(v, digits)
    while _finite(v, other) and v != other and text == _f(other, digits) and digits < 10:
        digits += 1
        text = _f(v, digits)
    return text


def _claim_evidence(key: str, row: Mapping) -> str:
    """The number behind a failed claim of ``theorem_checks``."""
    if key == "thm2_claim_within_0_1":
        return f"∫g² = {_f(row.get('closed_form'), 4)}"
    if key == "thm4_claim_g2_le_1":
        return f"sup g² = {_f(row.get('sup_g2'), 4)}"
    if key == "thm2_eq21_matches":
        return f"Eq. 21 gives {_f(row.get('thm2_eq21_value'), 6)}, the closed form {_f(row.get('closed_form'), 6)}"
    return f"∫g² = {_f(row.get('closed_form'), 4)}, sup g² = {_f(row.get('sup_g2'), 4)}"


def aleatoric_bounds(bounds, mc_table=None, checks: Optional[Mapping[str, Mapping]] = None,
                     tolerance: Optional[float] = None, edm_noise=None,
                     main: Optional[Iterable[str]] = None) -> str:
    """Notebook 01 in sentences: whether the closed forms of ∫₀¹g² match quadrature, how the bounds
    of VE, VP and sub-VP order, whether the variance the forward SDE adds (analytic and Monte Carlo)
    stays under ∫₀ᵗg², which theorem statements hold, and what EDM's sampler injects.

    ``bounds``: DataFrame indexed by SDE label (``"<family> <settings>"``, e.g. ``"VP (β 0.1→20)"``)
    with columns ``closed form``, ``quadrature``, ``sup g²`` and optionally ``relative error``;
    ``main``: the labels whose bounds are ordered in one line (default: the first row of each family);
    ``mc_table``: indexed by (SDE, t) with ``MC variance``, ``analytic variance``, ``∫₀ᵗ g²`` and
    optionally ``MC / analytic``; ``tolerance``: the allowed |MC / analytic − 1|; ``checks``:
    ``docirl.dynamics.score_sde.theorem_checks()``; ``edm_noise``: indexed by ``S_churn`` with
    ``steps`` and ``injected variance``."""
    if bounds is None or len(bounds) == 0:
        return "No bounds were computed, so there is nothing to conclude."
    lines = []
    closed, quad = bounds["closed form"].astype(float), bounds["quadrature"].astype(float)
    rel = (bounds["relative error"].astype(float) if "relative error" in bounds
           else (closed - quad).abs() / quad.abs())
    off = [str(k) for k, v in rel.items() if not (_finite(v) and v < QUADRATURE_TOL)]
    if off:
        lines.append(f"- **Closed forms**: ∫₀¹g² in closed form does **not** match quadrature on {len(off)} of "
                     f"{len(bounds)} schedules ({', '.join(off)}; largest relative error {_f(float(rel.max()))}).")
    else:
        lines.append(f"- **Closed forms**: ∫₀¹g² in closed form matches quadrature on all {len(bounds)} schedules "
                     f"(largest relative error {_f(float(rel.max()))}).")

    labels = list(bounds.index)
    if main is None:
        firsts = {}
        for label in labels:
            firsts.setdefault(_family(label)[0], label)
        main = list(firsts.values())
    main = [m for m in main if m in bounds.index and _finite(closed[m])]
    if len(main) > 1:
        ranked = sorted(main, key=lambda m: -closed[m])
        text = f"{ranked[0]} {_f(closed[ranked[0]], 4)}"
        for a, b in zip(ranked, ranked[1:]):
            text += (" ≈ " if compare(closed[b], closed[a], higher_is_better=True) == 0 else " > ") + f"{b} {_f(closed[b], 4)}"
        lines.append(f"- **Ordering of the bounds** ∫₀¹g²: {text}.")
    pairs = {}
    for label in labels:
        family, settings = _family(label)
        pairs.setdefault(settings, {})[family] = label
    vp_pairs = [(p["VP"], p["sub-VP"]) for p in pairs.values() if "VP" in p and "sub-VP" in p]
    if vp_pairs:
        below = [(v, s) for v, s in vp_pairs if closed[s] < closed[v]]
        lines.append(f"- sub-VP's bound is below VP's with the same β range on {len(below)} of {len(vp_pairs)} ranges ("
                     + "; ".join(f"β {_family(s)[1].strip('()β ')}: {_f_apart(closed[s], closed[v])} vs "
                                 f"{_f_apart(closed[v], closed[s])}"
                                for v, s in vp_pairs) + ").")
    ve = [label for label in labels if _family(label)[0] == "VE" and _finite(closed[label])]
    if ve:
        above = [label for label in ve if closed[label] > 1]
        lines.append(f"- VE's ∫₀¹g² is above 1 on {len(above)} of {len(ve)} σ ranges (from "
                     f"{_f_apart(float(closed[ve].min()), 1.0)} to {_f_apart(float(closed[ve].max()), 1.0)}), so a bound "
                     f"\"within [0, 1]\" "
                     + ("does not hold in general." if above else "holds on every σ range here."))
    if "sup g²" in bounds:
        sup = bounds["sup g²"].astype(float)
        under = [label for label in labels
                 if _finite(closed[label], sup[label]) and closed[label] <= sup[label] * (1 + QUADRATURE_TOL)]
        lines.append(f"- ∫₀¹g² ≤ sup g² · 1 (Theorem 1 on [0, 1]) on {len(under)} of {len(labels)} schedules"
                     + ("." if len(under) == len(labels) else
                        f"; not on {', '.join(str(x) for x in labels if x not in under)}."))

    if checks:
        verdicts: dict = {}  # flag -> {True: [sde keys], False: [(sde key, evidence)]}
        for key, row in checks.items():
            for flag, value in row.items():
                if isinstance(value, (bool, np.bool_)):
                    verdicts.setdefault(flag, {True: [], False: []})[bool(value)].append(
                        key if value else (key, _claim_evidence(flag, row)))
        holds, fails = [], []
        for flag, by in verdicts.items():
            claim = _CLAIMS.get(flag, f"`{flag}`")
            per_sde = flag not in _CLAIMS or flag == "theorem1_holds"
            if by[True]:
                holds.append(claim + (f" for {', '.join(f'`{k}`' for k in by[True])}" if per_sde else ""))
            for k, evidence in by[False]:
                fails.append(claim + (f" for `{k}`" if per_sde else "") + f": {evidence}")
        if holds or fails:
            lines.append("- **Theorem statements** at the default settings. Hold: "
                         + ("; ".join(holds) if holds else "none") + ". Do **not** hold: "
                         + ("; ".join(fails) if fails else "none") + ".")

    if mc_table is not None and len(mc_table):
        need = {"MC variance", "analytic variance", "∫₀ᵗ g²"}
        if not need <= set(mc_table.columns):
            lines.append(f"- Monte Carlo: the table lacks {sorted(need - set(mc_table.columns))}, so no check.")
        else:
            mc = mc_table.astype(float)
            ratio = mc["MC / analytic"] if "MC / analytic" in mc else mc["MC variance"] / mc["analytic variance"]
            deviation = (ratio - 1).abs()
            worst = deviation.idxmax() if deviation.notna().any() else None
            text = (f"- **Monte Carlo**: over {len(mc)} (SDE, t) points the simulated variance is "
                    f"{_span(ratio, _times)} the analytic one")
            if worst is not None:
                where = f"{worst[0]} at t = {_f(worst[1])}" if isinstance(worst, tuple) and len(worst) == 2 else f"row {worst}"
                text += f" (largest deviation {_pct(float(deviation[worst]))}, {where})"
            if tolerance is not None and _finite(tolerance):
                out = int((~(deviation < tolerance)).sum())
                text += (f": within the Monte Carlo tolerance (±{_pct(tolerance)}) everywhere." if out == 0 else
                         f": **outside** the Monte Carlo tolerance (±{_pct(tolerance)}) at {out} of {len(mc)} points.")
            else:
                text += "."
            lines.append(text)
            per_sde = mc.index.nlevels == 2  # (SDE, t); a flat index has no per-SDE times to read
            for sde in (dict.fromkeys(mc.index.get_level_values(0)) if per_sde else ()):
                rows = mc.xs(sde, level=0)
                analytic, integral, sim = rows["analytic variance"], rows["∫₀ᵗ g²"], rows["MC variance"]
                equal = bool(((analytic - integral).abs() <= QUADRATURE_TOL * integral.abs()).all())
                t_end = rows.index[-1]
                mc_above = int((sim > integral).sum())
                if equal:
                    lines.append(f"  - {sde}: the added variance equals ∫₀ᵗg² at every t (no drift: the bound is "
                                 f"attained); the Monte Carlo estimate is above it at {mc_above} of {len(rows)} times, "
                                 f"as a noisy estimate of an attained bound can be.")
                    continue
                under = int((analytic < integral).sum())
                share = float(analytic[t_end] / integral[t_end]) if _finite(integral[t_end]) and integral[t_end] > 0 else math.nan
                lines.append(f"  - {sde}: the added variance is below ∫₀ᵗg² at {under} of {len(rows)} times (at t = "
                             f"{_f(t_end)}: {_f(float(analytic[t_end]), 4)} vs {_f(float(integral[t_end]), 4)}"
                             + (f", {_pct(share)} of the bound" if _finite(share) else "") + "); the Monte Carlo estimate "
                             + ("stays under it at every t." if mc_above == 0 else
                                f"is **above** it at {mc_above} of {len(rows)} times."))

    if edm_noise is not None and len(edm_noise) and "injected variance" in edm_noise:
        table = edm_noise.reset_index()
        if "S_churn" in table:
            injected = table["injected variance"].astype(float)
            zero = table[table["S_churn"].astype(float) == 0]
            rest = table[table["S_churn"].astype(float) != 0]
            text = "- **EDM's sampler**: "
            if len(zero):
                text += (f"with S_churn = 0 it injects {_span(zero['injected variance'], _f)} after the prior sample "
                         + ("(deterministic)" if (zero["injected variance"].astype(float) == 0).all() else "") + "; ")
            if len(rest):
                top = injected[rest.index].idxmax()
                steps = f", {_f(float(table.loc[top, 'steps']))} steps" if "steps" in table else ""
                text += (f"with churn it injects {_span(rest['injected variance'], _f)}, most at S_churn = "
                         f"{_f(float(table.loc[top, 'S_churn']))}{steps}; the same amount for every (s, a).")
            lines.append(text.rstrip("; ") + ("" if text.endswith(".") else "."))
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# Notebook 02: Table I, Fig. 2, Fig. 3
# ----------------------------------------------------------------------------------------------

def dynamics_accuracy(table, paper_rmsd: Optional[Mapping[str, Mapping[str, float]]] = None,
                      budget: str = "", source: str = "") -> str:
    """Table I in sentences. ``table``: DataFrame indexed by (dataset, kind) with kinds ``ddm`` and
    ``ensemble`` and numeric columns ``rmsd`` and ``pearson_delta`` (means over seeds);
    ``paper_rmsd``: task -> {"ddm": RMSD, "ensemble": RMSD} of the paper's Table I (D4RL). A dataset
    without both models' RMSD is named and left out of the counts."""
    lines, wins, agree, compared, measured = [], 0, 0, 0, 0
    datasets = list(dict.fromkeys(table.index.get_level_values(0)))
    for ds in datasets:
        d_rmsd, e_rmsd = _get(table, (ds, "ddm"), "rmsd"), _get(table, (ds, "ensemble"), "rmsd")
        if not _finite(d_rmsd, e_rmsd):
            missing = [k for k, v in (("DDM", d_rmsd), ("ensemble", e_rmsd)) if not _finite(v)]
            lines.append(f"- **{ds}**: no held-out RMSD for the {' and the '.join(missing)}, so no comparison.")
            continue
        measured += 1
        c = compare(d_rmsd, e_rmsd, higher_is_better=False)
        wins += c > 0
        who = {1: "the DDM is more accurate", -1: "the ensemble is more accurate", 0: "the two are about equal"}[c]
        gap = ("" if c == 0 or not _finite(_relative(d_rmsd, e_rmsd)) else
               f" (the DDM's RMSD is {_pct(abs(_relative(d_rmsd, e_rmsd)))} {'below' if d_rmsd < e_rmsd else 'above'} "
               f"the ensemble's)")
        d_p, e_p = _get(table, (ds, "ddm"), "pearson_delta"), _get(table, (ds, "ensemble"), "pearson_delta")
        text = f"- **{ds}**: RMSD {_f(d_rmsd)} (DDM) vs {_f(e_rmsd)} (ensemble): {who}{gap}"
        text += f"; Pearson on Δs {_f(d_p)} vs {_f(e_p)}." if _finite(d_p) or _finite(e_p) else "."
        paper = (paper_rmsd or {}).get(_task(ds))
        if paper and _finite(paper.get("ddm"), paper.get("ensemble")):
            pc = compare(paper["ddm"], paper["ensemble"], higher_is_better=False)
            compared += 1
            agree += pc == c
            paper_who = {1: "has the DDM ahead", -1: "has the ensemble ahead", 0: "has the two about equal"}[pc]
            text += (f" The paper (D4RL) {paper_who} ({_f(paper['ddm'])} vs {_f(paper['ensemble'])}): "
                     f"{'same ordering' if pc == c else 'a different ordering'}.")
        lines.append(text)
    if not measured:
        head = "No dataset has a held-out RMSD for both models, so no comparison"
    else:
        head = f"The DDM has the lower held-out RMSD on {wins} of {measured} dataset(s)"
        if compared:
            head += f"; the paper's ordering is reproduced on {agree} of {compared}"
    context = ", ".join(x for x in (f"{budget} budget" if budget else "", source) if x)
    head += f" ({context})." if context else "."
    return "\n".join([head, *lines])


def model_size(counts) -> str:
    """Fig. 2 in sentences. ``counts``: DataFrame indexed by dataset with ``ddm``, ``ensemble`` and
    optionally ``ddm_means`` (``docirl.experiments.report_inputs.parameter_counts``). Datasets
    without both counts are named and left out."""
    if counts is None or len(counts) == 0 or not {"ddm", "ensemble"} <= set(counts.columns):
        return "No parameter counts for both models, so no comparison of their sizes."
    counts = counts.astype(float)
    ok = counts["ddm"].gt(0) & counts["ensemble"].gt(0)
    missing = [str(ds) for ds in counts.index[~ok]]
    counts = counts[ok]
    if len(counts) == 0:
        return f"No positive parameter counts for both models ({', '.join(missing)}), so no comparison of their sizes."
    ratio = counts["ensemble"] / counts["ddm"]
    text = (f"The ensemble has {_span(ratio, _times)} the parameters of the DDM as stored "
            f"(the DDM: {_span(counts['ddm'], _f)}; the ensemble: {_span(counts['ensemble'], _f)})")
    if "ddm_means" in counts and counts["ddm_means"].gt(0).any():
        means_only = counts["ensemble"] / counts["ddm_means"].where(counts["ddm_means"] > 0)
        text += f", {_span(means_only, _times)} counting only the DDM's weight means"
    if bool((ratio > 1).all()):
        every = "on every dataset" if len(counts) > 1 else f"on {counts.index[0]}"
        text += f". The DDM is the smaller model {every}, as the paper's Fig. 2 says."
    else:
        larger = [str(ds) for ds in counts.index[ratio <= 1]]
        text += f". **Not the paper's Fig. 2**: the DDM is at least as large as the ensemble on {', '.join(larger)}."
    if missing:
        text += f" No counts for both models on {', '.join(missing)}."
    return text


def convergence(histories: Mapping, datasets: Iterable[str], fraction: float = 0.95) -> str:
    """Fig. 3 in sentences. ``histories[(dataset, kind)] = (steps [T], values [S, T], seeds)``
    (``docirl.experiments.report_inputs.fit_histories``): the final held-out Pearson of each model (mean over
    seeds) and the first step at which the mean reaches ``fraction`` of it (only defined for a
    positive final value)."""
    lines = []
    for ds in datasets:
        final, reach = {}, {}
        for kind in ("ddm", "ensemble"):
            if (ds, kind) not in histories:
                continue
            steps, values, _ = histories[ds, kind]
            values = np.atleast_2d(np.asarray(values, float))
            if values.size == 0 or not np.isfinite(values).any():
                continue
            mean = _seed_mean(values)
            keep = np.isfinite(mean)
            steps, mean = np.asarray(steps, float)[keep], mean[keep]
            final[kind] = float(mean[-1])
            reach[kind] = float(steps[int(np.argmax(mean >= fraction * mean[-1]))]) if mean[-1] > 0 else math.nan
        if len(final) < 2:
            lines.append(f"- **{ds}**: not both models have a fit history"
                         + (f" (only the {'DDM' if 'ddm' in final else 'ensemble'})." if final else "."))
            continue
        c = compare(final["ddm"], final["ensemble"], higher_is_better=True)
        ahead = {1: "the DDM ends higher", -1: "the ensemble ends higher", 0: "both end about equal"}[c]
        text = f"- **{ds}**: final Pearson (Δs) {_f(final['ddm'])} (DDM) vs {_f(final['ensemble'])} (ensemble): {ahead}"
        if _finite(reach["ddm"], reach["ensemble"]):
            faster = ("the DDM gets there first" if reach["ddm"] < reach["ensemble"] else
                      "the ensemble gets there first" if reach["ensemble"] < reach["ddm"] else
                      "both get there at the same step")
            text += (f"; {_pct(fraction)} of its final value after {_f(reach['ddm'])} vs {_f(reach['ensemble'])} "
                     f"steps ({faster}).")
        else:
            no = [k for k in ("ddm", "ensemble") if not _finite(reach[k])]
            text += (f"; no time to {_pct(fraction)} of the final value for the "
                     f"{' and the '.join('DDM' if k == 'ddm' else 'ensemble' for k in no)} (a final Pearson that is not "
                     f"positive has no such fraction).")
        lines.append(text)
    return "\n".join(["Fig. 3 (the paper: the DDM converges faster on Hopper and HalfCheetah and higher on "
                      "Walker2d and Ant):", *lines])


# ----------------------------------------------------------------------------------------------
# Notebook 03: uncertainty
# ----------------------------------------------------------------------------------------------

DDM_PENALTY = ("ddm", "U")
SEED_VARIANT = ("ddm-seeds", "U")
"""The seed-ensemble variant's U (``docirl.dynamics.ddm_seeds``), reported beside the paper's when measured."""
ENSEMBLE_HEURISTICS = ("mopo_max_std", "ensemble_var", "ensemble_std")


def _missing_rows(name: str, frame) -> Optional[str]:
    """The sentence for a table without the DDM's U or any ensemble heuristic, else None."""
    heuristics = [t for t in ENSEMBLE_HEURISTICS if ("ensemble", t) in frame.index]
    if DDM_PENALTY in frame.index and heuristics:
        return None
    lacking = ([f"the DDM's U {DDM_PENALTY}"] if DDM_PENALTY not in frame.index else []) + (
        [f"an ensemble heuristic ({', '.join(ENSEMBLE_HEURISTICS)})"] if not heuristics else [])
    return f"No {name} conclusion: the table has no row for {' and no row for '.join(lacking)}."


def uncertainty_ranking(calibration, ood, probe: str, dataset: str = "") -> str:
    """Sec. III-B in sentences: does the DDM's U rank the model's error at least as well as the
    ensemble's heuristics, and does it rise off the data as much as the error does?

    ``calibration``: Spearman(term, error) indexed by (model, term) with a column per probe and
    ``pooled`` (``docirl.measure.analysis.calibration_table``); ``ood``: medians with ``<probe> /
    data`` columns and ``actual error`` rows (``ood_table``). A table without the DDM's U or any
    ensemble heuristic gives one sentence saying so."""
    missing = _missing_rows("calibration", calibration)
    if missing:
        return missing
    heuristics = [t for t in ENSEMBLE_HEURISTICS if ("ensemble", t) in calibration.index]
    where = f" on {dataset}" if dataset else ""
    lines = []
    for column, name in (("pooled", "pooled over all probes"), (probe, f"on `{probe}`")):
        if column not in calibration.columns:
            continue
        u = _get(calibration, DDM_PENALTY, column)
        best = _best(heuristics, lambda t: _get(calibration, ("ensemble", t), column))
        h = _get(calibration, ("ensemble", best), column) if best else math.nan
        if not _finite(u, h):
            lines.append(f"- {name.capitalize()}{where}: Spearman not measured for "
                         + ("the DDM's U" if not _finite(u) else "any ensemble heuristic") + ", so no comparison.")
            continue
        c = compare(u, h, higher_is_better=True, tie=0.02)
        verdict = {1: "the DDM's U ranks its model's error **better** than the ensemble's heuristics rank theirs",
                   -1: "the ensemble's heuristics rank their model's error **better** than the DDM's U ranks its",
                   0: "the DDM's U and the ensemble's best heuristic rank their errors about equally well"}[c]
        lines.append(f"- {name.capitalize()}{where}: {verdict} (Spearman {_f(u, 2)} for U vs {_f(h, 2)} for `{best}`).")
        if SEED_VARIANT in calibration.index:
            v = _get(calibration, SEED_VARIANT, column)
            if not _finite(v):
                continue
            cv = compare(v, h, higher_is_better=True, tie=0.02)
            cu = compare(v, u, higher_is_better=True, tie=0.02)
            lines.append(f"  The seed-ensemble variant's U (`{SEED_VARIANT[0]}`: the spread across independently "
                         f"trained DDMs, not the paper's method): Spearman {_f(v, 2)}, "
                         + {1: "better than", -1: "worse than", 0: "about equal to"}[cv] + f" `{best}`"
                         + " and " + {1: "above", -1: "below", 0: "about equal to"}[cu]
                         + f" the Bayesian DDM's {_f(u, 2)}.")
    col = f"{probe} / data"
    err, rise = _get(ood, ("ddm", "actual error"), col), _get(ood, DDM_PENALTY, col)
    if _finite(err, rise):
        text = (f"- From the data to `{probe}` the DDM's median error {_change(err, past=False)} and its U "
                f"{_change(rise, past=False)}: ")
        if err <= 1 + TIE:
            text += "the error does not grow off the data here, so there is nothing for U to keep up with."
        elif compare(rise, err, higher_is_better=True) >= 0:
            text += "U rises at least as much as the error."
        else:
            text += "U does **not** keep up with the error, so a penalty δU under-charges the states a policy visits."
        lines.append(text)
        e_err = _get(ood, ("ensemble", "actual error"), col)
        best = _best(heuristics, lambda t: _get(ood, ("ensemble", t), col))
        if _finite(e_err) and best:
            lines.append(f"- The ensemble's median error {_change(e_err, past=False)}; its largest-rising heuristic, "
                         f"`{best}`, {_change(_get(ood, ('ensemble', best), col), past=False)}.")
    elif col in getattr(ood, "columns", ()):
        lines.append(f"- No median error or U of the DDM on `{probe}` relative to the data, so no rise to compare.")
    return "\n".join(lines)


def common_target_ranking(common, noise, probe: str) -> str:
    """Sec. III-B, the controlled comparison: every uncertainty ranking the *same* error.

    ``common``: ``docirl.measure.analysis.common_target_table`` (index (model, term), columns
    ``"<target> error, pooled"`` / ``"<target> error, <probe>"``); ``noise``: ``error_noise_table``.
    Says, for the DDM's and the ensemble's expected error, whether the DDM's U or the ensemble's best
    heuristic ranks it better, and how predictable each model's one-sample error is. Comparisons
    whose columns or values are missing are left out and the count says how many were made."""
    missing = _missing_rows("common-target", common)
    if missing:
        return missing
    heuristics = [t for t in ENSEMBLE_HEURISTICS if ("ensemble", t) in common.index]
    variants = [r for r in (("ddm", "U_scaled"), ("ddm", "epistemic"), SEED_VARIANT) if r in common.index]
    lines, worse, made = [], 0, 0
    for target in ("ddm", "ensemble"):
        for column in (f"{target} error, pooled", f"{target} error, {probe}"):
            if column not in common.columns:
                continue
            u = _get(common, DDM_PENALTY, column)
            best = _best(heuristics, lambda t: _get(common, ("ensemble", t), column))
            h = _get(common, ("ensemble", best), column) if best else math.nan
            if not _finite(u, h):
                continue
            made += 1
            c = compare(u, h, higher_is_better=True, tie=0.02)
            worse += c < 0
            extra = "; ".join(f"`{m}` {t} {_f(_get(common, (m, t), column), 2)}" for m, t in variants
                              if _finite(_get(common, (m, t), column)))
            lines.append(f"- The {'DDM' if target == 'ddm' else 'ensemble'}'s expected error, "
                         f"{column.split(', ')[1]}: Spearman {_f(u, 2)} for the DDM's U vs {_f(h, 2)} for `{best}` "
                         f"({ {1: 'U ranks it better', -1: 'the heuristic ranks it better', 0: 'about equal'}[c] })"
                         + (f"; variants: {extra}." if extra else "."))
    head = ("Ranking the **same** error (each model's error averaged over several samples, which removes most of "
            "the sampling noise): ")
    head += ("no comparison could be made (no measured Spearman for both the DDM's U and an ensemble heuristic)."
             if made == 0 else
             "the ensemble's heuristic ranks it better than the DDM's U in every comparison below, so the gap in the "
             "calibration table is the DDM's U missing where its model is wrong, not only a harder error to rank."
             if worse == made else
             "the DDM's U ranks it at least as well as the ensemble's best heuristic in every comparison below."
             if worse == 0 else f"the heuristic ranks it better in {worse} of {made} comparisons.")
    column = f"ddm error, {probe}"
    u = _get(common, DDM_PENALTY, column)
    named = "mopo_max_std" if ("ensemble", "mopo_max_std") in common.index else _best(
        heuristics, lambda t: _get(common, ("ensemble", t), column))
    h = _get(common, ("ensemble", named), column) if named else math.nan
    if _finite(u, h):
        c = compare(u, h, higher_is_better=True, tie=0.02)
        lines.append(f"- **What Ours faces**: Ours rolls out the DDM, so its penalty must see the DDM's error where a "
                     f"policy goes (`{probe}`): U ranks it with Spearman {_f(u, 2)}, `{named}` (ML-IRL's penalty) with "
                     f"{_f(h, 2)}: U is " + {1: "the better detector", -1: "the worse detector",
                                              0: "about as good"}[c] + " there.")
    if {"ddm error, pooled", "ensemble error, pooled"} <= set(common.columns):
        best = _best(heuristics, lambda t: _get(common, ("ensemble", t), "ensemble error, pooled"))
        u_own, u_other = (_get(common, DDM_PENALTY, f"{t} error, pooled") for t in ("ddm", "ensemble"))
        h_own, h_other = (_get(common, ("ensemble", best), f"{t} error, pooled") for t in ("ensemble", "ddm"))
        if _finite(u_own, u_other, h_own, h_other) and u_own > u_other and h_own > h_other:
            lines.append(f"- Each uncertainty ranks its own model's error best (pooled: U {_f(u_own, 2)} on the DDM's "
                         f"vs {_f(u_other, 2)} on the ensemble's; `{best}` {_f(h_own, 2)} on the ensemble's vs "
                         f"{_f(h_other, 2)} on the DDM's), so the calibration table, which scores each against its own "
                         f"model, compares the two models' errors as much as their uncertainties.")
    for kind in (noise.index if noise is not None else ()):
        pooled, on_probe = (_get(noise, kind, f"E[error] vs error, {c}") for c in ("pooled", probe))
        second = _get(noise, kind, "error vs 2nd sample, pooled")
        if not _finite(pooled):
            continue
        lines.append(f"- How predictable `{kind}`'s one-sample error is: its expected error ranks it with Spearman "
                     f"{_f(pooled, 2)} pooled" + (f" ({_f(on_probe, 2)} on `{probe}`)" if _finite(on_probe) else "")
                     + (f"; a second sample's error {_f(second, 2)}." if _finite(second) else "."))
    return "\n".join([head, *lines])


BIAS_DOMINATED = 0.5
"""Bias share of the expected error above which an error is called mostly bias."""


def error_decomposition(decomp, ranking, probe: str, ood=None) -> str:
    """Why the DDM's U can or cannot rank the DDM's error where a policy goes: how much of that error
    is bias (samples that agree on a wrong s'), what U and each of its terms rank, and how the
    ensemble's heuristic ranks the same bias.

    ``decomp``: ``docirl.measure.analysis.error_decomposition_table`` (index model, columns
    ``bias share, data`` / ``bias share, <probe>``); ``ranking``: ``spread_bias_ranking_table`` (index
    (model, term), columns ``own spread, <probe>``, ``own bias², <probe>``, ``ddm bias², <probe>``);
    ``ood`` (optional): ``ood_table``, for the aleatoric term's size against the epistemic one on the data.
    Missing rows or columns give one sentence naming them."""
    need = [f"own spread, {probe}", f"own bias², {probe}", f"ddm bias², {probe}"]
    lacking = ((["the model 'ddm' in the decomposition"] if "ddm" not in decomp.index else [])
               + ([f"the row {DDM_PENALTY}"] if DDM_PENALTY not in ranking.index else [])
               + [f"the column '{c}'" for c in need if c not in ranking.columns])
    if lacking:
        return f"- No bias-or-spread conclusion on `{probe}`: the tables lack {', '.join(lacking)}."
    share, share_data = (_get(decomp, "ddm", f"bias share, {c}") for c in (probe, "data"))
    if not _finite(share):
        return f"- No bias-or-spread conclusion on `{probe}`: the DDM's bias share there is not measured."
    spread_rank, bias_rank = (_get(ranking, DDM_PENALTY, c) for c in need[:2])
    ens_share = _get(decomp, "ensemble", f"bias share, {probe}")
    lines = [f"- **Bias or spread** (E‖ŝ - s'‖² = ‖E ŝ - s'‖² + E‖ŝ - E ŝ‖²): on `{probe}` {_pct(share)} of the DDM's "
             f"expected one-sample error is bias, the error of its samples' mean"
             + (f" (on the data {_pct(share_data)})" if _finite(share_data) else "")
             + "; the rest is the spread of its samples."
             + (f" The ensemble's: {_pct(ens_share)}." if _finite(ens_share) else "")]
    lines.append(f"- The DDM's U ranks the spread of its samples on `{probe}` with Spearman {_f(spread_rank, 2)} and "
                 f"their bias with {_f(bias_rank, 2)}.")
    terms = {t: _get(ranking, ("ddm", t), need[1]) for t in ("aleatoric", "epistemic") if ("ddm", t) in ranking.index}
    terms = {t: v for t, v in terms.items() if _finite(v)}
    size = ""
    if ood is not None:
        alea, epi = _get(ood, ("ddm", "aleatoric"), "data"), _get(ood, ("ddm", "epistemic"), "data")
        if _finite(alea, epi) and alea > 0 and epi > 0:
            ratio = alea / epi
            if abs(ratio - 1) < TIE:
                size = "the aleatoric and the epistemic term in about equal parts on the data (medians)"
            else:
                larger, smaller = ("aleatoric", "epistemic") if ratio > 1 else ("epistemic", "aleatoric")
                size = f"mostly the {larger} term ({_times(max(ratio, 1 / ratio), 2)} the {smaller} one on the data, medians)"
    if len(terms) == 2:
        lines.append(f"- Per term, Spearman with that bias: aleatoric {_f(terms['aleatoric'], 2)}, epistemic (Eq. 7) "
                     f"{_f(terms['epistemic'], 2)}" + (f"; U is {size}." if size else "."))
    heuristics = [t for t in ENSEMBLE_HEURISTICS if ("ensemble", t) in ranking.index]
    best = _best(heuristics, lambda t: _get(ranking, ("ensemble", t), need[2]))
    h = _get(ranking, ("ensemble", best), need[2]) if best else math.nan
    if best:
        lines.append(f"- The ensemble's `{best}` ranks the DDM's bias there with Spearman {_f(h, 2)}.")
    if share < BIAS_DOMINATED:
        lines.append("- Most of the DDM's error there is the spread of its samples, which U is built to see: the bias "
                     "does not explain how well or badly U ranks it.")
    elif not _finite(bias_rank):
        lines.append("- Most of the DDM's error there is bias, but how well U ranks that bias is not measured.")
    elif best and compare(h, bias_rank, higher_is_better=True, tie=0.02) > 0:
        weights = (f"; its epistemic term, the part that comes from the uncertainty of the weights, ranks it with "
                   f"{_f(terms['epistemic'], 2)}" if "epistemic" in terms else "")
        lines.append(f"- **Measured cause**: where a policy goes the DDM is wrong mostly by a bias its samples agree on "
                     f"({_pct(share)} of the error). U{', ' + size + ',' if size else ''} measures how much the samples scatter and ranks that "
                     f"bias with {_f(bias_rank, 2)}{weights}; the ensemble's heuristic, which compares independently "
                     f"trained networks, ranks the same bias with {_f(h, 2)}. A spread of one network's samples cannot "
                     f"see a bias they share unless the weights' posterior is wide enough to disagree there.")
    elif best:
        lines.append("- Most of the DDM's error there is bias, and U ranks it at least as well as the ensemble's "
                     "heuristic ranks it.")
    else:
        lines.append("- Most of the DDM's error there is bias; no ensemble heuristic was measured to compare U with.")
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# Notebook 04: TSR
# ----------------------------------------------------------------------------------------------

def tsr_orientation(tsr_summary, sampler: str) -> str:
    """Eq. 8-9 in sentences: on which probes Var[s'] is larger than on the data, hence which of
    them the ``stability`` orientation penalises more (and ``literal`` less). ``tsr_summary``:
    ``docirl.measure.analysis.tsr_table`` (index (sampler, probe)); ``sampler``: one of its labels.
    A sampler or a data probe that is missing gives one sentence saying so."""
    try:
        rows = tsr_summary.loc[sampler]
    except KeyError:
        return f"- No TSR conclusion: the table has no sampler {sampler!r}."
    if "data" not in rows.index:
        return f"- No TSR conclusion: sampler {sampler!r} has no 'data' probe (probes: {', '.join(map(str, rows.index))})."
    on_data = _get(rows, "data", "median Var[s']")
    lines = []
    for probe in rows.index:
        if probe == "data":
            continue
        ratio = _get(rows, probe, "stability / on data")
        var = _get(rows, probe, "median Var[s']")
        head = f"- `{probe}`: median Var[s'] {_f(var)} (data {_f(on_data)}); "
        if not _finite(ratio):
            lines.append(head + "the stability penalty's ratio to its on-data value is not measured.")
            continue
        if ratio > 1 + TIE:
            lines.append(head + f"the stability penalty is {_times(ratio)} its on-data value, so `stability` charges these "
                         f"transitions more and `literal` charges them less (a bonus for leaving the data).")
        elif ratio < 1 - TIE:
            lines.append(head + f"the stability penalty falls to {_times(ratio)} its on-data value, so `stability` charges "
                         f"these transitions **less** than the data (and `literal` more): Var[s'] does not flag this shift.")
        else:
            lines.append(head + f"the stability penalty is about its on-data value ({_times(ratio)}), so `stability` does "
                         f"**not** charge them more than the data: Var[s'] does not flag this shift.")
    if "Spearman(Var, error)" in rows:
        rank = rows["Spearman(Var, error)"].astype(float)
        rank = rank[np.isfinite(rank)]
        if len(rank):
            lo, hi = _f(float(rank.min()), 2), _f(float(rank.max()), 2)
            lines.append(f"- Spearman(Var[s'], one-step error) "
                         + (f"is {lo} on {'every probe' if len(rank) > 1 else 'the one probe measured'}" if lo == hi else
                            f"ranges from {lo} to {hi} over the probes")
                         + f" (sampler: {sampler}).")
    return "\n".join(lines)


def sampler_spread(tsr_summary, variance_sampler: str, rollout_sampler: str) -> str:
    """How much of the spread of s' the rollout sampler keeps, on the data probe."""
    v = _get(tsr_summary, (variance_sampler, "data"), "median Var[s']")
    r = _get(tsr_summary, (rollout_sampler, "data"), "median Var[s']")
    if not _finite(v, r):
        missing = [s for s, x in ((variance_sampler, v), (rollout_sampler, r)) if not _finite(x)]
        return f"No median Var[s'] on the data for {' and '.join(missing)}, so the two samplers' spreads are not compared."
    text = f"On the data the rollout sampler's median Var[s'] is {_f(r)} against {_f(v)} for the variance sampler"
    if v > 0:
        text += f" ({_times(r / v, 2)})"
    c = compare(r, v, higher_is_better=True)
    return text + ": " + {-1: "the few-step sampler shrinks the spread, which is why TSR uses the variance sampler.",
                          0: "the few-step sampler keeps the spread here.",
                          1: "the few-step sampler spreads its samples more than the variance sampler here."}[c]


# ----------------------------------------------------------------------------------------------
# Notebooks 05-06: Table II, Table III
# ----------------------------------------------------------------------------------------------

def _means(per_seed) -> dict:
    """(dataset, label) -> (mean, sample std or NaN, n) over the finite per-seed values."""
    out = {}
    if per_seed is None or len(per_seed) == 0:
        return out
    for (ds, m), g in per_seed.groupby(["dataset", "method"], sort=False):
        v = g["value"].to_numpy(float)
        v = v[np.isfinite(v)]
        out[ds, m] = (float(v.mean()) if len(v) else math.nan, float(v.std(ddof=1)) if len(v) > 1 else math.nan, len(v))
    return out


def difference_spread(std_a: Optional[float], std_b: Optional[float]) -> float:
    """The seeds' spread a difference of two seed means is compared with: sqrt(std_a² + std_b²)
    (the std of the difference of two independent per-seed values) over the stds that are measured
    (None or NaN: one seed); NaN when neither is. Shared by the notebooks' closing cells and the
    claims page (``docirl.claims``), so that both call the same difference "within the spread"."""
    stds = [float(x) for x in (std_a, std_b) if x is not None and np.isfinite(x)]
    return math.hypot(*stds) if stds else math.nan


ONE_SEED = "one seed: no spread measured"


def _difference(a: tuple, b: tuple, note: bool = True) -> str:
    """'+123 (larger than the seeds' spread)' for two (mean, std, n) (``difference_spread``); with
    ``note=False`` the bare difference."""
    d = a[0] - b[0]
    if not note:
        return _signed(d)
    spread = difference_spread(a[1], b[1])
    if not np.isfinite(spread):
        text = ONE_SEED
    elif abs(d) > spread:
        text = "larger than the seeds' spread"
    else:
        text = "within the seeds' spread"
    return f"{_signed(d)} ({text})"


def _agreement(here: int, paper: int) -> str:
    """How the sign of a difference here (``compare``: +1, -1, 0 for about equal) agrees with the paper's."""
    if here == paper:
        return "about equal in both" if here == 0 else "same sign"
    return "about equal here" if here == 0 else "about equal in the paper" if paper == 0 else "different sign"


def _all_one_seed(means: Mapping) -> bool:
    return bool(means) and all(n <= 1 for _, _, n in means.values())


def irl_comparison(per_seed, target: str, baselines: Mapping[str, str],
                   paper: Optional[Mapping[str, Mapping[str, float]]] = None,
                   references: Optional[Mapping[str, Mapping[str, float]]] = None) -> str:
    """Table II in sentences. ``per_seed``: long frame (dataset, method, seed, value) of final raw
    returns (``docirl.experiments.report.per_seed_values``) with table labels as ``method``; ``target``:
    the label of Ours; ``baselines``: label -> the paper's method key (``mlirl`` / ``clare``), or ""
    for a docirl-only control; ``paper[dataset][key]`` the paper's mean (keys ``ours`` and the
    baselines'); ``references[dataset]``: ``random policy`` / ``expert`` returns. With one seed per
    method no difference is compared with a spread, and the head says so once."""
    means = _means(per_seed)
    if not means:
        return "No finished runs, so no comparison."
    one_seed = _all_one_seed(means)
    datasets = list(dict.fromkeys(per_seed["dataset"]))
    lines, beaten, ahead_here, paper_beaten, agree, compared = [], 0, 0, 0, 0, 0
    for ds in datasets:
        ours = means.get((ds, target))
        if ours is None or not np.isfinite(ours[0]):
            lines.append(f"- **{ds}**: {target} has no finished run.")
            continue
        ranked = sorted((m for m in [target, *baselines] if np.isfinite(means.get((ds, m), (math.nan,))[0])),
                        key=lambda m: -means[ds, m][0])
        top = means[ds, ranked[0]][0]
        tied = [m for m in ranked if compare(means[ds, m][0], top, higher_is_better=True) == 0]
        parts = [f"- **{ds}**: best is {tied[0]} ({_f(top)})" if len(tied) == 1 else
                 f"- **{ds}**: {' and '.join(tied)} tie for best (within {_pct(TIE)}; {_f(top)})"]
        for label, key in baselines.items():
            other = means.get((ds, label))
            if other is None or not np.isfinite(other[0]):
                parts.append(f"{label} has no finished run")
                continue
            c = compare(ours[0], other[0], higher_is_better=True)
            sentence = f"{target} − {label}: {'about equal, ' if c == 0 else ''}{_difference(ours, other, note=not one_seed)}"
            pv = (paper or {}).get(ds) or {}
            if key and _finite(pv.get(key), pv.get("ours")):
                pc = compare(pv["ours"], pv[key], higher_is_better=True)
                compared += 1
                agree += pc == c
                paper_beaten += pc > 0
                beaten += c > 0
                sentence += f" (paper {_signed(pv['ours'] - pv[key])}: {_agreement(c, pc)})"
            ahead_here += (c > 0) and bool(key)
            parts.append(sentence)
        ref = (references or {}).get(ds) or {}
        lo, hi = ref.get("random policy"), ref.get("expert")
        if _finite(lo, hi) and hi > lo:
            way = (ours[0] - lo) / (hi - lo)
            if way < 0:
                parts.append(f"{target} is below a random policy's return ({_f(ours[0])} vs {_f(lo)}; expert {_f(hi)})")
            elif way > 1:
                parts.append(f"{target} is above the expert's return ({_f(ours[0])} vs {_f(hi)})")
            else:
                share = _pct(way, 0.0 if way < 0.5 else 1.0)  # never '0%' or '100%' unless exactly
                parts.append(f"{target} reaches {share} of the way from a random policy ({_f(lo)}) to the expert "
                             f"({_f(hi)})")
        lines.append("; ".join(parts) + ".")
    head = f"Computed from the per-seed final returns above (mean over seeds; within {_pct(TIE)} counts as a tie)."
    if one_seed:
        head += " One seed per method: no spread measured, so no difference is compared with the seeds' spread."
    if compared:
        head += (f" Against the paper's baselines, {target} is ahead in {beaten} of {compared} comparison(s) here and in "
                 f"{paper_beaten} of {compared} in the paper; the sign of the difference matches the paper's in "
                 f"{agree} of {compared}.")
    elif ahead_here:
        head += f" {target} is ahead of a paper baseline in {ahead_here} comparison(s); the paper has no number to compare with."
    return "\n".join([head, *lines])


ABLATION_STEPS = (
    ("Off. ML-IRL original", "Off. ML-IRL+BC (control)", "the BC term alone (docirl's control)", None),
    ("Off. ML-IRL+BC (control)", "Off. ML-IRL+DDM (+BC)", "the DDM instead of the ensemble (both with BC)", None),
    ("Off. ML-IRL original", "Off. ML-IRL+DDM (+BC)", "the DDM (and BC), the paper's ML-IRL → ML-IRL+DDM",
     ("Off. ML-IRL original", "Off. ML-IRL+DDM")),
    ("Off. ML-IRL+DDM (+BC)", "Ours (TSR stability, +BC)", "U and TSR (stability) on top of ML-IRL+DDM",
     ("Off. ML-IRL+DDM", "Ours")),
    ("CLARE original", "CLARE+DDM", "the DDM in CLARE", ("CLARE original", "CLARE+DDM")),
    ("CLARE+DDM", "CLARE+DDM+TSR (stability)", "TSR (stability) in CLARE+DDM", ("CLARE+DDM", "CLARE+DDM+TSR")),
    ("Ours (TSR literal, +BC)", "Ours (TSR stability, +BC)", "TSR's orientation in Ours: literal → stability", None),
    ("CLARE+DDM+TSR (literal)", "CLARE+DDM+TSR (stability)", "TSR's orientation in CLARE: literal → stability", None),
)
"""Table III read as steps: (from row, to row, what changes, the paper's (from, to) rows or None)."""


def ablation_steps(per_seed, paper: Optional[Mapping[str, Mapping[str, float]]] = None,
                   steps=ABLATION_STEPS) -> str:
    """Table III in sentences: what each step of ``steps`` changes in the mean final return, per
    dataset, beside the paper's change. ``per_seed``: long frame (dataset, method, seed, value)
    with Table III row labels as ``method``; ``paper[row][task]``: the paper's mean per row label.
    Steps without both rows measured are named at the end."""
    means = _means(per_seed)
    if not means:
        return "No finished runs, so no ablation step to read."
    one_seed = _all_one_seed(means)
    datasets = list(dict.fromkeys(per_seed["dataset"]))
    lines, unmeasured, helped, total, paper_rose, paper_total = [], [], 0, 0, 0, 0
    for a, b, what, paper_rows in steps:
        parts = []
        for ds in datasets:
            x, y = means.get((ds, a)), means.get((ds, b))
            if x is None or y is None or not (np.isfinite(x[0]) and np.isfinite(y[0])):
                continue
            total += 1
            c = compare(y[0], x[0], higher_is_better=True)
            helped += c > 0
            text = f"{ds} {_f(x[0])} → {_f(y[0])}, {'about equal, ' if c == 0 else ''}{_difference(y, x, note=not one_seed)}"
            pv = paper or {}
            if paper_rows and all(r in pv and _finite(pv[r].get(_task(ds))) for r in paper_rows):
                p0, p1 = pv[paper_rows[0]][_task(ds)], pv[paper_rows[1]][_task(ds)]
                paper_total += 1
                paper_rose += compare(p1, p0, higher_is_better=True) > 0
                text += f"; paper {_signed(p1 - p0)}"
            parts.append(text)
        if parts:
            lines.append(f"- {what}: " + "; ".join(parts) + ".")
        else:
            unmeasured.append(what)
    head = "Each line is one change between two rows of the table above (mean final return over seeds)."
    if one_seed:
        head += " One seed per row: no spread measured, so no change is compared with the seeds' spread."
    head += (f" A step raised the return (by more than {_pct(TIE)}) in {helped} of {total} (step, dataset) pair(s)"
             if total else " No step has both of its rows measured")
    head += (f"; in the paper, {paper_rose} of the {paper_total} matching pair(s) rise." if paper_total else ".")
    if unmeasured:
        lines.append(f"- Not measured (a row without a finished run): {'; '.join(unmeasured)}.")
    return "\n".join([head, *lines])


def _at(curve: tuple, iteration: int) -> float:
    """Mean over seeds of ``curve = (iterations [T], values [S, T])`` at ``iteration`` (NaN if absent)."""
    it, values = curve
    values = np.atleast_2d(np.asarray(values, float))
    hits = np.flatnonzero(np.asarray(it) == iteration)
    if values.size == 0 or len(hits) == 0 or hits[0] >= values.shape[1]:
        return math.nan
    return float(_seed_mean(values[:, hits[0]:hits[0] + 1])[0])


COLLAPSE_FRACTION = 0.8
"""A run "collapses" when it ends below this fraction of its own peak evaluation (median over seeds)."""


def _peaks_and_ends(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per seed with a finite evaluation: its own peak and its last finite evaluation."""
    values = np.atleast_2d(np.asarray(values, float))
    peaks, ends = [], []
    for row in values:
        row = row[np.isfinite(row)]
        if row.size:
            peaks.append(row.max())
            ends.append(row[-1])
    return np.asarray(peaks), np.asarray(ends)


def kept_fraction(values: np.ndarray) -> float:
    """Median over seeds of (final evaluation / the seed's own peak evaluation); ``values [S, T]``.
    Seeds whose peak is not positive are left out (a fraction of a negative peak means nothing);
    NaN when none is left."""
    peak, end = _peaks_and_ends(values)
    keep = peak > 0
    return float(np.median(end[keep] / peak[keep])) if keep.any() else math.nan


def _gap_growth(g0: float, g1: float) -> str:
    """What a growing model − env gap of the learned return (``g0`` → ``g1``, g1 > g0) means: above
    zero the model promises learned reward the environment does not pay; below it only the model's
    under-estimate shrank."""
    if g1 > 0:
        return (f"the learned return the model promises rose above the real one ({_f(g0)} → {_f(g1)})" if g0 <= 0
                else f"the model's excess over the real learned return grew ({_f(g0)} → {_f(g1)})")
    return f"the model's under-estimate of the real learned return shrank ({_f(g0)} → {_f(g1)})"


def _growth(start: float, end: float) -> float:
    """``end / start`` of a diagnostic that must be positive at both ends (an error or U ratio), else NaN."""
    return end / start if all(np.isfinite(v) and v > 0 for v in (start, end)) else math.nan


def _kept_sentence(values: np.ndarray, mean_ends_at_peak: bool) -> tuple[str, Optional[bool]]:
    """The 80%-of-peak test on one method's runs as a sentence, and whether it is a collapse (None
    when the test does not apply: no seed with a positive peak)."""
    peak, end = _peaks_and_ends(values)
    if peak.size == 0:
        return " No finite evaluation per seed, so no collapse test.", None
    keep = peak > 0
    test = f"the {_pct(COLLAPSE_FRACTION)} test"
    if not keep.any():
        d = float(np.median(end - peak))
        who = "its one seed" if peak.size == 1 else "the median seed"
        where = "ends at its own peak" if d == 0 else f"ends {_f(abs(d))} below its own peak"
        return (f" Its peak return is not positive{'' if peak.size == 1 else ' on any seed'}, so {test} (a fraction of "
                f"the peak) does not apply; {who} {where}."), None
    kept = float(np.median(end[keep] / peak[keep]))
    n, used = peak.size, int(keep.sum())
    over = "" if used == n else f" (over the {used} of {n} seeds with a positive peak)"
    level = f"within {_pct(TIE)} of"
    if used == 1:
        subject = "Its one seed" if n == 1 else "Its one seed with a positive peak"
        at = ("ends at its peak" if kept >= 1 else f"ends {level} its peak" if kept > 1 - TIE else
              f"ends at {_pct(kept, COLLAPSE_FRACTION)} of its peak")
        sentence = f" {subject} {at}"
    elif kept >= 1:
        sentence = f" The median seed ends at its own peak{over}"
    elif kept > 1 - TIE:
        sentence = f" The median seed ends {level} its own peak{over}"
    else:
        sentence = f" Per seed, the last evaluation is a median {_pct(kept, COLLAPSE_FRACTION)} of the seed's own peak{over}"
        if mean_ends_at_peak:
            sentence += " (the seeds peak at different iterations)"
    collapse = kept < COLLAPSE_FRACTION
    sentence += f": a **collapse** by {test}." if collapse else f": no collapse by {test}."
    return sentence, collapse


def _collapse_cause(grew_e: float, grew_u: float, gap: tuple) -> str:
    """For a collapse, the cause the diagnostics measure between the seed-mean peak and the end:
    ``grew_e`` and ``grew_u`` are the end / peak factors of the error ratio and of U's (``_growth``;
    NaN without diagnostics), ``gap`` the model − env gap at the seed-mean peak and at the end."""
    g0, g1 = gap
    if not (np.isfinite(grew_e) and np.isfinite(grew_u)):
        return " No model-error diagnostics for this method, so no measured cause."
    gap_grew = np.isfinite(g0) and np.isfinite(g1) and g1 > g0
    if grew_e > 1 + TIE and grew_u < grew_e:
        return (f" **Measured cause**: from the peak to the end the policy went where the model is more wrong "
                f"(its error there, relative to the data, grew {_times(grew_e)}) while the penalty's U "
                f"{_change(grew_u)}, so the penalty did not charge the states the policy moved to"
                + (f", and {_gap_growth(g0, g1)}." if gap_grew else "."))
    if gap_grew and g1 > 0:
        return (f" The model's error on the policy's states did not outgrow U (error {_times(grew_e)}, U "
                f"{_times(grew_u)}), but {_gap_growth(g0, g1)}: the model over-promises where the policy goes "
                f"without a larger one-step error.")
    return (f" The diagnostics do not show the model being exploited (error {_times(grew_e)}, U {_times(grew_u)}, "
            f"model − env gap {'growing only towards 0' if gap_grew else 'not growing'}): the decline is not "
            f"explained by model error as measured here; the learned reward itself is the remaining suspect.")


def collapse_diagnostics(returns: Mapping, diagnostics: Mapping, datasets: Iterable[str],
                         methods: Iterable[str]) -> str:
    """Notebook 05's "where the policy goes" in sentences, per (dataset, method): the seed-mean
    evaluation return at its peak and at the end (one value when the end is the peak), and between
    those two iterations how the model's error on the policy's own states (relative to the data),
    the method's U there (relative to the data), Spearman(U, error) on those states and the model −
    env learned-return gap moved; then the per-seed 80%-of-peak test and, for a collapse, its cause.

    ``returns[(dataset, method)]`` and ``diagnostics[(dataset, method, column)]`` are
    ``(iterations [T], values [S, T])`` (``docirl.experiments.report.learning_curve``), the columns
    those of ``docirl.measure.diagnostics``. A U whose ratio grows less than the error's between the peak
    and the end cannot be what keeps the policy where the model is right (paper Sec. III-B)."""
    datasets, methods = list(datasets), list(methods)
    lines = []
    for ds in datasets:
        for m in methods:
            it, values = returns.get((ds, m), _MISSING)
            values = np.atleast_2d(np.asarray(values, float))
            if values.size == 0:
                continue
            name = f"- **{_task(ds)}, {m}** ({_seeds(values.shape[0])}): "
            finite = np.isfinite(values).any(axis=0)
            if not finite.any():
                lines.append(name + "no finite evaluation return.")
                continue
            mean = _seed_mean(values)
            it = np.asarray(it)
            last = int(np.flatnonzero(finite)[-1])
            p = int(np.nanargmax(mean))
            peak, end = float(mean[p]), float(mean[last])
            peak_i, end_i = int(it[p]), int(it[last])
            at_peak = p == last
            if at_peak:
                text = name + f"return {_f(end)} at the end (iteration {end_i}), which is the seed mean's peak."
            elif _f(peak) == _f(end):
                text = name + f"return {_f(end)} at the end (iteration {end_i}), level with its peak (iteration {peak_i})."
            else:
                text = name + (f"return {_f(peak)} at its peak (iteration {peak_i}), {_f(end)} at the end (iteration "
                               f"{end_i}): {_signed(end - peak)} from the peak.")
            col = {c: diagnostics.get((ds, m, c), _MISSING)
                   for c in ("diag_model_error_ratio", "diag_u_ratio", "diag_u_error_spearman_policy", "diag_return_gap")}
            e0, e1 = _at(col["diag_model_error_ratio"], peak_i), _at(col["diag_model_error_ratio"], end_i)
            u0, u1 = _at(col["diag_u_ratio"], peak_i), _at(col["diag_u_ratio"], end_i)
            r0, r1 = _at(col["diag_u_error_spearman_policy"], peak_i), _at(col["diag_u_error_spearman_policy"], end_i)
            g0, g1 = _at(col["diag_return_gap"], peak_i), _at(col["diag_return_gap"], end_i)

            def moved(a, b, digits=3):
                return f"{_f(b, digits)} at the end" if at_peak else f"{_f(a, digits)} → {_f(b, digits)}"

            grew_e, grew_u = _growth(e0, e1), _growth(u0, u1)
            if np.isfinite(e0) and np.isfinite(e1):
                text += f" Model error on the policy's states / on data: {moved(e0, e1)}."
            if np.isfinite(u0) and np.isfinite(u1):
                text += f" U there / on data: {moved(u0, u1)}."
                if not at_peak and np.isfinite(grew_e) and np.isfinite(grew_u):
                    text += (f" From the peak to the end the error ratio {_change(grew_e)} and U's {_change(grew_u)}: "
                             + ("U kept up with the error." if grew_u >= grew_e or grew_e <= 1 + TIE else
                                "U did **not** keep up with the error."))
            if np.isfinite(r0) and np.isfinite(r1):
                text += f" Spearman(U, error) on the policy's states: {moved(r0, r1, 2)}."
            if np.isfinite(g0) and np.isfinite(g1):
                text += f" Learned return, model − env: {moved(g0, g1)}."
            sentence, collapse = _kept_sentence(values, at_peak)
            text += sentence
            if collapse:
                text += (" The seed mean peaks at the last iteration, so there is no peak-to-end change in the "
                         "diagnostics to name a cause from." if at_peak else _collapse_cause(grew_e, grew_u, (g0, g1)))
            lines.append(text)
    if lines:
        return "\n".join(lines)
    return (f"No finished evaluation runs for {', '.join(map(str, methods)) or 'any method'} on "
            f"{', '.join(map(str, datasets)) or 'any dataset'}.")
