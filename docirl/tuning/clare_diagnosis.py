"""Why CLARE's learned reward barely moves: the four suspects, measured on the tuning seeds' records.

CLARE (``docirl.irl.clare``) trains its reward with 50 Adam steps at 5e-5 in a run (10 outer
iterations x 5 steps, as its public code: ``docs/clare-public-code-notes.md``), and its SAC carries the
behaviour-cloning term 0.25 (-log π(a_E|s_E)). The suspects, each read off what every run already
logs (``ModelBasedIRL.step``'s metrics, kept in its ledger record):

(a) **Q and the BC term** (a1, a2). With a near-constant reward r̄ the soft critic settles near the fixed point
    Q* ≈ (r̄ + α H) / (1 - γ) (``soft_fixed_point``; α the temperature, H the policy entropy), and the
    actor follows whichever of its loss terms has the larger gradient: ``sac_grad_q`` (the critic's) or
    ``sac_grad_bc`` (cloning's), both measured at the last SAC update of each round.
(b) **Survival is never taught.** Rollouts of 5 steps from expert states rarely end in a terminal
    state (``rollout_terminal_frac``); with a non-negative reward nothing then says falling is bad.
(c) **The reward step.** One reward step is one gradient step on one minibatch (the public code's
    ``_train_reward``). The per-tuple gradient of the L2 term λ z r² is 2 λ z r, against at most
    max(z, |w|, 1) for the contrastive terms: ``l2_pull`` = 2 λ z r̄_model is that ratio's numerator
    (about 9 for a sigmoid output that starts at 5, about 0 for a linear output that starts at 0).
    Whether the reward moved at all: ``reward_contrast`` = r̄_E - r̄_model at the last reward step,
    and the learned reward's spread on the expert tuples (``reward_sample``).
(d) **The published critic.** CLARE's public code multiplies the bootstrap by ``done`` (a one-step
    critic); the tuning variant ``clare_critic=published`` runs it, labelled, beside the corrected one.

``VERDICT_RULES`` states each suspect's test before it is applied; ``floor_checks`` states the
baseline's floor: the learned reward correlates positively with the true reward on the expert data and
on the policy's own states (the mean over the tuning seeds of the final evaluation's Pearson r), and
CLARE's final return on hopper is at least behaviour cloning's (the ``reference=bc`` tuning runs).
"""

from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

from docirl.config import Budget
from docirl.tuning import plan
from docirl.tuning.choices import TUNING_SEEDS

CLARE_METHOD = "clare"
BC_VARIANT = "reference=bc"
FIXED_POINT_TOLERANCE = 0.25
"""(a): Q "at the fixed point" when |Q - Q*| <= 25% of |Q*| at the last round."""
TERMINAL_SHARE = 0.01
"""(b): rollouts "never teach survival" when at most 1% of model transitions end in a terminal state."""
STILL_CONTRAST = 0.5
"""(c): the reward "did not move" when its final expert-minus-model contrast is below 0.5 (5% of ML-IRL's
±10 output bound)."""
VERDICT_RULES = {
    "a1": f"Q is within {FIXED_POINT_TOLERANCE:.0%} of its fixed point at the last round: (r̄ + αH)/(1 - γ) for the "
          "corrected critic, r̄ for the published one-step critic",
    "a2": "the actor's BC gradient exceeds its Q gradient at the last round (the policy is steered by cloning)",
    "b": f"every round's rollouts end in a terminal state for at most {TERMINAL_SHARE:.0%} of their transitions",
    "c": f"the final expert-minus-model reward contrast is below {STILL_CONTRAST} (the reward did not move); "
         "l2_pull > 1 says the L2 term outweighs each contrastive term's per-tuple gradient",
    "d": "the labelled variant's return beside the corrected critic's, per dataset (measured, never chosen)",
}
"""Each suspect's test, fixed before it is read (the module docstring gives the reasoning)."""


