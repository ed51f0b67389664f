"""The closing "what we see" cells of notebooks 02-06, written from the computed tables.

Each builder takes the numbers a notebook has just computed and returns Markdown sentences, so a
conclusion stays true when the numbers change: which model or method comes out ahead, by how much,
and whether that is the paper's ordering. They compare means; with few seeds a difference smaller
than the seeds' spread is called so. Nothing here reads files or trains anything.
"""

from __future__ import annotations

import math
import re
from typing import Iterable, Mapping, Optional

import numpy as np

TIE = 0.01
"""Relative difference below which two numbers are called "about equal"."""

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def leading_number(cell) -> float:
    """The first number of a table cell: ``"0.136±0.007"`` -> 0.136, ``"812.5 (1 seed)"`` -> 812.5,
    a number -> itself, ``"not run"`` / None / NaN -> NaN."""
    if cell is None:
        return math.nan
    if isinstance(cell, (int, float, np.floating, np.integer)):
        return float(cell)
    match = _NUMBER.search(str(cell))
    return float(match.group()) if match else math.nan


def _f(v: float, digits: int = 3) -> str:
    if v is None or not np.isfinite(v):
        return "n/a"
    a = abs(v)
    if a >= 1000:
        return f"{v:,.0f}"
    if a >= 100:
        return f"{v:.0f}"
    return f"{v:.{digits}g}"


def _signed(d: float) -> str:
    """A difference with its sign: '+1,234', '+12.3', '-0.042'."""
    a = abs(d)
    return f"{d:+,.0f}" if a >= 100 else f"{d:+.1f}" if a >= 1 else f"{d:+.2g}"


def _span(values, fmt) -> str:
    """'a–b' of the smallest and largest of ``values``, or one value when they are equal."""
    lo, hi = fmt(float(np.min(values))), fmt(float(np.max(values)))
    return lo if lo == hi else f"{lo}–{hi}"


def _relative(a: float, b: float) -> float:
    """(a - b) / |b| (NaN when b is 0 or either is not finite)."""
    if not (np.isfinite(a) and np.isfinite(b)) or b == 0:
        return math.nan
    return (a - b) / abs(b)


def compare(a: float, b: float, higher_is_better: bool, tie: float = TIE) -> int:
    """+1 if ``a`` is better than ``b``, -1 if worse, 0 if within ``tie`` (relative) or undefined."""
    r = _relative(a, b)
    if not np.isfinite(r) or abs(r) < tie:
        return 0
    return 1 if (r > 0) == higher_is_better else -1


def _task(dataset: str) -> str:
    return dataset.split("-")[0]


# ----------------------------------------------------------------------------------------------
# Notebook 02: Table I, Fig. 2, Fig. 3
# ----------------------------------------------------------------------------------------------

def dynamics_accuracy(table, paper_rmsd: Optional[Mapping[str, Mapping[str, float]]] = None,
                      budget: str = "", source: str = "") -> str:
    """Table I in sentences. ``table``: DataFrame indexed by (dataset, kind) with kinds ``ddm`` and
    ``ensemble`` and numeric columns ``rmsd`` and ``pearson_delta`` (means over seeds);
    ``paper_rmsd``: task -> {"ddm": RMSD, "ensemble": RMSD} of the paper's Table I (D4RL)."""
    lines, wins, agree, compared = [], 0, 0, 0
    datasets = list(dict.fromkeys(table.index.get_level_values(0)))
    for ds in datasets:
        d, e = table.loc[(ds, "ddm")], table.loc[(ds, "ensemble")]
        c = compare(d["rmsd"], e["rmsd"], higher_is_better=False)
        wins += c > 0
        who = {1: "the DDM is more accurate", -1: "the ensemble is more accurate", 0: "the two are about equal"}[c]
        gap = "" if c == 0 else f" ({abs(_relative(d['rmsd'], e['rmsd'])):.0%} RMSD difference)"
        text = (f"- **{ds}**: RMSD {_f(d['rmsd'])} (DDM) vs {_f(e['rmsd'])} (ensemble): {who}{gap}; "
                f"Pearson on Δs {_f(d['pearson_delta'])} vs {_f(e['pearson_delta'])}.")
        paper = (paper_rmsd or {}).get(_task(ds))
        if paper:
            pc = compare(paper["ddm"], paper["ensemble"], higher_is_better=False)
            compared += 1
            agree += pc == c
            paper_who = {1: "the DDM", -1: "the ensemble", 0: "neither"}[pc]
            text += (f" The paper (D4RL) has {paper_who} ahead ({_f(paper['ddm'])} vs {_f(paper['ensemble'])}): "
                     f"{'same ordering' if pc == c else 'a different ordering'}.")
        lines.append(text)
    head = f"The DDM has the lower held-out RMSD on {wins} of {len(datasets)} dataset(s)"
    if compared:
        head += f"; the paper's ordering is reproduced on {agree} of {compared}"
    head += f" ({budget} budget, {source})." if budget or source else "."
    return "\n".join([head, *lines])


