"""The CLARE diagnosis: each suspect's measurement from a run record, the stated rules applied to them,
and the baseline's floor waiting for every tuning seed before it says met or not met."""

import json
from dataclasses import replace

import pandas as pd
import pytest

from docirl import claims
from docirl.config import get_budget
from docirl.tuning import clare_diagnosis as cd
from docirl.tuning import plan
from docirl.tuning.choices import TUNING_SEEDS


def record(q=10.0, reward=4.0, alpha=0.5, entropy=-2.0, bootstrap=None, output="sigmoid", r_model=4.0,
           r_expert=4.1, grad_q=1.0, grad_bc=5.0, terminal=(0.0, 0.004), ret=100.0, corr=(0.2, 0.1), sha="x"):
    sac = {"gamma": 0.99, **({"bootstrap": bootstrap} if bootstrap else {})}
    rounds = len(terminal)
    metrics = {"sac_q_mean": [1.0] * (rounds - 1) + [q], "sac_reward_mean": [reward] * rounds,
               "sac_alpha": [alpha] * rounds, "sac_entropy": [entropy] * rounds,
               "sac_grad_q": [grad_q] * rounds, "sac_grad_bc": [grad_bc] * rounds,
               "rollout_terminal_frac": list(terminal), "reward_model_mean": [None] * (rounds - 1) + [r_model],
               "reward_expert_mean": [None] * (rounds - 1) + [r_expert], "clare_z": [1.0] + [None] * (rounds - 1),
               "reward_corr_expert": [0.05, corr[0]]}
    summary = {"final_return_mean": ret, "final_return_std": 1.0, "final_reward_corr_expert": corr[0],
               "final_reward_corr_policy": corr[1]}
    return {"sha256": sha, "key": {"method_config": {"learner": {"sac": sac, "reward": {"output": output, "l2_coef": 1.0}}}},
            "result": {"metrics": metrics, "summary": summary, "reward_sample": {"rows": 3, "learned": [4.0, 4.1, 4.2]}}}


def test_soft_fixed_point_is_the_constant_reward_value_and_refuses_gamma_one():
    assert cd.soft_fixed_point(1.0, 0.5, -2.0, 0.9) == pytest.approx((1.0 - 1.0) / 0.1)
    assert cd.soft_fixed_point(2.0, 0.0, 0.0, 0.99) == pytest.approx(200.0)
    with pytest.raises(ValueError, match="gamma"):
        cd.soft_fixed_point(1.0, 0.0, 0.0, 1.0)


def test_run_measurements_reads_the_last_round_and_the_critic_kind():
    m = cd.run_measurements(record(q=2000.0, reward=4.0, alpha=0.5, entropy=-2.0))
    assert m["Q (last)"] == 2000.0 and m["Q* (fixed point)"] == pytest.approx((4.0 - 1.0) / 0.01)
    assert m["l2_pull"] == pytest.approx(2 * 1.0 * 1.0 * 4.0) and m["reward contrast"] == pytest.approx(0.1)
    assert m["max terminal share"] == 0.004 and m["critic"] == "1 - done"
    assert m["reward corr (expert), first evaluation"] == 0.05 and m["reward corr (expert)"] == 0.2
    one_step = cd.run_measurements(record(q=4.0, reward=4.0, bootstrap="done"))
    assert one_step["Q* (fixed point)"] == 4.0 and one_step["critic"] == "done"  # Q = r without a bootstrap


def _frame(rows):
    return pd.DataFrame([{"variant": v, "dataset": ds, "seed": s, "same run as": also, **cd.run_measurements(r)}
                         for v, ds, s, also, r in rows])


def test_the_suspects_rules_count_the_runs_that_meet_them():
    runs = _frame([
        ("clare_reward_output=task-rule", "hopper-medium-v2", 100, "", record(q=2000.0, grad_q=60.0, grad_bc=9.0)),
        ("clare_reward_output=clamp", "hopper-medium-v2", 100, "", record(q=0.1, reward=0.0, alpha=0.0, r_model=0.0,
                                                                         r_expert=0.9, terminal=(0.0, 0.02))),
        (cd.BC_VARIANT, "hopper-medium-v2", 100, "", record()),  # BC is not a CLARE run: left out of the suspects
    ])
    found = {(v["suspect"], v["variant"]): v["runs meeting it"] for v in cd.suspect_verdicts(runs)}
    assert {k for k, _ in found} == set(cd.VERDICT_RULES)
    assert found[("a1", "task-rule")] == "0 of 1" and found[("a1", "clamp")] == "1 of 1"  # 2000 >> (4 - 1) / 0.01
    assert found[("a2", "task-rule")] == "0 of 1" and found[("a2", "clamp")] == "1 of 1"  # BC 9 < Q 60; 5 > 1
    assert found[("b", "task-rule")] == "1 of 1" and found[("b", "clamp")] == "0 of 1"  # 2% terminal
    assert found[("c", "task-rule")] == "1 of 1" and found[("c", "clamp")] == "0 of 1"  # contrast 0.9 >= 0.5
    assert not any(v == "bc" for _, v in found)  # BC is not a CLARE run
    empty = cd.suspect_verdicts(pd.DataFrame())
    assert all("no CLARE" in v["runs meeting it"] for v in empty)