def _finite(column: list) -> list[float]:
    """The finite values of a metrics column (rounds that did not log it hold None)."""
    return [float(v) for v in column if v is not None and np.isfinite(v)]


def _last(column: list) -> Optional[float]:
    vals = _finite(column)
    return vals[-1] if vals else None


def _first(column: list) -> Optional[float]:
    vals = _finite(column)
    return vals[0] if vals else None


def _max(column: list) -> Optional[float]:
    vals = _finite(column)
    return max(vals) if vals else None


def soft_fixed_point(reward: float, alpha: float, entropy: float, gamma: float) -> float:
    """Q* = (r̄ + α H) / (1 - γ): the soft Bellman fixed point of a constant reward r̄ and entropy H
    (the value SAC's critic approaches when the reward barely depends on (s, a) and episodes do not end)."""
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"soft_fixed_point: gamma must be in [0, 1), got {gamma}")
    return (reward + alpha * entropy) / (1.0 - gamma)


def run_measurements(record: dict) -> dict[str, Any]:
    """The suspects' measurements of one CLARE (or BC) run record: a flat dict (None where not logged)."""
    res = record["result"]
    m, s = res["metrics"], res["summary"]
    learner = record["key"]["method_config"]["learner"]
    col = lambda k: m.get(k, [])  # noqa: E731
    q, r, alpha, ent = (_last(col(k)) for k in ("sac_q_mean", "sac_reward_mean", "sac_alpha", "sac_entropy"))
    sac = learner.get("sac") or {}
    gamma = sac.get("gamma")
    one_step = sac.get("bootstrap", "1 - done") == "done"  # the published critic: Q = r (no bootstrap)
    fixed = r if one_step else (soft_fixed_point(r, alpha, ent, gamma) if None not in (r, alpha, ent, gamma) else None)
    reward = learner.get("reward") or {}
    r_model, r_expert = _last(col("reward_model_mean")), _last(col("reward_expert_mean"))
    z = _last(col("clare_z"))
    learned = (res.get("reward_sample") or {}).get("learned") or []
    grad_q, grad_bc = _last(col("sac_grad_q")), _last(col("sac_grad_bc"))
    return {
        "final return": s.get("final_return_mean"), "episode std": s.get("final_return_std"),
        "reward corr (expert), first evaluation": _first(col("reward_corr_expert")),
        "reward corr (expert)": s.get("final_reward_corr_expert"),
        "reward corr (policy)": s.get("final_reward_corr_policy"),
        "learned reward on expert, 5-95%": (f"{np.percentile(learned, 5):.3g} to {np.percentile(learned, 95):.3g}"
                                            if learned else None),
        "reward contrast": None if None in (r_model, r_expert) else r_expert - r_model,
        "l2_pull": (None if None in (r_model, z) or "l2_coef" not in reward
                    else 2.0 * reward["l2_coef"] * z * r_model),
        "SAC reward mean": r, "Q (last)": q, "Q* (fixed point)": fixed,
        "grad Q (actor)": grad_q, "grad BC (actor)": grad_bc,
        "max terminal share": _max(col("rollout_terminal_frac")),
        "reward output": reward.get("output"), "critic": sac.get("bootstrap", "1 - done"),
    }


