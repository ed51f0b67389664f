"""The tuning protocol: candidates and what each changes, tuning seeds only, the stated rule applied
mechanically, and every value chosen by measurement covered."""

import re
from dataclasses import replace

import pandas as pd
import pytest

from docirl.tuning import plan as tuning_plan
from docirl.tuning.choices import TUNED_VALUES, TUNING_SEEDS
from docirl.paper.methods import method_config
from docirl.config import get_budget


@pytest.mark.parametrize("f", tuning_plan.FACTORS, ids=lambda f: f.name)
def test_each_candidate_changes_only_its_setting(f):
    assert f.default in f.candidates and len(f.candidates) >= 2
    base = method_config(f.method, "hopper-medium-v2", get_budget("cpu")).learner
    assert f.overrides(f.default, base) is None
    for c in f.candidates:
        if c == f.default:
            continue
        changed = replace(base, **f.overrides(c, base))
        diff = [k for k in vars(base) if getattr(base, k) != getattr(changed, k)]
        assert len(diff) <= 1, (c, diff)
    with pytest.raises(KeyError, match="unknown candidate"):
        f.overrides("nope", base)


def test_the_penalty_share_candidates_follow_the_rule(monkeypatch):
    from docirl.irl import methods

    monkeypatch.setattr(methods, "CHOICES", methods.Choices())  # before any adoption
    base = method_config("ours-stability", "hopper-medium-v2", get_budget("cpu")).learner
    p = tuning_plan.run_overrides("penalty_share=0.3", "hopper-medium-v2", get_budget("cpu"))["penalty"]
    assert (p.coef, p.tsr_coef) == (0.3 * base.reward.clamp, 0.3 * base.reward.clamp)
    # once ρ = 0.3 is adopted, its tuning run is today's Ours (no overrides) and the default's run undoes it
    monkeypatch.setattr(methods, "CHOICES", methods.Choices(penalty_share=0.3))
    assert tuning_plan.run_overrides("penalty_share=0.3", "hopper-medium-v2", get_budget("cpu")) is None
    p = tuning_plan.run_overrides("penalty_share=0.1", "hopper-medium-v2", get_budget("cpu"))["penalty"]
    assert (p.coef, p.tsr_coef) == (0.1 * base.reward.clamp, 0.1 * base.reward.clamp)
    monkeypatch.setattr(methods, "CHOICES", methods.Choices())
    assert tuning_plan.run_overrides("penalty_share=0", "hopper-medium-v2", get_budget("cpu"))["penalty"].coef == 0.0
    assert tuning_plan.run_overrides("bc_weight=0", "hopper-medium-v2", get_budget("cpu"))["sac"].bc_weight == 0.0
    assert tuning_plan.run_overrides("clare_critic=published", "hopper-medium-v2", get_budget("cpu"))["sac"].bootstrap == "done"
    assert tuning_plan.run_overrides("clare_reward_output=clamp", "hopper-medium-v2", get_budget("cpu"))["reward"].output == "clamp"


def test_tuning_cells_use_tuning_seeds_and_each_configuration_once():
    cells = tuning_plan.cells()
    assert {s for *_, s in cells} == set(TUNING_SEEDS)
    assert all(ds in tuning_plan.TUNING_DATASETS for _, _, ds, _ in cells)
    # the task rule is clamp on halfcheetah and sigmoid on hopper: one of the two candidates is that run
    hc = [v for v, m, ds, s in cells if m == "mlirl" and ds == "halfcheetah-medium-v2" and s == 100]
    assert "reward_output=clamp" not in hc and "reward_output=sigmoid" in hc
    assert len(cells) == len(set(cells))


def test_every_value_chosen_by_measurement_is_a_factor_or_listed_as_pending():
    named = " ".join(f.field for f in tuning_plan.FACTORS)
    for t in TUNED_VALUES:
        code = re.search(r"\(([\w.]+)", t.name).group(1)  # e.g. methods.DDM_BC_WEIGHT
        assert code in named, t.name
    assert tuning_plan.PENDING


def test_the_rule_waits_for_every_run_picks_the_best_mean_and_keeps_the_default_on_a_tie():
    assert tuning_plan.choose({"a": [1.0, 2.0], "b": [5.0]}, "a", 2) is None
    assert tuning_plan.choose({"a": [1.0, 2.0], "b": [5.0, 0.0]}, "a", 2) == "b"
    assert tuning_plan.choose({"a": [1.0, 2.0], "b": [2.0, 1.0]}, "a", 2) == "a"
    assert tuning_plan.choose({"a": [1.0, 2.0], "b": [2.0, 1.0]}, "b", 2) == "b"
    assert tuning_plan.normalised_return(50.0, {"random policy": 0.0, "expert": 200.0}) == 25.0