def model_size(counts) -> str:
    """Fig. 2 in sentences. ``counts``: DataFrame indexed by dataset with ``ddm``, ``ensemble`` and
    optionally ``ddm_means`` (``docirl.experiments.report_inputs.parameter_counts``)."""
    ratio = counts["ensemble"] / counts["ddm"]
    smaller = bool((ratio > 1).all())
    times = lambda v: f"{v:.2f}×"  # noqa: E731
    text = (f"The ensemble has {_span(ratio, times)} the parameters of the DDM as stored "
            f"(the DDM: {_span(counts['ddm'], _f)}; the ensemble: {_span(counts['ensemble'], _f)})")
    if "ddm_means" in counts:
        text += f", {_span(counts['ensemble'] / counts['ddm_means'], times)} counting only the DDM's weight means"
    if smaller:
        text += ". The DDM is the smaller model on every dataset, as the paper's Fig. 2 says."
    else:
        larger = [str(ds) for ds in counts.index[ratio <= 1]]
        text += f". **Not the paper's Fig. 2**: the DDM is at least as large as the ensemble on {', '.join(larger)}."
    return text


def convergence(histories: Mapping, datasets: Iterable[str], fraction: float = 0.95) -> str:
    """Fig. 3 in sentences. ``histories[(dataset, kind)] = (steps [T], values [S, T], seeds)``
    (``docirl.experiments.report_inputs.fit_histories``): the final held-out Pearson of each model (mean over
    seeds) and the first step at which the mean reaches ``fraction`` of it."""
    lines = []
    for ds in datasets:
        final, reach = {}, {}
        for kind in ("ddm", "ensemble"):
            if (ds, kind) not in histories:
                continue
            steps, values, _ = histories[ds, kind]
            if np.size(values) == 0:
                continue
            mean = np.asarray(values, float).mean(0)
            final[kind] = float(mean[-1])
            reach[kind] = float(steps[int(np.argmax(mean >= fraction * mean[-1]))]) if mean[-1] > 0 else math.nan
        if len(final) < 2:
            lines.append(f"- **{ds}**: not both models have a fit history.")
            continue
        c = compare(final["ddm"], final["ensemble"], higher_is_better=True)
        ahead = {1: "the DDM ends higher", -1: "the ensemble ends higher", 0: "both end about equal"}[c]
        faster = ("the DDM" if reach["ddm"] < reach["ensemble"] else
                  "the ensemble" if reach["ensemble"] < reach["ddm"] else "neither")
        lines.append(f"- **{ds}**: final Pearson (Δs) {_f(final['ddm'])} (DDM) vs {_f(final['ensemble'])} "
                     f"(ensemble): {ahead}; {fraction:.0%} of its final value after {_f(reach['ddm'])} vs "
                     f"{_f(reach['ensemble'])} steps ({faster} gets there first).")
    return "\n".join(["Fig. 3 (the paper: the DDM converges faster on Hopper and HalfCheetah and higher on "
                      "Walker2d and Ant):", *lines])


# ----------------------------------------------------------------------------------------------
# Notebook 03: uncertainty
# ----------------------------------------------------------------------------------------------

DDM_PENALTY = ("ddm", "U")
SEED_VARIANT = ("ddm-seeds", "U")
"""The seed-ensemble variant's U (``docirl.dynamics.ddm_seeds``), reported beside the paper's when measured."""
ENSEMBLE_HEURISTICS = ("mopo_max_std", "ensemble_var", "ensemble_std")