def diagnosis_runs(budget: Budget, results: str = "results", ledger_path: Optional[str] = None,
                   references: Optional[dict] = None):
    """One row per recorded (variant, dataset, seed) of CLARE's tuning factors and of ``reference=bc``,
    with ``run_measurements`` and the normalised final return; runs not recorded yet are left out. A
    candidate that is another's run on a dataset (``clare_reward_output=clamp`` on halfcheetah, whose
    task rule is clamp) shows that run under both names."""
    import pandas as pd

    from docirl.experiments.report import normalised_return
    from docirl.experiments.report_inputs import reference_returns
    from docirl.experiments.runs import load_run_data

    rows, data = [], {}
    references = dict(references or {})
    variants = [(plan.variant(f.name, c), f.method) for f in plan.FACTORS + plan.REFERENCES
                if f.method in (CLARE_METHOD, "bc") for c in f.candidates]
    for name, method, ds, seed in [(v, m, ds, s) for s in TUNING_SEEDS for v, m in variants
                                   for ds in plan.TUNING_DATASETS]:
        if ds not in data:
            data[ds] = load_run_data(ds, budget, None, None)
        record = plan.run_record(name, method, ds, seed, budget, results, ledger_path, data[ds])
        if record is None:
            continue
        same = next((r for r in rows if r["_sha"] == record["sha256"]), None)
        if same is not None:  # another candidate's run on this dataset: one row, both names
            same["same run as"] = ", ".join(filter(None, [same["same run as"], name]))
            continue
        if ds not in references:
            references[ds] = reference_returns(ds, budget)
        row = {"variant": name, "dataset": ds, "seed": seed, "same run as": "", "_sha": record["sha256"],
               **run_measurements(record)}
        row["normalised"] = normalised_return(row["final return"], references[ds])
        rows.append(row)
    return pd.DataFrame(rows).drop(columns="_sha") if rows else pd.DataFrame(rows)


def _named(runs, name: str):
    """The rows of ``runs`` that are ``name``'s runs (under its own name or as ``same run as``)."""
    if not len(runs):
        return runs
    return runs[(runs["variant"] == name) | runs["same run as"].str.split(", ").apply(lambda names: name in names)]


def _mean(frame, column: str) -> Optional[float]:
    vals = _finite(list(frame[column])) if column in frame else []
    return float(np.mean(vals)) if vals else None


def _short(variant: str) -> str:
    return variant.split("=", 1)[1] if "=" in variant else variant


def _ratio(num: Optional[float], den: Optional[float]) -> Optional[float]:
    return None if None in (num, den) else num / max(abs(den), 1e-12)


SUSPECT_TESTS = {
    "a1": (lambda r: None if None in (r["Q (last)"], r["Q* (fixed point)"]) else
           abs(r["Q (last)"] - r["Q* (fixed point)"]) <= FIXED_POINT_TOLERANCE * max(abs(r["Q* (fixed point)"]), 1.0),
           lambda r: f"Q {r['Q (last)']:.3g} vs Q* {r['Q* (fixed point)']:.3g}"),
    "a2": (lambda r: None if None in (r["grad Q (actor)"], r["grad BC (actor)"]) else r["grad BC (actor)"] > r["grad Q (actor)"],
           lambda r: f"BC/Q gradient {_ratio(r['grad BC (actor)'], r['grad Q (actor)']):.2g}"),
    "b": (lambda r: None if r["max terminal share"] is None else r["max terminal share"] <= TERMINAL_SHARE,
          lambda r: f"terminal share at most {r['max terminal share']:.2%}"),
    "c": (lambda r: None if r["reward contrast"] is None else abs(r["reward contrast"]) < STILL_CONTRAST,
          lambda r: f"contrast {r['reward contrast']:.3g}, l2_pull "
                    + ("—" if r["l2_pull"] is None else f"{r['l2_pull']:.2g}")),
}
"""Suspect -> (run -> whether it meets ``VERDICT_RULES``' test, None when not logged; run -> what was measured)."""


