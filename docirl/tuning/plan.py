"""The tuning protocol: every setting chosen by measurement is re-chosen on tuning seeds, one factor at
a time from today's defaults, by a rule stated before the runs, and the choice is read off the ledger.

Each ``Factor`` names the setting (the ``MethodConfig`` field it sets), the method it is tuned on, its
candidates (today's default among them) and how a candidate becomes the run's learner overrides.
Every (factor, candidate, dataset, tuning seed) is one IRL run of the campaign's ``Tuning`` table
(``docirl.campaign``), recorded in the ledger like any run; the default candidate of two
factors tuned on one method is one run. Its results folder is
``<results>/<budget>/tuning/<factor>=<candidate>/``, whose dynamics models are the shared ones.

**Selection rule** (``SELECTION_RULE``), fixed before any tuning run: for each factor, the candidate
with the highest mean normalised final return over ``TUNING_DATASETS`` x ``TUNING_SEEDS`` is chosen
(``normalised_return``: 100 (R - R_random) / (R_expert - R_random) with the stand-in's own random
and expert returns); a candidate missing any of those runs cannot be chosen, and a factor with a
candidate not yet run has no choice yet; an exact tie keeps the default.

**Controls** (``Factor.controls``, an amendment to the rule: docs/measurement-log.md#tuning-controls).
A candidate that switches off the component a reported method is defined by (ρ = 0: no penalty, so
Ours would be Table II's own "ML-IRL + DDM, no penalty" row) is measured and shown, never chosen: the
rule chooses among the other candidates, and the table says whether the control scored above the
choice (then the component did not help on the tuning seeds, and the tuning page says so). The
control's later seeds run after the choosing cells (``docirl.campaign.plan``): no choice waits for them.

**Adoption.** "Today's defaults" are ``BASELINE`` (``docirl.irl.methods.Choices()``), fixed. A choice is
adopted by committing it to ``docirl.irl.methods.CHOICES``, which every reported run builds from; the
tuning runs keep being built from ``BASELINE`` (``run_overrides``), so adoption changes no tuning key.
``frozen`` holds Tables II and III back until ``CHOICES`` holds every choice of the rule.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable, Optional

from docirl.config import BUDGETS, Budget
from docirl.experiments.report import normalised_return  # noqa: F401 (the rule's score, shared with Table II)
from docirl.irl.methods import Choices
from docirl.provenance import cpu_label
from docirl.tuning.choices import TUNING_SEEDS

BASELINE = Choices()
"""The protocol's starting point: every factor is measured from these values (``Choices``' defaults,
which never change), also after a choice is adopted into ``docirl.irl.methods.CHOICES``."""

TUNING_DATASETS: tuple[str, ...] = ("hopper-medium-v2", "halfcheetah-medium-v2")
"""Datasets every factor is tuned on (Table II's cpu datasets)."""
SELECTION_RULE = ("highest mean normalised final return, 100 (R - R_random) / (R_expert - R_random) with the "
                  "stand-in's own random and expert returns, over every tuning dataset and seed; a candidate "
                  "missing a run cannot be chosen; an exact tie keeps the default; a control candidate (one that "
                  "switches off the component a reported method is defined by, e.g. ρ = 0: no penalty) is measured "
                  "and shown, never chosen")


def _bc_weight(value: float) -> Callable[[Any], dict]:
    return lambda learner: {"sac": replace(learner.sac, bc_weight=float(value))}


def _penalty_share(share: float) -> Callable[[Any], dict]:
    """δ = η = ρ·c (``docirl.irl.methods.ddm_penalty_coefficients``) at ρ = ``share`` instead of the default."""
    def overrides(learner: Any) -> dict:
        from docirl.irl.methods import ddm_penalty_coefficients

        delta, eta = ddm_penalty_coefficients(learner.reward, share)
        p = learner.penalty
        return {"penalty": replace(p, coef=delta, tsr_coef=eta if p.tsr_coef > 0 else 0.0)}
    return overrides


def _reward_output(output: str) -> Callable[[Any], dict]:
    return lambda learner: {"reward": replace(learner.reward, output=output)}


def _reward_steps(steps: int) -> Callable[[Any], dict]:
    return lambda learner: {"reward_updates_per_iteration": int(steps)}


def _reward_floor(kind: str) -> Callable[[Any], dict]:
    """``none``: Eq. 8 as printed, the penalised reward unclipped (``PenaltyConfig.reward_floor = None``)."""
    if kind != "none":
        raise KeyError(f"reward_floor: only 'none' needs overrides, got {kind!r}")
    return lambda learner: {"penalty": replace(learner.penalty, reward_floor=None)}


def _iterations(factor: int) -> Callable[[Any], dict]:
    """``x<k>``: ``k`` times the method's IRL iterations (``ModelIRLConfig.iterations``)."""
    return lambda learner: {"iterations": int(factor) * int(learner.iterations)}


def _critic(kind: str) -> Callable[[Any], dict]:
    """``published``: the critic target of CLARE's public code, y = r + γ·done·V(s') (``SACConfig.bootstrap``)."""
    mask = {"corrected": "1 - done", "published": "done"}[kind]
    return lambda learner: {"sac": replace(learner.sac, bootstrap=mask)}


@dataclass(frozen=True)
class Factor:
    """One setting chosen by measurement."""

    name: str
    """Short name (the tuning folder's prefix)."""
    field: str
    """Where the setting lives (``MethodConfig.learner`` path, or the constant that sets it)."""
    method: str
    """The docirl method it is tuned on."""
    default: str
    """The protocol's starting value (``BASELINE``), one of ``candidates``."""
    candidates: tuple[str, ...]
    """The values tried (as written in folder names)."""
    to_overrides: Callable[[str], Optional[Callable[[Any], dict]]]
    """candidate -> (learner config -> ``run_experiment`` overrides); None for the default (no overrides)."""
    selectable: bool = True
    """False for a factor that is measured, never chosen: a labelled variant shown beside the default
    (the rule's choice is not computed for it and it does not hold Tables II and III back)."""
    choice: str = ""
    """The ``docirl.irl.methods.Choices`` field a selectable factor's choice is adopted into."""
    value: Callable[[str], Any] = str
    """candidate -> that field's value."""
    controls: tuple[str, ...] = ()
    """Candidates that switch off the component a reported method is defined by (``penalty_share`` 0:
    Ours without its penalty, which is Table II's "ML-IRL + DDM, no penalty" row): measured and shown,
    never chosen (module docstring, "Controls")."""

    def __post_init__(self) -> None:
        if self.controls and not self.selectable:
            raise ValueError(f"factor {self.name!r}: a measured-only factor has no controls (every candidate is "
                             f"measured only), got {self.controls}")
        if self.default in self.controls or not set(self.controls) <= set(self.candidates):
            raise ValueError(f"factor {self.name!r}: controls {self.controls} must be candidates other than the "
                             f"default {self.default!r}")

    def adoptable(self) -> tuple[str, ...]:
        """The candidates the rule may choose: every one but the ``controls``."""
        return tuple(c for c in self.candidates if c not in self.controls)

    def adopted(self) -> Any:
        """The value of ``choice`` in the adopted ``docirl.irl.methods.CHOICES``."""
        from docirl.irl import methods

        return getattr(methods.CHOICES, self.choice)

    def overrides(self, candidate: str, learner: Any) -> Optional[dict]:
        """The learner overrides of ``candidate`` given the method's default learner config."""
        if candidate not in self.candidates:
            raise KeyError(f"factor {self.name!r}: unknown candidate {candidate!r}; expected one of {self.candidates}")
        if candidate == self.default:
            return None
        return self.to_overrides(candidate)(learner)


FACTORS: tuple[Factor, ...] = (
    Factor("bc_weight", "SACConfig.bc_weight of the DDM methods (methods.DDM_BC_WEIGHT)", "ours-stability", "0.25",
           ("0", "0.25"), lambda c: _bc_weight(float(c)), choice="ddm_bc_weight", value=float),
    Factor("penalty_share", "ρ of the penalty rule (methods.PENALTY_SHARE: δ = η = ρ·c)", "ours-stability", "0.1",
           ("0", "0.1", "0.3"), lambda c: _penalty_share(float(c)), choice="penalty_share", value=float,
           controls=("0",)),
    Factor("reward_floor", "PenaltyConfig.reward_floor of every penalised method (methods.reward_floor: 0 on "
           "terminating tasks, the survival-bias guard; none: Eq. 8 as printed)", "ours-stability", "task-rule",
           ("task-rule", "none"), lambda c: _reward_floor(c), choice="reward_floor"),
    Factor("reward_output", "RewardConfig.output (methods.reward_output: sigmoid on terminating tasks)", "mlirl",
           "task-rule", ("task-rule", "clamp", "sigmoid"), lambda c: _reward_output(c), choice="reward_output"),
    Factor("reward_steps", "ModelIRLConfig.reward_updates_per_iteration (ML-IRL: 1)", "mlirl", "1", ("1", "5"),
           lambda c: _reward_steps(int(c)), choice="mlirl_reward_steps", value=int),
    Factor("clare_reward_output", "RewardConfig.output of CLARE (methods.reward_output; CLARE's public code: "
           "a linear output, which clamp is inside its bounds)", "clare", "task-rule", ("task-rule", "clamp"),
           lambda c: _reward_output(c), choice="clare_reward_output"),
    Factor("clare_critic", "SACConfig.bootstrap of CLARE (its public code multiplies the bootstrap by done)",
           "clare", "corrected", ("corrected", "published"), lambda c: _critic(c), selectable=False),
    Factor("clare_reward_steps", "CLAREConfig.reward_updates_per_iteration (CLARE: 5 per outer iteration, 50 a run; "
           "measured with 10x as many: does CLARE's reward objective learn when given the steps?)", "clare", "5",
           ("5", "50"), lambda c: _reward_steps(int(c)), selectable=False),
)
"""Every factor of the protocol. ``clare_critic=published`` is the labelled variant "CLARE, published
critic" (a defect of the public code, measured beside the corrected critic, never chosen);
``clare_reward_steps=50`` tells "the reward cannot move in 50 steps" apart from "CLARE's objective does not
give a useful reward" (``docirl.tuning.clare_diagnosis``, suspect c; measured, never chosen: CLARE keeps
its published schedule)."""

PENDING: tuple[tuple[str, str], ...] = (
    ("CLARE's K = M = 8 weight samples (with the DDM) and u0",
     "u0: CLARE's public config, not measured here; K = M = 8: the sample count of the once-per-run weight "
     "estimate, waits for the CLARE investigation"),
    ("η = δ (methods.ddm_penalty_coefficients)",
     "not chosen by any return: U and Z are each divided by their mean on the offline data and weighted "
     "alike (the paper gives no δ, η); their common scale ρ is the factor penalty_share"),
    ("the 80% collapse threshold (docirl.conclusions)", "a reporting threshold, not a learner setting"),
)
"""Settings the protocol does not tune, and why (the tuning table lists them)."""


REFERENCES: tuple[Factor, ...] = (
    Factor("reference", "none: a yardstick run at its method's defaults on the tuning seeds, no setting chosen "
           "(behaviour cloning, docirl.irl.bc: the return CLARE's is held against, docirl.tuning.clare_diagnosis)",
           "bc", "bc", ("bc",), lambda c: None, selectable=False),
)
"""Runs of the ``Tuning`` table that tune nothing: a method at its defaults on the tuning seeds, measured
beside the factors' runs (folder ``reference=<method>``; shown as "measured only", never chosen)."""


CHECKS: tuple[Factor, ...] = (
    Factor("irl_iterations", "ModelIRLConfig.iterations: the second round of the learnability check "
           "(docirl.tuning.learnability), the task's IRL iterations doubled", "ours-seeds-epistemic", "x1",
           ("x1", "x2"), lambda c: _iterations(int(c[1:])), selectable=False),
)
"""Variants run outside the ``Tuning`` table (no tuning run, no choice): the learnability check's rounds
(``docirl.tuning.learnability``): ``x1`` the method at ``BASELINE``, ``x2`` with its iterations doubled, run
only for a task the first round did not learn."""


EVERY_FACTOR: tuple[Factor, ...] = FACTORS + REFERENCES + CHECKS
"""Every named variant family: what ``factor`` looks names up in."""


def factor(name: str) -> Factor:
    """The factor (or ``REFERENCES`` / ``CHECKS`` entry) called ``name``."""
    for f in EVERY_FACTOR:
        if f.name == name:
            return f
    raise KeyError(f"unknown tuning factor {name!r}; expected one of {[f.name for f in EVERY_FACTOR]}")


def variants_of(method: str) -> list[str]:
    """Every variant (``<factor>=<candidate>``) of ``EVERY_FACTOR`` run on ``method``."""
    return [variant(f.name, c) for f in EVERY_FACTOR if f.method == method for c in f.candidates]


def variant(factor_name: str, candidate: str) -> str:
    """``<factor>=<candidate>``: the tuning folder of a candidate."""
    factor(factor_name)  # validates the name
    return f"{factor_name}={candidate}"


def parse_variant(text: str) -> tuple[Factor, str]:
    """``variant``'s inverse, validated."""
    name, _, candidate = text.partition("=")
    f = factor(name)
    if candidate not in f.candidates:
        raise KeyError(f"tuning variant {text!r}: unknown candidate; expected one of {f.candidates}")
    return f, candidate


def baseline_learner(method: str, dataset: str, budget: Budget) -> Any:
    """``method``'s learner config at the protocol's starting point (``BASELINE``), whatever has been
    adopted since."""
    from docirl.paper.methods import method_config

    return method_config(method, dataset, budget, choices=BASELINE).learner


def run_overrides(text: str, dataset: str, budget: Budget) -> Optional[dict]:
    """The ``run_experiment`` overrides of tuning variant ``text`` on ``dataset`` at ``budget``: the
    candidate applied to ``baseline_learner``, as the top-level learner fields in which that differs
    from today's config (None: none). Before any adoption these are the candidate's own overrides;
    after one, they also undo it, so a tuning run keeps its key."""
    from dataclasses import fields

    from docirl.paper.methods import method_config

    f, candidate = parse_variant(text)
    base = baseline_learner(f.method, dataset, budget)
    target = replace(base, **(f.overrides(candidate, base) or {}))
    current = method_config(f.method, dataset, budget).learner
    diff = {x.name: getattr(target, x.name) for x in fields(target) if getattr(target, x.name) != getattr(current, x.name)}
    return diff or None


def cells(seeds: tuple[int, ...] = TUNING_SEEDS, datasets: tuple[str, ...] = TUNING_DATASETS,
          budget: Budget = BUDGETS["cpu"]) -> list[tuple[str, str, str, int]]:
    """``(variant, method, dataset, seed)`` of every tuning run at ``budget`` (the factors' candidates, then
    ``REFERENCES``), seed-major; candidates
    that give one dataset the same configuration (a default shared by two factors of one method, or
    ``reward_output=clamp`` where the task rule is clamp) are one run, listed under the first."""
    from docirl.paper.methods import method_config

    out, seen = [], set()
    for seed in seeds:
        for f in FACTORS + REFERENCES:
            for c in f.candidates:
                for ds in datasets:
                    learner = method_config(f.method, ds, budget).learner
                    ov = run_overrides(variant(f.name, c), ds, budget)
                    ident = (f.method, ds, seed, repr(replace(learner, **(ov or {}))))
                    if ident not in seen:
                        seen.add(ident)
                        out.append((variant(f.name, c), f.method, ds, int(seed)))
    return out


def default_variant(method: str) -> str:
    """The variant under which ``cells`` lists ``method``'s default run."""
    f = next(f for f in FACTORS if f.method == method)
    return variant(f.name, f.default)


def choose(scores: dict[str, list[Optional[float]]], default: str, expected: int) -> Optional[str]:
    """``SELECTION_RULE`` on ``{candidate: [normalised returns]}``: None while any candidate has fewer
    than ``expected`` scores."""
    if any(len([v for v in vals if v is not None]) < expected for vals in scores.values()):
        return None
    means = {c: sum(v) / len(v) for c, v in scores.items()}
    best = max(means.values())
    return default if means.get(default) == best else max(means, key=lambda c: (means[c], c == default))


def _chosen_cell(f: Factor, candidate: str, chosen: Optional[str], scores: dict[str, list], expected: int) -> str:
    """``tuning_table``'s ``chosen`` column for ``candidate`` of ``f``: a control's verdict
    (``_control_verdict``), ``measured only`` for a factor never chosen, ``chosen`` for the rule's choice,
    else empty."""
    if candidate in f.controls:
        return _control_verdict(scores[candidate], scores.get(chosen), expected)
    if not f.selectable:
        return "measured only"
    return "chosen" if candidate == chosen else ""


def _control_verdict(control: list, chosen: Optional[list], expected: int) -> str:
    """A control candidate's cell of the ``chosen`` column: ``control`` until it and the choice have every
    run, then whether its mean normalised return is above or below the choice's."""
    if chosen is None or len(control) < expected or len(chosen) < expected:
        return "control (never chosen)"
    above = sum(control) / len(control) > sum(chosen) / len(chosen)
    return "control (never chosen): " + ("above the choice" if above else "not above the choice")


def tuning_dir(results: str, budget: str, variant_name: str) -> str:
    """``<results>/<budget>/tuning/<variant>``: a candidate's results root (a path; nothing made)."""
    import os

    parse_variant(variant_name)
    return os.path.join(os.path.abspath(results), budget, "tuning", variant_name)


def tuning_root(results: str, budget: str, variant_name: str) -> str:
    """``tuning_dir``, made on first use, whose ``<budget>/dynamics`` is the shared model cache
    ``<results>/<budget>/dynamics`` (a symlink), so every candidate uses the same fitted models and its
    runs keep the default run's key form."""
    import os

    root = tuning_dir(results, budget, variant_name)
    models = os.path.join(os.path.abspath(results), budget, "dynamics")
    link = os.path.join(root, budget, "dynamics")
    os.makedirs(models, exist_ok=True)
    os.makedirs(os.path.dirname(link), exist_ok=True)
    if not os.path.lexists(link):
        try:
            os.symlink(models, link)
        except FileExistsError:  # another worker made it meanwhile
            pass
    return root


def run_record(variant_name: str, method: str, dataset: str, seed: int, budget: Budget, results: str = "results",
               ledger_path: Optional[str] = None, data: Any = None) -> Optional[dict]:
    """The ledger record of one tuning run (None: not run yet, or the ledger is off)."""
    from docirl.experiments.runs import find_run_record

    return find_run_record(method, dataset, budget, seed, results, ledger_path,
                           run_overrides(variant_name, dataset, budget), data)


def tuning_table(budget: Budget, results: str = "results", ledger_path: Optional[str] = None,
                 seeds: tuple[int, ...] = TUNING_SEEDS, datasets: tuple[str, ...] = TUNING_DATASETS,
                 references: Optional[dict] = None):
    """One row per (factor, candidate): the field, the method, the tuning seeds and datasets, each
    dataset's mean final return, the pooled mean normalised return, the runs done, the rule's choice
    (``choose``) and whether it is today's default; then one row per ``PENDING`` choice."""
    import pandas as pd

    from docirl.experiments.report_inputs import reference_returns
    from docirl.experiments.runs import load_run_data
    from docirl.tuning.choices import check_tuning_seeds

    b = budget
    seeds = check_tuning_seeds(seeds, b)
    data = {ds: load_run_data(ds, b, None, None) for ds in datasets}
    references = references or {ds: reference_returns(ds, b) for ds in datasets}
    rows = []
    for f in FACTORS + REFERENCES:
        scores: dict[str, list] = {}
        per_candidate = {}
        for c in f.candidates:
            returns = {ds: [] for ds in datasets}
            for ds in datasets:
                for seed in seeds:
                    record = run_record(variant(f.name, c), f.method, ds, seed, b, results, ledger_path, data[ds])
                    if record is not None:
                        returns[ds].append(record["result"]["summary"]["final_return_mean"])
            scores[c] = [normalised_return(r, references[ds]) for ds in datasets for r in returns[ds]]
            per_candidate[c] = returns
        expected = len(seeds) * len(datasets)
        chosen = choose({c: scores[c] for c in f.adoptable()}, f.default, expected) if f.selectable else None
        for c in f.candidates:
            rows.append({"factor": f.name, "field": f.field, "method": f.method, "candidate": c,
                         "default": "yes" if c == f.default else "",
                         **{f"{ds} mean return": (sum(v) / len(v) if v else float("nan"))
                            for ds, v in per_candidate[c].items()},
                         "mean normalised return": (sum(scores[c]) / len(scores[c]) if scores[c] else float("nan")),
                         "runs": f"{len(scores[c])}/{expected}",
                         "chosen": _chosen_cell(f, c, chosen, scores, expected),
                         "seeds": ", ".join(map(str, seeds)), "datasets": ", ".join(datasets)})
    for what, why in PENDING:
        rows.append({"factor": "(not tuned)", "field": what, "candidate": why})
    return pd.DataFrame(rows)


def frozen(budget: Budget, results: str = "results", ledger_path: Optional[str] = None,
           table: Any = None) -> tuple[bool, str]:
    """``(True, "")`` when every selectable factor has a choice and ``docirl.irl.methods.CHOICES`` holds it
    (Tables II and III may then be run with today's settings), else ``(False, why)``; ``table``:
    ``tuning_table``'s, when already made."""
    table = tuning_table(budget, results, ledger_path) if table is None else table
    tuned = table[(table["factor"] != "(not tuned)") & (table["chosen"] != "measured only")]
    waiting = [f for f, g in tuned.groupby("factor", sort=False) if not (g["chosen"] == "chosen").any()]
    if waiting:
        return False, f"tuning factors without a choice yet: {waiting}"
    chosen = [(factor(r.factor), r.candidate) for r in tuned[tuned["chosen"] == "chosen"].itertuples()]
    pending = [(f, c) for f, c in chosen if f.adopted() != f.value(c)]
    if pending:
        return False, ("the rule's choices differ from the adopted ones (set them in docirl.irl.methods.CHOICES "
                       "first): " + ", ".join(f"{f.choice}={f.value(c)!r} ({f.name}={c})" for f, c in pending))
    return True, ""


def against_cloning(table: Any) -> str:
    """One sentence from ``tuning_table``'s rows: behaviour cloning's mean normalised return on the tuning
    seeds (the ``reference=bc`` runs) against the best IRL candidate of any factor that has every run, and
    how many complete IRL candidates reach it; empty until the BC reference has every run. One factor is
    varied at a time, so no row is the adopted combination itself (Table II measures that)."""
    import math

    def complete(row) -> bool:
        done, _, expected = str(row["runs"]).partition("/")
        return bool(expected) and done == expected

    rows = table[table["factor"] != "(not tuned)"]
    bc = rows[(rows["factor"] == "reference") & (rows["candidate"] == "bc")]
    if not len(bc) or not complete(bc.iloc[0]):
        return ""
    bc_score = float(bc.iloc[0]["mean normalised return"])
    irl, seen = [], set()
    for _, r in rows[rows["method"] != "bc"].iterrows():
        score = float(r["mean normalised return"])
        if complete(r) and not math.isnan(score) and (r["method"], score) not in seen:
            seen.add((r["method"], score))  # a default shared by several factors: the same runs, counted once
            irl.append(r)
    if not irl:
        return ""
    best = max(irl, key=lambda r: float(r["mean normalised return"]))
    reach = sum(float(r["mean normalised return"]) >= bc_score for r in irl)
    return (f"Behaviour cloning (the reference, {bc.iloc[0]['runs']} runs) scores a mean normalised return of "
            f"{bc_score:.4g} on the tuning seeds; the best IRL candidate with every run is {best['method']} with "
            f"{best['factor']}={best['candidate']} ({float(best['mean normalised return']):.4g}), and {reach} of "
            f"{len(irl)} distinct complete IRL candidates reach behaviour cloning's score (one factor varied at a time, so "
            "the adopted combination is first measured by Table II).")


def tuning_runs(budget: Budget, results: str = "results", ledger_path: Optional[str] = None,
                references: Optional[dict] = None):
    """One row per tuning run of ``cells`` (factor=candidate, method, dataset, seed): its final return
    (mean and std over the final evaluation's episodes) and normalised return when the ledger holds
    it, else ``recorded = no``; the per-seed values behind ``tuning_table``'s means."""
    import pandas as pd

    from docirl.experiments.report_inputs import reference_returns
    from docirl.experiments.runs import load_run_data

    b = budget
    rows, data = [], {}
    references = dict(references or {})
    for name, method, ds, seed in cells(budget=b):
        if ds not in data:
            data[ds] = load_run_data(ds, b, None, None)
            references.setdefault(ds, reference_returns(ds, b))
        record = run_record(name, method, ds, seed, b, results, ledger_path, data[ds])
        s = record["result"]["summary"] if record is not None else {}
        ret = s.get("final_return_mean")
        rows.append({"variant": name, "method": method, "dataset": ds, "seed": seed,
                     "recorded": "yes" if record is not None else "no",
                     "final return": ret, "episode std": s.get("final_return_std"),
                     "normalised": None if ret is None else normalised_return(ret, references[ds]),
                     "machine": cpu_label(record.get("provenance", {}).get("machine", {})) if record else ""})
    return pd.DataFrame(rows)


def dashed(frame):
    """``frame`` with its missing values shown as an em dash."""
    return frame.astype(object).where(frame.notna(), "—")


def tuning_page(budget: Budget, results: str = "results", ledger_path: Optional[str] = None) -> str:
    """Markdown: the protocol's rule, ``tuning_table`` (every choice, its candidates, seeds, datasets and
    the rule's verdict) and ``tuning_runs`` (every run's per-seed value), read from the ledger."""
    from docirl.experiments.reporting import markdown_table

    references = {}
    runs = tuning_runs(budget, results, ledger_path, references)
    table = tuning_table(budget, results, ledger_path, references=references or None)
    done = int((runs["recorded"] == "yes").sum())
    ok, why = frozen(budget, results, ledger_path, table)
    cloning = against_cloning(table)
    return "\n".join([
        f"# Tuning protocol, budget `{budget.name}` (from the ledger)", "",
        f"Every setting chosen by measurement, re-chosen one factor at a time from today's defaults on tuning "
        f"seeds {list(TUNING_SEEDS)} (never a reported seed) on {', '.join(TUNING_DATASETS)} "
        "(`docirl.tuning.plan`). Data: docirl's stand-in (Gymnasium MuJoCo v5), not D4RL.", "",
        f"**Selection rule** (fixed before any run, but for its control clause): {SELECTION_RULE}.", "",
        "The control clause was added while the tuning was half done, with the runs then recorded and what "
        "they showed ([docs/measurement-log.md#tuning-controls](../../docs/measurement-log.md#tuning-controls)): "
        "ρ = 0 is Ours without its penalty, which Table II reports as its own row.", "",
        f"Runs recorded: {done} of {len(runs)}. Frozen: " + ("yes" if ok else f"not yet ({why})") + ".", "",
        *([cloning, ""] if cloning else []),
        "## Choices", "", markdown_table(dashed(table.set_index("factor"))), "",
        "## Every run (final return: mean over the final evaluation's episodes; std over those episodes)", "",
        markdown_table(dashed(runs.set_index("variant"))), ""])