def uncertainty_ranking(calibration, ood, probe: str, dataset: str = "") -> str:
    """Sec. III-B in sentences: does the DDM's U rank the model's error at least as well as the
    ensemble's heuristics, and does it rise off the data as much as the error does?

    ``calibration``: Spearman(term, error) indexed by (model, term) with a column per probe and
    ``pooled`` (``docirl.dynamics.analysis.calibration_table``); ``ood``: medians with ``<probe> /
    data`` columns and ``actual error`` rows (``ood_table``)."""
    heuristics = [t for t in ENSEMBLE_HEURISTICS if ("ensemble", t) in calibration.index]
    if DDM_PENALTY not in calibration.index or not heuristics:
        raise KeyError(f"uncertainty_ranking: calibration needs the row {DDM_PENALTY} and one of "
                       f"{[('ensemble', t) for t in ENSEMBLE_HEURISTICS]}; got {list(calibration.index)}")
    where = f" on {dataset}" if dataset else ""
    lines = []
    for column, name in (("pooled", "pooled over all probes"), (probe, f"on `{probe}`")):
        if column not in calibration.columns:
            continue
        u = float(calibration.loc[DDM_PENALTY, column])
        best = max(heuristics, key=lambda t: calibration.loc[("ensemble", t), column])
        h = float(calibration.loc[("ensemble", best), column])
        c = compare(u, h, higher_is_better=True, tie=0.02)
        verdict = {1: "the DDM's U ranks its model's error **better** than the ensemble's heuristics rank theirs",
                   -1: "the ensemble's heuristics rank their model's error **better** than the DDM's U ranks its",
                   0: "the DDM's U and the ensemble's best heuristic rank their errors about equally well"}[c]
        lines.append(f"- {name.capitalize()}{where}: {verdict} (Spearman {_f(u, 2)} for U vs {_f(h, 2)} for `{best}`).")
        if SEED_VARIANT in calibration.index:
            v = float(calibration.loc[SEED_VARIANT, column])
            cv = compare(v, h, higher_is_better=True, tie=0.02)
            lines.append(f"  The seed-ensemble variant's U (`{SEED_VARIANT[0]}`: the spread across independently "
                         f"trained DDMs, not the paper's method): Spearman {_f(v, 2)}, "
                         + {1: "better than", -1: "worse than", 0: "about equal to"}[cv] + f" `{best}`"
                         + f" and {'above' if v > u else 'not above'} the Bayesian DDM's {_f(u, 2)}.")
    col = f"{probe} / data"
    if col in ood.columns and ("ddm", "actual error") in ood.index and DDM_PENALTY in ood.index:
        err, rise = float(ood.loc[("ddm", "actual error"), col]), float(ood.loc[DDM_PENALTY, col])
        keeps = rise >= err
        lines.append(f"- From the data to `{probe}` the DDM's median error changes by a factor {_f(err, 3)} and its U by "
                     f"{_f(rise, 3)}: "
                     + ("U grows at least as much as the error." if keeps else
                        "U does **not** keep up with the error, so a penalty δU under-charges the states a policy visits."))
        if ("ensemble", "actual error") in ood.index:
            best = max(heuristics, key=lambda t: ood.loc[("ensemble", t), col])
            lines.append(f"- The ensemble's error changes by a factor {_f(float(ood.loc[('ensemble', 'actual error'), col]), 3)}, "
                         f"its largest-rising heuristic `{best}` by {_f(float(ood.loc[('ensemble', best), col]), 3)}.")
    return "\n".join(lines)