def suspect_verdicts(runs) -> list[dict]:
    """Each suspect's rule (``VERDICT_RULES``) applied to the CLARE runs of ``diagnosis_runs``, one row
    per (suspect, variant): how many of its runs meet it, and what each run measured; suspect d
    compares the published critic's returns with the corrected one's, per dataset."""
    clare = runs[runs["variant"] != BC_VARIANT] if len(runs) else runs
    if not len(clare):
        return [{"suspect": k, "variant": "", "rule": v, "runs meeting it": "no CLARE tuning run recorded yet",
                 "measured": ""} for k, v in VERDICT_RULES.items()]
    out = []
    for suspect, (test, shown) in SUSPECT_TESTS.items():
        for variant, g in clare.groupby("variant", sort=False):
            rows = [r for r in g.to_dict("records") if test(r) is not None]
            out.append({"suspect": suspect, "variant": _short(variant), "rule": VERDICT_RULES[suspect],
                        "runs meeting it": f"{sum(bool(test(r)) for r in rows)} of {len(rows)}",
                        "measured": "; ".join(f"{r['dataset'].split('-')[0]} s{r['seed']}: {shown(r)}" for r in rows)})
    pub = plan.variant("clare_critic", "published")
    d = []
    for ds, g in clare.groupby("dataset", sort=False):
        published, corrected = _named(g, pub), _named(g, plan.default_variant(CLARE_METHOD))
        if len(published) and len(corrected):
            d.append(f"{ds.split('-')[0]}: published {_mean(published, 'final return'):.0f} "
                     f"({len(published)} seeds) vs corrected {_mean(corrected, 'final return'):.0f} ({len(corrected)})")
    out.append({"suspect": "d", "variant": "published", "rule": VERDICT_RULES["d"], "runs meeting it": "—",
                "measured": "; ".join(d)})
    return out


def floor_checks(runs, seeds: tuple[int, ...] = TUNING_SEEDS) -> list[dict]:
    """The baseline's floor on the tuning seeds, for each candidate of ``clare_reward_output`` (today's
    default and the public code's linear output) on each dataset: mean reward correlation (expert data,
    policy states) > 0, and on hopper mean final return >= BC's. ``met`` / ``not met`` only when every
    tuning seed of both sides is recorded, else ``waiting``."""
    out = []
    f = plan.factor("clare_reward_output")
    for candidate in f.candidates:
        name = plan.variant(f.name, candidate)
        for ds in plan.TUNING_DATASETS:
            g = _named(runs, name)
            g = g[g["dataset"] == ds] if len(g) else g
            complete = len(g) == len(seeds)
            for col in ("reward corr (expert)", "reward corr (policy)"):
                v = _mean(g, col) if len(g) else None
                out.append({"variant": name, "check": f"{col} > 0", "dataset": ds, "value": v, "seeds": len(g),
                            "verdict": "waiting" if not complete or v is None else ("met" if v > 0 else "not met")})
            if ds.startswith("hopper"):
                bc = runs[(runs["variant"] == BC_VARIANT) & (runs["dataset"] == ds)] if len(runs) else runs
                c = _mean(g, "final return") if len(g) else None
                b = _mean(bc, "final return") if len(bc) else None
                ok = complete and len(bc) == len(seeds) and None not in (c, b)
                out.append({"variant": name, "check": "final return >= BC's", "dataset": ds,
                            "value": None if None in (c, b) else c - b, "seeds": min(len(g), len(bc)),
                            "verdict": "waiting" if not ok else ("met" if c >= b else "not met")})
    return out


SUSPECT_MEANING = {
    "a1": ("its critic sits at the constant-reward fixed point", f"Q within {FIXED_POINT_TOLERANCE:.0%} of Q*"),
    "a2": ("behaviour cloning steers its actor", "BC gradient above the Q gradient"),
    "b": ("its rollouts almost never end in a terminal state, so nothing teaches survival",
          f"terminal share at most {TERMINAL_SHARE:.0%}"),
    "c": ("its reward does not move", f"expert-minus-model contrast below {STILL_CONTRAST}"),
}
"""What each suspect's rule says when a run meets it (``finding``'s sentences)."""


def _meeting(runs, suspect: str) -> tuple[int, int]:
    """(runs meeting ``suspect``'s rule, runs that logged what it reads) among ``runs``."""
    test = SUSPECT_TESTS[suspect][0]
    verdicts = [test(r) for r in runs.to_dict("records")] if len(runs) else []
    known = [v for v in verdicts if v is not None]
    return sum(bool(v) for v in known), len(known)