def test_a_control_is_never_chosen_and_is_said_to_be_above_the_choice_only_with_every_run():
    f = tuning_plan.factor("penalty_share")
    assert f.controls == ("0",) and f.adoptable() == ("0.1", "0.3")
    assert tuning_plan._control_verdict([9.0, 9.0], [1.0, 1.0], 2) == "control (never chosen): above the choice"
    assert tuning_plan._control_verdict([1.0, 1.0], [1.0, 1.0], 2) == "control (never chosen): not above the choice"
    assert tuning_plan._control_verdict([9.0], [1.0, 1.0], 2) == "control (never chosen)"
    assert tuning_plan._control_verdict([9.0, 9.0], None, 2) == "control (never chosen)"
    with pytest.raises(ValueError, match="controls"):
        replace(f, controls=(f.default,))
    with pytest.raises(ValueError, match="controls"):
        replace(f, controls=("7",))
    with pytest.raises(ValueError, match="measured-only factor has no controls"):
        replace(f, selectable=False)


def test_a_reported_seed_is_refused():
    with pytest.raises(ValueError, match="reported seeds"):
        tuning_plan.tuning_table(get_budget("cpu"), seeds=(0, 100))


def test_the_table_and_frozen_read_the_runs(monkeypatch):
    """With fake records: the default wins on every factor -> frozen; one factor's other candidate
    ahead -> not frozen, naming it; a missing run -> no choice yet."""
    returns = {}

    def fake_record(variant, method, dataset, seed, *a, **k):
        r = returns.get(variant, 100.0)
        return None if r is None else {"result": {"summary": {"final_return_mean": r}}}

    from docirl.irl import methods

    monkeypatch.setattr(methods, "CHOICES", methods.Choices())  # nothing adopted yet
    monkeypatch.setattr(tuning_plan, "run_record", fake_record)
    refs = {ds: {"random policy": 0.0, "expert": 1000.0} for ds in tuning_plan.TUNING_DATASETS}
    monkeypatch.setattr(tuning_plan, "tuning_table", lambda *a, _t=tuning_plan.tuning_table, **k: _t(*a, references=refs, **k))
    monkeypatch.setattr("docirl.experiments.runs.load_run_data", lambda *a: (None, None))
    for f in tuning_plan.FACTORS:
        returns[tuning_plan.variant(f.name, f.default)] = 500.0
    assert tuning_plan.frozen(get_budget("cpu")) == (True, "")
    returns["penalty_share=0"] = 900.0  # a control ahead is shown, never chosen
    assert tuning_plan.frozen(get_budget("cpu")) == (True, "")
    control = tuning_plan.tuning_table(get_budget("cpu")).set_index(["factor", "candidate"]).loc[("penalty_share", "0")]
    assert control["chosen"] == "control (never chosen): above the choice"
    returns["penalty_share=0"] = None  # a control's missing runs hold no choice back
    assert tuning_plan.frozen(get_budget("cpu")) == (True, "")
    control = tuning_plan.tuning_table(get_budget("cpu")).set_index(["factor", "candidate"]).loc[("penalty_share", "0")]
    assert control["chosen"] == "control (never chosen)"
    returns["penalty_share=0"] = 100.0
    returns["penalty_share=0.3"] = 900.0
    ok, why = tuning_plan.frozen(get_budget("cpu"))
    assert not ok and "penalty_share=0.3" in why
    table = tuning_plan.tuning_table(get_budget("cpu"))
    assert isinstance(table, pd.DataFrame) and (table["factor"] == "(not tuned)").sum() == len(tuning_plan.PENDING)
    chosen = table[table["chosen"] == "chosen"]
    assert set(chosen["factor"]) == {f.name for f in tuning_plan.FACTORS if f.selectable}
    measured = table[table["chosen"] == "measured only"]
    assert set(measured["factor"]) == {f.name for f in tuning_plan.FACTORS + tuning_plan.REFERENCES
                                       if not f.selectable} == {"clare_critic", "clare_reward_steps", "reference"}
    monkeypatch.setattr(methods, "CHOICES", methods.Choices(penalty_share=0.3))  # the choice adopted
    assert tuning_plan.frozen(get_budget("cpu")) == (True, "")
    monkeypatch.setattr(methods, "CHOICES", methods.Choices())
    returns["penalty_share=0.3"] = 100.0
    monkeypatch.setattr(methods, "CHOICES", methods.Choices(ddm_bc_weight=0.0))  # adopted, not chosen
    ok, why = tuning_plan.frozen(get_budget("cpu"))
    assert not ok and "ddm_bc_weight=0.25" in why
    monkeypatch.setattr(methods, "CHOICES", methods.Choices())
    returns["clare_critic=published"] = 5000.0  # a labelled variant ahead is shown, never chosen
    assert tuning_plan.frozen(get_budget("cpu")) == (True, "")
    returns["reward_steps=5"] = None
    ok, why = tuning_plan.frozen(get_budget("cpu"))
    assert not ok and "reward_steps" in why