def common_target_ranking(common, noise, probe: str) -> str:
    """Sec. III-B, the controlled comparison: every uncertainty ranking the *same* error.

    ``common``: ``docirl.dynamics.analysis.common_target_table`` (index (model, term), columns
    ``"<target> error, pooled"`` / ``"<target> error, <probe>"``); ``noise``: ``error_noise_table``.
    Says, for the DDM's and the ensemble's expected error, whether the DDM's U or the ensemble's best
    heuristic ranks it better, and how predictable each model's one-sample error is."""
    heuristics = [t for t in ENSEMBLE_HEURISTICS if ("ensemble", t) in common.index]
    if DDM_PENALTY not in common.index or not heuristics:
        raise KeyError(f"common_target_ranking: needs the row {DDM_PENALTY} and one of "
                       f"{[('ensemble', t) for t in ENSEMBLE_HEURISTICS]}; got {list(common.index)}")
    variants = [r for r in (("ddm", "U_scaled"), ("ddm", "epistemic"), SEED_VARIANT) if r in common.index]
    lines, worse = [], 0
    targets = [t for t in ("ddm", "ensemble") if f"{t} error, pooled" in common.columns]
    for target in targets:
        for column in (f"{target} error, pooled", f"{target} error, {probe}"):
            u = float(common.loc[DDM_PENALTY, column])
            best = max(heuristics, key=lambda t: common.loc[("ensemble", t), column])
            h = float(common.loc[("ensemble", best), column])
            c = compare(u, h, higher_is_better=True, tie=0.02)
            worse += c < 0
            extra = "; ".join(f"`{m}` {t} {_f(float(common.loc[(m, t), column]), 2)}" for m, t in variants)
            lines.append(f"- The {'DDM' if target == 'ddm' else 'ensemble'}'s expected error, "
                         f"{column.split(', ')[1]}: Spearman {_f(u, 2)} for the DDM's U vs {_f(h, 2)} for `{best}` "
                         f"({ {1: 'U ranks it better', -1: 'the heuristic ranks it better', 0: 'about equal'}[c] })"
                         + (f"; variants: {extra}." if extra else "."))
    head = ("Ranking the **same** error (each model's error averaged over several samples, which removes most of "
            "the sampling noise): ")
    head += ("the ensemble's heuristic ranks it better than the DDM's U in every comparison below, so the gap in the "
             "calibration table is the DDM's U missing where its model is wrong, not only a harder error to rank."
             if worse == 2 * len(targets) else
             "the DDM's U ranks it at least as well as the ensemble's best heuristic in every comparison below."
             if worse == 0 else f"the heuristic ranks it better in {worse} of {2 * len(targets)} comparisons.")
    if "ddm error, pooled" in common.columns:
        column = f"ddm error, {probe}"
        u = float(common.loc[DDM_PENALTY, column])
        mopo = [t for t in ("mopo_max_std",) if ("ensemble", t) in common.index]
        named = mopo[0] if mopo else max(heuristics, key=lambda t: common.loc[("ensemble", t), column])
        h = float(common.loc[("ensemble", named), column])
        c = compare(u, h, higher_is_better=True, tie=0.02)
        lines.append(f"- **What Ours faces**: Ours rolls out the DDM, so its penalty must see the DDM's error where a "
                     f"policy goes (`{probe}`): U ranks it with Spearman {_f(u, 2)}, `{named}` (ML-IRL's penalty) with "
                     f"{_f(h, 2)}: U is " + {1: "the better detector", -1: "the worse detector",
                                              0: "about as good"}[c] + " there.")
        if "ensemble error, pooled" in common.columns:
            best = max(heuristics, key=lambda t: common.loc[("ensemble", t), "ensemble error, pooled"])
            u_own, u_other = (float(common.loc[DDM_PENALTY, f"{t} error, pooled"]) for t in ("ddm", "ensemble"))
            h_own, h_other = (float(common.loc[("ensemble", best), f"{t} error, pooled"]) for t in ("ensemble", "ddm"))
            if u_own > u_other and h_own > h_other:
                lines.append(f"- Each uncertainty ranks its own model's error best (pooled: U {_f(u_own, 2)} on the DDM's "
                             f"vs {_f(u_other, 2)} on the ensemble's; `{best}` {_f(h_own, 2)} on the ensemble's vs "
                             f"{_f(h_other, 2)} on the DDM's), so the calibration table, which scores each against its own "
                             f"model, compares the two models' errors as much as their uncertainties.")
    for kind in noise.index:
        lines.append(f"- How predictable `{kind}`'s one-sample error is: its expected error ranks it with Spearman "
                     f"{_f(float(noise.loc[kind, 'E[error] vs error, pooled']), 2)} pooled "
                     f"({_f(float(noise.loc[kind, f'E[error] vs error, {probe}']), 2)} on `{probe}`); a second sample's "
                     f"error {_f(float(noise.loc[kind, 'error vs 2nd sample, pooled']), 2)}.")
    return "\n".join([head, *lines])


BIAS_DOMINATED = 0.5
"""Bias share of the expected error above which an error is called mostly bias."""