def adopted_variant() -> str:
    """The tuning variant whose runs are the CLARE that Table II reports: ``clare_reward_output`` at the
    value adopted in ``docirl.irl.methods.CHOICES``."""
    from docirl.irl import methods

    return plan.variant("clare_reward_output", methods.CHOICES.clare_reward_output)


def finding(found: dict, adopted: Optional[str] = None) -> str:
    """What the diagnosis says about the CLARE that Table II reports (``adopted``, default
    ``adopted_variant()``), by the rules below (the floor's and the suspects' were fixed before the runs were
    read; the conclusion's was not):

    - the floor: met when all of the adopted variant's checks are met, not met when any is, else waiting;
    - each suspect a1, a2, b, c is named when *every* run of the adopted variant that logged it meets its
      rule (``VERDICT_RULES``), and counted otherwise;
    - the 10x-steps variant (``clare_reward_steps=50``) asks whether the reward moves when given the steps
      (suspect c on its runs), the published-critic variant how the one-step critic compares (suspect d);
    - the conclusion "Table II's CLARE column measures CLARE's policy learner under a reward that does not
      move, not its reward objective" is drawn only when the floor is not met and suspect c holds in every
      adopted run. This sentence's rule, unlike the suspects', was written after the runs had been read.

    Returns Markdown prose (one paragraph); "no run recorded yet" when the adopted variant has none."""
    runs, floor = found["runs"], found["floor"]
    adopted = adopted or adopted_variant()
    mine = _named(runs, adopted) if len(runs) else runs
    if not len(mine):
        return f"No tuning run of the reported CLARE (`{adopted}`) is recorded yet."
    checks = [c for c in floor if c["variant"] == adopted]
    verdicts = {c["verdict"] for c in checks}
    state = ("waiting" if not checks or "waiting" in verdicts and "not met" not in verdicts
             else "not met" if "not met" in verdicts else "met")
    seeds = sorted(set(mine["seed"]))
    parts = [f"**The reported CLARE** (`{adopted}`, the adopted output; {len(mine)} tuning runs, seeds "
             f"{', '.join(map(str, seeds))}): its floor is **{state}**"]
    if state == "not met":
        parts[-1] += " (" + "; ".join(f"{c['dataset'].split('-')[0]}: {c['check']}" for c in checks
                                      if c["verdict"] == "not met") + ")"
    held, partly = [], []
    counts = {suspect: _meeting(mine, suspect) for suspect in ("a1", "a2", "b", "c")}
    for suspect, (met, known) in counts.items():
        if known and met == known:
            meaning, criterion = SUSPECT_MEANING[suspect]
            held.append(f"{meaning} ({suspect}: {criterion} in all {known} runs)")
        elif met:
            partly.append(f"{suspect} in {met} of {known}")
    parts.append("in every run, " + "; ".join(held) if held else "no suspect holds in every run")
    if partly:
        parts.append("partly: " + ", ".join(partly))
    more = _named(runs, plan.variant("clare_reward_steps", "50")) if len(runs) else runs
    if len(more):
        met, known = _meeting(more, "c")
        parts.append(f"with 10x the reward steps the reward still does not move in {met} of {known} runs"
                     if met else f"with 10x the reward steps it moves in all {known} runs")
    d = next((r["measured"] for r in found["suspects"] if r["suspect"] == "d" and r["measured"]), "")
    if d:
        parts.append(f"the published one-step critic against the corrected one, both at the tuning's starting "
                     f"point (the task-rule output): {d}")
    text = "; ".join(parts) + "."
    met, known = counts["c"]
    if state == "not met" and known and met == known:
        text += (" So at this budget CLARE as published (50 reward steps in a run) learns no reward that guides its"
                 " policy: Table II's CLARE column measures CLARE's policy learner (SAC with its BC term, in the"
                 " model) under a reward that does not move, not CLARE's reward objective.")
    return text


PAGE = "clare-diagnosis"
"""``reports/<budget>/clare-diagnosis.{md,json}``: the page and its verdicts (the claims page reads the json)."""