def test_the_tuning_page_lists_every_run_and_only_tuning_seeds(monkeypatch):
    """The page reads each cell's record: a recorded run shows its return and normalised score, a
    missing one says so; every seed on it is a tuning seed."""
    import pandas as pd

    from docirl.config import get_budget
    from docirl.tuning import plan

    b = get_budget("cpu")
    first = plan.cells(budget=b)[0]
    summary = {"final_return_mean": 150.0, "final_return_std": 5.0}
    monkeypatch.setattr(plan, "run_record", lambda name, method, ds, seed, *a, **k: (
        {"result": {"summary": summary}, "provenance": {"machine": {"cpu": "X"}}}
        if (name, method, ds, seed) == first else None))
    monkeypatch.setattr("docirl.experiments.runs.load_run_data", lambda *a, **k: (None, None))
    refs = {ds: {"random policy": 0.0, "expert": 300.0} for ds in plan.TUNING_DATASETS}
    runs = plan.tuning_runs(b, references=refs)
    assert len(runs) == len(plan.cells(budget=b)) and set(runs["seed"]) <= set(plan.TUNING_SEEDS)
    row = runs.iloc[0]
    assert (row["recorded"], row["final return"], row["normalised"]) == ("yes", 150.0, 50.0)
    assert (runs["recorded"] == "no").sum() == len(runs) - 1 and pd.isna(runs.iloc[1]["final return"])


@pytest.mark.parametrize("f", [f for f in tuning_plan.FACTORS if f.selectable], ids=lambda f: f.name)
def test_a_candidate_s_run_is_the_config_its_adoption_gives(f):
    """Each selectable factor's candidate, applied to the protocol's starting point, is the learner that
    ``method_config`` builds once the candidate is adopted into ``Choices``: what Tables II and III
    then run is what was tuned."""
    b = get_budget("cpu")
    assert f.choice and f.value(f.default) == getattr(tuning_plan.BASELINE, f.choice)
    for ds in tuning_plan.TUNING_DATASETS:
        base = tuning_plan.baseline_learner(f.method, ds, b)
        for c in f.candidates:
            adopted = replace(tuning_plan.BASELINE, **{f.choice: f.value(c)})
            assert replace(base, **(f.overrides(c, base) or {})) == method_config(f.method, ds, b, adopted).learner, c


def test_adopting_a_choice_changes_the_reported_configs_and_keeps_every_tuning_run_s(monkeypatch):
    from docirl.irl import methods

    b = get_budget("cpu")

    from docirl.tuning import learnability

    checks = [(v, m, ds, s) for ds, m, s in learnability.CELLS for v in (learnability.ROUND_ONE, learnability.ROUND_TWO)]

    def tuning_configs():  # every tuning run and both rounds of the learnability check
        return {cell: replace(method_config(m, ds, b).learner, **(tuning_plan.run_overrides(v, ds, b) or {}))
                for cell in tuning_plan.cells(budget=b) + checks for v, m, ds, _ in [cell]}

    before = tuning_configs()
    assert method_config("ours-stability", "hopper-medium-v2", b).learner.sac.bc_weight == 0.25
    monkeypatch.setattr(methods, "CHOICES", methods.Choices(ddm_bc_weight=0.0, reward_floor="none"))
    reported = method_config("ours-stability", "hopper-medium-v2", b).learner
    assert reported.sac.bc_weight == 0.0 and reported.penalty.reward_floor is None
    assert method_config("mlirl", "hopper-medium-v2", b).learner.sac.bc_weight == 0.0  # the ensemble has no BC term
    assert tuning_configs() == before
    # bc_weight=0 is today's SAC now; its run only undoes the adopted floor
    assert tuning_plan.run_overrides("bc_weight=0", "hopper-medium-v2", b) == {
        "penalty": tuning_plan.baseline_learner("ours-stability", "hopper-medium-v2", b).penalty}


def test_every_setting_chosen_by_measurement_is_a_choosable_factor():
    """``Choices`` holds every learner setting docirl chose by measurement, and each of its fields is
    re-chosen by exactly one selectable factor."""
    from dataclasses import fields

    from docirl.irl.methods import Choices

    chosen_by = [f.choice for f in tuning_plan.FACTORS if f.selectable]
    assert sorted(chosen_by) == sorted(x.name for x in fields(Choices))
    assert all(not f.choice for f in tuning_plan.FACTORS + tuning_plan.REFERENCES + tuning_plan.CHECKS
               if not f.selectable)


def test_against_cloning_compares_complete_distinct_candidates_with_the_bc_reference():
    import pandas as pd

    def row(factor, method, candidate, score, runs="6/6"):
        return {"factor": factor, "method": method, "candidate": candidate, "mean normalised return": score,
                "runs": runs}

    rows = [row("bc_weight", "ours-stability", "0.25", 30.0), row("penalty_share", "ours-stability", "0.1", 30.0),
            row("penalty_share", "ours-stability", "0.3", 55.0), row("reward_steps", "mlirl", "5", 70.0, "4/6"),
            row("reward_output", "mlirl", "sigmoid", 40.0), row("reference", "bc", "bc", 50.0),
            {"factor": "(not tuned)", "candidate": "why"}]
    text = tuning_plan.against_cloning(pd.DataFrame(rows))
    assert "ours-stability with penalty_share=0.3 (55)" in text  # the incomplete 70 is not a candidate yet
    assert "1 of 3 distinct complete IRL candidates" in text  # the shared default (30) counted once
    rows[5]["runs"] = "5/6"
    assert tuning_plan.against_cloning(pd.DataFrame(rows)) == ""  # the reference incomplete: no sentence