def error_decomposition(decomp, ranking, probe: str, ood=None) -> str:
    """Why the DDM's U can or cannot rank the DDM's error where a policy goes: how much of that error
    is bias (samples that agree on a wrong s'), what U and each of its terms rank, and how the
    ensemble's heuristic ranks the same bias.

    ``decomp``: ``docirl.dynamics.analysis.error_decomposition_table`` (index model, columns
    ``bias share, data`` / ``bias share, <probe>``); ``ranking``: ``spread_bias_ranking_table`` (index
    (model, term), columns ``own spread, <probe>``, ``own bias², <probe>``, ``ddm bias², <probe>``);
    ``ood`` (optional): ``ood_table``, for the aleatoric term's size against the epistemic one on the data."""
    need = [f"own spread, {probe}", f"own bias², {probe}", f"ddm bias², {probe}"]
    if "ddm" not in decomp.index or DDM_PENALTY not in ranking.index or not set(need) <= set(ranking.columns):
        raise KeyError(f"error_decomposition: needs the model 'ddm' in the decomposition and the row {DDM_PENALTY} "
                       f"with columns {need}; got {list(decomp.index)}, {list(ranking.index)}, {list(ranking.columns)}")
    share, share_data = (float(decomp.loc["ddm", f"bias share, {c}"]) for c in (probe, "data"))
    spread_rank, bias_rank = (float(ranking.loc[DDM_PENALTY, c]) for c in need[:2])
    lines = [f"- **Bias or spread** (E‖ŝ - s'‖² = ‖E ŝ - s'‖² + E‖ŝ - E ŝ‖²): on `{probe}` {share:.0%} of the DDM's "
             f"expected one-sample error is bias, the error of its samples' mean (on the data {share_data:.0%}); "
             f"the rest is the spread of its samples."
             + (f" The ensemble's: {float(decomp.loc['ensemble', f'bias share, {probe}']):.0%}."
                if "ensemble" in decomp.index else "")]
    lines.append(f"- The DDM's U ranks the spread of its samples on `{probe}` with Spearman {_f(spread_rank, 2)} and "
                 f"their bias with {_f(bias_rank, 2)}.")
    terms = {t: float(ranking.loc[("ddm", t), need[1]]) for t in ("aleatoric", "epistemic") if ("ddm", t) in ranking.index}
    size = ""
    if ood is not None and all(("ddm", t) in ood.index for t in ("aleatoric", "epistemic")):
        ratio = float(ood.loc[("ddm", "aleatoric"), "data"]) / max(float(ood.loc[("ddm", "epistemic"), "data"]), 1e-12)
        if ratio == 1:
            size = "the aleatoric and the epistemic term in equal parts on the data (medians)"
        else:
            larger, smaller = ("aleatoric", "epistemic") if ratio > 1 else ("epistemic", "aleatoric")
            factor = ratio if ratio > 1 else 1 / max(ratio, 1e-12)  # the larger term over the smaller
            size = f"mostly the {larger} term ({_f(factor, 2)}x the {smaller} one on the data, medians)"
    if len(terms) == 2:
        lines.append(f"- Per term, Spearman with that bias: aleatoric {_f(terms['aleatoric'], 2)}, epistemic (Eq. 7) "
                     f"{_f(terms['epistemic'], 2)}" + (f"; U is {size}." if size else "."))
    heuristics = [t for t in ENSEMBLE_HEURISTICS if ("ensemble", t) in ranking.index]
    best = max(heuristics, key=lambda t: ranking.loc[("ensemble", t), need[2]]) if heuristics else None
    h = float(ranking.loc[("ensemble", best), need[2]]) if best else math.nan
    if best:
        lines.append(f"- The ensemble's `{best}` ranks the DDM's bias there with Spearman {_f(h, 2)}.")
    if share < BIAS_DOMINATED:
        lines.append("- Most of the DDM's error there is the spread of its samples, which U is built to see: the bias "
                     "does not explain how well or badly U ranks it.")
    elif best and compare(h, bias_rank, higher_is_better=True, tie=0.02) > 0:
        weights = (f"; its epistemic term, the part that comes from the uncertainty of the weights, ranks it with "
                   f"{_f(terms['epistemic'], 2)}" if "epistemic" in terms else "")
        lines.append(f"- **Measured cause**: where a policy goes the DDM is wrong mostly by a bias its samples agree on "
                     f"({share:.0%} of the error). U{', ' + size + ',' if size else ''} measures how much the samples scatter and ranks that "
                     f"bias with {_f(bias_rank, 2)}{weights}; the ensemble's heuristic, which compares independently "
                     f"trained networks, ranks the same bias with {_f(h, 2)}. A spread of one network's samples cannot "
                     f"see a bias they share unless the weights' posterior is wide enough to disagree there.")
    else:
        lines.append("- Most of the DDM's error there is bias, and U ranks it at least as well as the ensemble's "
                     "heuristic ranks it.")
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# Notebook 04: TSR
# ----------------------------------------------------------------------------------------------