def diagnosis(budget: Budget, results: str = "results", ledger_path: Optional[str] = None,
              references: Optional[dict] = None) -> dict:
    """``{"runs": frame, "suspects": [...], "floor": [...], "finding": str}`` from the ledger
    (``diagnosis_runs``, ``suspect_verdicts``, ``floor_checks``, then ``finding`` of those)."""
    runs = diagnosis_runs(budget, results, ledger_path, references)
    found = {"runs": runs, "suspects": suspect_verdicts(runs), "floor": floor_checks(runs)}
    return {**found, "finding": finding(found)}


def diagnosis_page(budget: Budget, found: dict) -> str:
    """Markdown of ``diagnosis``' result: the rules, the floor, each suspect's verdict, every run."""
    import pandas as pd

    from docirl.experiments.reporting import markdown_table

    runs = found["runs"]
    lines = [f"# Why CLARE's reward barely moves: the measurements (budget `{budget.name}`, tuning seeds)", "",
             f"Read from the ledger's CLARE and behaviour-cloning tuning runs (seeds {list(TUNING_SEEDS)}, "
             f"{', '.join(plan.TUNING_DATASETS)}; docirl's stand-in data, not D4RL) by "
             "`docirl.tuning.clare_diagnosis`, whose docstring gives the reasoning behind each suspect; "
             "`python -m docirl.pipeline index` rewrites this page. Each rule was fixed before it was read.", "",
             "## The baseline's floor", "",
             markdown_table(pd.DataFrame(found["floor"]).set_index("variant")) if found["floor"] else "(no check)", "",
             found["finding"], "",
             "## The suspects", "", "Each suspect's test:", "",
             *[f"- **{k}**: {v}" for k, v in VERDICT_RULES.items()], "",
             markdown_table(pd.DataFrame(found["suspects"]).drop(columns="rule").set_index("suspect")), "",
             "## Every run (final evaluation; Q, gradients and reward means at the last round)", ""]
    if len(runs):
        show = runs.copy()
        for col in show.columns:
            if show[col].dtype.kind == "f":
                show[col] = show[col].map(lambda v: "—" if pd.isna(v) else f"{v:.3g}")
        lines.append(markdown_table(show.set_index("variant")))
    else:
        lines.append("No CLARE or behaviour-cloning tuning run is recorded yet.")
    return "\n".join(lines) + "\n"


def floor_summary(floor: list[dict]) -> str:
    """One sentence: how many of the floor's checks are met, not met and waiting (the claims page's line)."""
    counts = {v: sum(c["verdict"] == v for c in floor) for v in ("met", "not met", "waiting")}
    unmet = [f"{c['variant'].split('=', 1)[1]} {c['dataset'].split('-')[0]}: {c['check']}" for c in floor
             if c["verdict"] == "not met"]
    return (f"{counts['met']} met, {counts['not met']} not met, {counts['waiting']} waiting for tuning seeds"
            + (f" (not met: {'; '.join(unmet)})" if unmet else ""))


def write_diagnosis(root: str, budget: Budget, results: str = "results", ledger_path: Optional[str] = None) -> str:
    """Write ``<root>/clare-diagnosis.md`` and ``.json`` (the floor and suspects) atomically; returns the md path."""
    import os

    from docirl.utils import atomic_path, atomic_write_json

    found = diagnosis(budget, results, ledger_path)
    path = os.path.join(root, PAGE + ".md")
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(diagnosis_page(budget, found))
    atomic_write_json({"floor": found["floor"], "suspects": found["suspects"], "summary": floor_summary(found["floor"]),
                       "finding": found["finding"]},
                      os.path.join(root, PAGE + ".json"))
    return path


def has_tuning_grid(budget: Budget) -> bool:
    """Whether ``budget``'s reported seeds leave the tuning seeds free (a budget that reports them has no grid)."""
    from docirl.tuning.choices import check_tuning_seeds

    try:
        check_tuning_seeds(TUNING_SEEDS, budget)
    except ValueError:
        return False
    return True