def test_the_floor_waits_for_every_tuning_seed_then_applies_its_checks():
    hop, hc = plan.TUNING_DATASETS
    rows = [("clare_reward_output=task-rule", hop, 100, "", record(ret=40.0, corr=(0.1, -0.3)))]
    first = {(c["variant"], c["dataset"], c["check"]): c for c in cd.floor_checks(_frame(rows))}
    assert all(c["verdict"] == "waiting" for c in first.values())
    assert first[("clare_reward_output=task-rule", hop, "reward corr (policy) > 0")]["value"] == -0.3
    rows = [(v, ds, s, also, record(ret=ret, corr=corr))
            for s in TUNING_SEEDS
            for v, ds, also, ret, corr in (
                ("clare_reward_output=task-rule", hop, "", 40.0, (0.1, -0.3)),
                ("clare_reward_output=clamp", hop, "", 800.0, (0.1, 0.05)),
                ("clare_reward_output=task-rule", hc, "clare_reward_output=clamp", 4000.0, (-0.8, -0.9)),
                (cd.BC_VARIANT, hop, "", 500.0, (None, None)))]
    found = {(c["variant"], c["dataset"], c["check"]): c["verdict"] for c in cd.floor_checks(_frame(rows))}
    assert found[("clare_reward_output=task-rule", hop, "final return >= BC's")] == "not met"
    assert found[("clare_reward_output=clamp", hop, "final return >= BC's")] == "met"
    assert found[("clare_reward_output=task-rule", hop, "reward corr (policy) > 0")] == "not met"
    assert found[("clare_reward_output=clamp", hop, "reward corr (policy) > 0")] == "met"
    # halfcheetah's task rule is clamp: the clamp candidate is read from the task-rule run ("same run as")
    assert found[("clare_reward_output=clamp", hc, "reward corr (expert) > 0")] == "not met"
    assert "not met: " in cd.floor_summary(cd.floor_checks(_frame(rows)))


def test_the_bc_reference_runs_on_tuning_seeds_only_and_never_holds_the_tables_back():
    ref = [c for c in plan.cells() if c[0] == cd.BC_VARIANT]
    assert {(ds, s) for _, _, ds, s in ref} == {(ds, s) for ds in plan.TUNING_DATASETS for s in TUNING_SEEDS}
    assert all(m == "bc" for _, m, _, _ in ref) and not plan.factor("reference").selectable
    assert plan.run_overrides(cd.BC_VARIANT, "hopper-medium-v2", get_budget("cpu")) is None
    assert cd.has_tuning_grid(get_budget("cpu")) and not cd.has_tuning_grid(replace(get_budget("cpu"), seeds=TUNING_SEEDS))


def test_the_claims_page_names_the_floor_only_when_the_diagnosis_exists(tmp_path):
    assert claims.baseline_lines(str(tmp_path)) == []
    (tmp_path / "clare-diagnosis.json").write_text(json.dumps({"floor": [], "suspects": [], "summary": "0 met, 1 not met"}))
    lines = claims.baseline_lines(str(tmp_path))
    assert "0 met, 1 not met" in lines[0] and "clare-diagnosis.md" in lines[0] and len(lines) == 2
    (tmp_path / "clare-diagnosis.json").write_text(json.dumps({"floor": [], "suspects": [], "summary": "0 met",
                                                               "finding": "**The reported CLARE** ..."}))
    assert claims.baseline_lines(str(tmp_path))[2] == "**The reported CLARE** ..."
    (tmp_path / "clare-diagnosis.json").write_text("{")
    with pytest.raises(Exception, match="clare-diagnosis.json"):
        claims.baseline_lines(str(tmp_path))


def _found(rows):
    runs = _frame(rows)
    return {"runs": runs, "floor": cd.floor_checks(runs), "suspects": cd.suspect_verdicts(runs)}


def test_the_finding_names_the_suspects_every_reported_run_meets_and_concludes_only_by_its_rule():
    hop, hc = plan.TUNING_DATASETS
    clamp = "clare_reward_output=clamp"
    still = [(v, ds, s, also, record(ret=ret, corr=corr, r_model=0.0, r_expert=0.01, grad_bc=5.0 if s < 102 else 0.5))
             for s in TUNING_SEEDS
             for v, ds, also, ret, corr in (
                 (clamp, hop, "", 300.0, (0.1, -0.05)),
                 ("clare_reward_output=task-rule", hc, clamp, 4000.0, (-0.8, -0.9)),
                 (cd.BC_VARIANT, hop, "", 1000.0, (None, None)))]
    text = cd.finding(_found(still), clamp)
    assert "**not met**" in text and "hopper: final return >= BC's" in text
    assert "c: expert-minus-model contrast below 0.5 in all 6 runs" in text  # the shared halfcheetah runs count
    assert "a2 in 4 of 6" in text  # seed 102's BC gradient is below Q's: a2 is not named as holding
    assert "measures CLARE's policy learner" in text
    moving = [(v, ds, s, also, record(ret=ret, corr=(0.3, 0.2), r_model=0.0, r_expert=0.9))
              for v, ds, s, also, _, ret, _ in [(*r[:4], None, 2000.0 if r[0] == clamp else 1000.0, None) for r in still]]
    text = cd.finding(_found(moving), clamp)
    assert "**met**" in text and "contrast below" not in text and "policy learner" not in text
    assert cd.finding(_found(still[:1]), clamp).count("**waiting**") == 1
    assert "No tuning run" in cd.finding({"runs": pd.DataFrame(), "floor": [], "suspects": []}, clamp)