def tsr_orientation(tsr_summary, sampler: str) -> str:
    """Eq. 8-9 in sentences: on which probes Var[s'] is larger than on the data, hence which of
    them the ``stability`` orientation penalises more (and ``literal`` less). ``tsr_summary``:
    ``docirl.dynamics.analysis.tsr_table`` (index (sampler, probe)); ``sampler``: one of its labels."""
    rows = tsr_summary.loc[sampler]
    if "data" not in rows.index:
        raise KeyError(f"tsr_orientation: sampler {sampler!r} has no 'data' probe; got {list(rows.index)}")
    on_data = float(rows.loc["data", "median Var[s']"])
    lines = []
    for probe in rows.index:
        if probe == "data":
            continue
        ratio = float(rows.loc[probe, "stability / on data"])
        var = float(rows.loc[probe, "median Var[s']"])
        more = ratio > 1 + TIE
        lines.append(f"- `{probe}`: median Var[s'] {_f(var)} (data {_f(on_data)}); the stability penalty is "
                     f"{ratio:.2f}× its on-data value, so `stability` "
                     + ("charges these transitions more and `literal` charges them less (a bonus for leaving the data)."
                        if more else "does **not** charge them more than the data: Var[s'] does not flag this shift."))
    rank = rows["Spearman(Var, error)"].astype(float)
    lines.append(f"- Spearman(Var[s'], one-step error) ranges {_f(float(rank.min()), 2)} to {_f(float(rank.max()), 2)} "
                 f"over the probes (sampler: {sampler}).")
    return "\n".join(lines)


def sampler_spread(tsr_summary, variance_sampler: str, rollout_sampler: str) -> str:
    """How much of the spread of s' the rollout sampler keeps, on the data probe."""
    v = float(tsr_summary.loc[(variance_sampler, "data"), "median Var[s']"])
    r = float(tsr_summary.loc[(rollout_sampler, "data"), "median Var[s']"])
    return (f"On the data the rollout sampler's median Var[s'] is {_f(r)} against {_f(v)} for the variance sampler "
            f"({_f(r / v if v else math.nan, 2)}×): "
            + ("the few-step sampler shrinks the spread, which is why TSR uses the variance sampler."
               if r < v * (1 - TIE) else "the few-step sampler keeps the spread here."))


# ----------------------------------------------------------------------------------------------
# Notebooks 05-06: Table II, Table III
# ----------------------------------------------------------------------------------------------

def _means(per_seed) -> dict:
    """(dataset, label) -> (mean, sample std or NaN, n) over the finite per-seed values."""
    out = {}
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


def _difference(a: tuple, b: tuple) -> str:
    """'+123 (larger than the seeds' spread)' for two (mean, std, n) (``difference_spread``)."""
    d = a[0] - b[0]
    spread = difference_spread(a[1], b[1])
    if not np.isfinite(spread):
        note = "one seed: no spread to compare with"
    elif abs(d) > spread:
        note = "larger than the seeds' spread"
    else:
        note = "within the seeds' spread"
    return f"{_signed(d)} ({note})"


def irl_comparison(per_seed, target: str, baselines: Mapping[str, str],
                   paper: Optional[Mapping[str, Mapping[str, float]]] = None,
                   references: Optional[Mapping[str, Mapping[str, float]]] = None) -> str:
    """Table II in sentences. ``per_seed``: long frame (dataset, method, seed, value) of final raw
    returns (``docirl.experiments.report.per_seed_values``) with table labels as ``method``; ``target``:
    the label of Ours; ``baselines``: label -> the paper's method key (``mlirl`` / ``clare``), or ""
    for a docirl-only control; ``paper[dataset][key]`` the paper's mean (keys ``ours`` and the
    baselines'); ``references[dataset]``: ``random policy`` / ``expert`` returns."""
    means = _means(per_seed)
    datasets = list(dict.fromkeys(per_seed["dataset"]))
    lines, beaten, paper_beaten, agree, compared = [], 0, 0, 0, 0
    for ds in datasets:
        ours = means.get((ds, target))
        if ours is None or not np.isfinite(ours[0]):
            lines.append(f"- **{ds}**: {target} has no finished run.")
            continue
        ranked = sorted((m for m in [target, *baselines] if np.isfinite(means.get((ds, m), (math.nan,))[0])),
                        key=lambda m: -means[ds, m][0])
        parts = [f"- **{ds}**: best is {ranked[0]} ({_f(means[ds, ranked[0]][0])})"]
        for label, key in baselines.items():
            other = means.get((ds, label))
            if other is None or not np.isfinite(other[0]):
                continue
            c = compare(ours[0], other[0], higher_is_better=True)
            sentence = f"{target} − {label}: {_difference(ours, other)}"
            pv = (paper or {}).get(ds) or {}
            if key and key in pv and "ours" in pv:
                pc = compare(pv["ours"], pv[key], higher_is_better=True)
                compared += 1
                agree += pc == c
                paper_beaten += pc > 0
                sentence += f" (paper {_signed(pv['ours'] - pv[key])}: {'same sign' if pc == c else 'different sign'})"
            beaten += (c > 0) and bool(key)
            parts.append(sentence)
        ref = (references or {}).get(ds) or {}
        if ref.get("expert") and np.isfinite(ref.get("random policy", math.nan)):
            lo, hi = ref["random policy"], ref["expert"]
            parts.append(f"{target} reaches {(ours[0] - lo) / (hi - lo):.0%} of the way from a random policy "
                         f"({_f(lo)}) to the expert ({_f(hi)})")
        lines.append("; ".join(parts) + ".")
    head = f"Computed from the per-seed final returns above (mean over seeds; within {TIE:.0%} counts as a tie)."
    if compared:
        head += (f" Against the paper's baselines, Ours is ahead in {beaten} of {compared} comparison(s) here and in "
                 f"{paper_beaten} of {compared} in the paper; the sign of the difference matches the paper's in "
                 f"{agree} of {compared}.")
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
    with Table III row labels as ``method``; ``paper[row][task]``: the paper's mean per row label."""
    means = _means(per_seed)
    datasets = list(dict.fromkeys(per_seed["dataset"]))
    lines, helped, total = [], 0, 0
    for a, b, what, paper_rows in steps:
        parts = []
        for ds in datasets:
            x, y = means.get((ds, a)), means.get((ds, b))
            if x is None or y is None or not (np.isfinite(x[0]) and np.isfinite(y[0])):
                continue
            total += 1
            helped += compare(y[0], x[0], higher_is_better=True) > 0
            text = f"{ds} {_f(x[0])} → {_f(y[0])}, {_difference(y, x)}"
            pv = paper or {}
            if paper_rows and all(r in pv and _task(ds) in pv[r] for r in paper_rows):
                text += f"; paper {_signed(pv[paper_rows[1]][_task(ds)] - pv[paper_rows[0]][_task(ds)])}"
            parts.append(text)
        if parts:
            lines.append(f"- {what}: " + "; ".join(parts) + ".")
    head = (f"Each line is one change between two rows of the table above (mean final return over seeds). "
            f"A step raised the return (by more than {TIE:.0%}) in {helped} of {total} (step, dataset) pair(s); the paper "
            f"reports a rise at every step it shows.")
    return "\n".join([head, *lines])


def _at(curve: tuple, iteration: int) -> float:
    """Mean over seeds of ``curve = (iterations [T], values [S, T])`` at ``iteration`` (NaN if absent)."""
    it, values = curve
    hits = np.flatnonzero(np.asarray(it) == iteration)
    if values.size == 0 or len(hits) == 0:
        return math.nan
    return float(np.nanmean(values[:, hits[0]]))


COLLAPSE_FRACTION = 0.8
"""A run "collapses" when it ends below this fraction of its own peak evaluation (median over seeds)."""


def kept_fraction(values: np.ndarray) -> float:
    """Median over seeds of (final evaluation / the seed's own peak evaluation); ``values [S, T]``.
    Seeds whose peak is not positive are left out (a fraction of a negative peak means nothing);
    NaN when none is left."""
    values = np.atleast_2d(np.asarray(values, float))
    peak, end = np.nanmax(values, axis=1), values[:, -1]
    keep = np.isfinite(peak) & np.isfinite(end) & (peak > 0)
    return float(np.median(end[keep] / peak[keep])) if keep.any() else math.nan


def _change(factor: float) -> str:
    """``factor`` (end / start) as words: "grew 1.7x", "fell to 0.3x" or "stayed level"."""
    if factor > 1:
        return f"grew {_f(factor)}x"
    return f"fell to {_f(factor)}x" if factor < 1 else "stayed level"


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


def _collapse_verdict(values: np.ndarray, grew_e: float, grew_u: float, gap: tuple) -> str:
    """The 80%-of-peak test on one method's runs and, for a collapse, the cause the diagnostics
    measure between the peak and the end: ``grew_e`` and ``grew_u`` are the end / peak factors of the
    error ratio and of U's (``_growth``; NaN without diagnostics), ``gap`` the model − env gap at
    the seed-mean peak and at the end."""
    kept = kept_fraction(values)
    if not np.isfinite(kept):
        return ""
    if kept >= COLLAPSE_FRACTION:
        return f" It keeps {kept:.0%} of its own peak (median over seeds): no collapse by the {COLLAPSE_FRACTION:.0%} test."
    text = f" It ends at {kept:.0%} of its own peak (median over seeds): a **collapse** by the {COLLAPSE_FRACTION:.0%} test."
    g0, g1 = gap
    if not (np.isfinite(grew_e) and np.isfinite(grew_u)):
        return text + " No model-error diagnostics for this method, so no measured cause."
    gap_grew = np.isfinite(g0) and np.isfinite(g1) and g1 > g0
    if grew_e > 1 and grew_u < grew_e:
        return text + (f" **Measured cause**: from the peak to the end the policy went where the model is more wrong "
                       f"(its error there, relative to the data, grew {_f(grew_e)}x) while the penalty's U "
                       f"{_change(grew_u)}, so the penalty did not charge the states the policy moved to"
                       + (f", and {_gap_growth(g0, g1)}." if gap_grew else "."))
    if gap_grew and g1 > 0:
        return text + (f" The model's error on the policy's states did not outgrow U (error {_f(grew_e)}x, U "
                       f"{_f(grew_u)}x), but {_gap_growth(g0, g1)}: the model over-promises where the policy goes "
                       f"without a larger one-step error.")
    return text + (f" The diagnostics do not show the model being exploited (error {_f(grew_e)}x, U {_f(grew_u)}x, "
                   f"model − env gap {'growing only towards 0' if gap_grew else 'not growing'}): the decline is not "
                   f"explained by model error as measured here; "
                   f"the learned reward itself is the remaining suspect.")


def collapse_diagnostics(returns: Mapping, diagnostics: Mapping, datasets: Iterable[str],
                         methods: Iterable[str]) -> str:
    """Notebook 05's "where the policy goes" in sentences, per (dataset, method): the seed-mean
    evaluation return at its peak and at the end, and between those two iterations how the model's
    error on the policy's own states (relative to the data), the method's U there (relative to the
    data), Spearman(U, error) on those states and the model − env learned-return gap moved.

    ``returns[(dataset, method)]`` and ``diagnostics[(dataset, method, column)]`` are
    ``(iterations [T], values [S, T])`` (``docirl.experiments.report.learning_curve``), the columns
    those of ``docirl.irl.diagnostics``. A U whose ratio grows less than the error's between the peak
    and the end cannot be what keeps the policy where the model is right (paper Sec. III-B)."""
    lines = []
    for ds in datasets:
        for m in methods:
            it, values = returns.get((ds, m), (np.zeros(0), np.zeros((0, 0))))
            if values.size == 0:
                continue
            mean = np.nanmean(values, axis=0)  # [T]
            peak_i, end_i = int(it[int(np.nanargmax(mean))]), int(it[-1])
            col = {c: diagnostics.get((ds, m, c), (np.zeros(0), np.zeros((0, 0))))
                   for c in ("diag_model_error_ratio", "diag_u_ratio", "diag_u_error_spearman_policy", "diag_return_gap")}
            e0, e1 = _at(col["diag_model_error_ratio"], peak_i), _at(col["diag_model_error_ratio"], end_i)
            u0, u1 = _at(col["diag_u_ratio"], peak_i), _at(col["diag_u_ratio"], end_i)
            r0, r1 = _at(col["diag_u_error_spearman_policy"], peak_i), _at(col["diag_u_error_spearman_policy"], end_i)
            g0, g1 = _at(col["diag_return_gap"], peak_i), _at(col["diag_return_gap"], end_i)
            text = (f"- **{_task(ds)}, {m}** ({values.shape[0]} seed{'s' if values.shape[0] != 1 else ''}): "
                    f"return {_f(float(np.nanmax(mean)))} at its peak (iteration {peak_i}), {_f(float(mean[-1]))} "
                    f"at the end (iteration {end_i}).")
            grew_e, grew_u = _growth(e0, e1), _growth(u0, u1)
            if np.isfinite(e0) and np.isfinite(e1):
                text += f" Model error on the policy's states / on data: {_f(e0)} → {_f(e1)}."
            if np.isfinite(u0) and np.isfinite(u1):
                text += f" U there / on data: {_f(u0)} → {_f(u1)}."
                if peak_i != end_i and np.isfinite(grew_e) and np.isfinite(grew_u):
                    text += (f" From the peak to the end the error ratio {_change(grew_e)} and U's {_change(grew_u)}: "
                             + ("U kept up with the error." if grew_u >= grew_e else
                                "U did **not** keep up with the error."))
            if np.isfinite(r0) and np.isfinite(r1):
                text += f" Spearman(U, error) on the policy's states: {_f(r0, 2)} → {_f(r1, 2)}."
            if np.isfinite(g0) and np.isfinite(g1):
                text += f" Learned return, model − env: {_f(g0)} → {_f(g1)}."
            text += _collapse_verdict(values, grew_e, grew_u, (g0, g1))
            lines.append(text)
    return "\n".join(lines) if lines else "No finished runs with diagnostics."
