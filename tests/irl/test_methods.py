import math
from dataclasses import replace

import pytest

from docirl.irl.clare import CLAREConfig
from docirl.irl.methods import ALIASES, METHODS, canonical_method
from docirl.paper.methods import method_config
from docirl.paper.store import method_key
from docirl.irl.mlirl import MLIRLConfig
from docirl.experiments.runs import run_experiment
from docirl.config import get_budget


def test_names_aliases_and_unknown_names():
    assert set(METHODS) == {"bc", "mlirl", "mlirl+bc", "mlirl+bc-nopenalty", "clare", "mlirl+ddm", "mlirl+ddm-nopenalty", "clare+ddm", "ours-stability",
                            "ours-literal", "ours-seeds", "ours-seeds-epistemic", "clare+ddm+tsr-stability", "clare+ddm+tsr-literal"}
    assert canonical_method("ours") == "ours-stability" and ALIASES["clare+ddm+tsr"] == "clare+ddm+tsr-stability"
    with pytest.raises(KeyError, match="expected one of"):
        canonical_method("gail")


def test_per_dataset_settings_come_from_the_public_mlirl_configs():
    mc = method_config("mlirl", "hopper-medium-v2", get_budget("paper"))
    assert isinstance(mc.learner, MLIRLConfig)
    p = mc.learner.penalty
    assert (mc.learner.horizon, p.coef, p.kind) == (43, 37.28, "ensemble_std")
    assert mc.learner.rollout_batch == 50_000 and mc.learner.sac_updates_per_iteration == 1000
    assert mc.learner.sac.hidden == (256, 256, 256) and mc.learner.sac.target_entropy_scale == 0.5
    assert method_config("mlirl", "walker2d-medium-v2", get_budget("paper")).learner.iterations == 2000
    hc = method_config("mlirl", "halfcheetah-medium-v2", get_budget("cpu")).learner
    assert (hc.horizon, hc.penalty.kind, hc.penalty.coef) == (6, "ensemble_var", 5.92)
    assert hc.rollout_batch * hc.horizon >= 5_000 and hc.iterations == 100


def test_ddm_methods_and_clare_variants():
    ours = method_config("ours-literal", "hopper-medium-v2", get_budget("cpu"))
    assert ours.spec.model_kind == "ddm" and ours.dynamics_overrides == {}
    from docirl.paper.model_configs import ddm_config_for
    assert ddm_config_for(get_budget("cpu")).bayesian is True  # the shared DDM carries epistemic uncertainty
    assert ours.learner.penalty.tsr == "literal" and ours.learner.penalty.tsr_coef > 0
    assert method_config("mlirl+ddm", "hopper-medium-v2", get_budget("cpu")).learner.penalty.tsr_coef == 0
    # BC (docirl's addition) for ML-IRL's SAC exactly when its model is the DDM
    for name in ("mlirl+ddm", "ours-stability", "ours-literal"):
        assert method_config(name, "halfcheetah-medium-v2", get_budget("cpu")).learner.sac.bc_weight == 0.25, name
    assert method_config("mlirl", "halfcheetah-medium-v2", get_budget("cpu")).learner.sac.bc_weight == 0
    # the control: the ensemble ML-IRL with the same BC term and nothing else changed
    base, control = (method_config(m, "halfcheetah-medium-v2", get_budget("cpu")) for m in ("mlirl", "mlirl+bc"))
    assert control.spec.model_kind == "ensemble" and control.learner.sac.bc_weight == 0.25
    assert replace(control.learner, sac=base.learner.sac) == base.learner
    from docirl.experiments.report import TABLE2_METHODS, TABLE3_ROWS
    for labels in (TABLE2_METHODS, TABLE3_ROWS):  # every ML-IRL label with docirl's BC term says so
        for label, m in labels.items():  # (CLARE's BC term is CLARE's own)
            mc = method_config(m, "hopper-medium-v2", get_budget("cpu"))
            if mc.spec.learner == "mlirl":
                assert ("BC" in label) == (mc.learner.sac.bc_weight > 0), label
    clare = method_config("clare", "halfcheetah-medium-v2", get_budget("cpu")).learner
    assert isinstance(clare, CLAREConfig) and clare.u0 == 0.1 and clare.sac.bc_weight == 0.25
    assert clare.start_states == "expert" and clare.horizon == 5 and clare.penalty.kind == "none"
    seeds = method_config("ours-seeds", "hopper-medium-v2", get_budget("cpu"))  # the variant differs from Ours in its model only
    assert seeds.spec.model_kind == "ddm_seeds"
    assert seeds.learner == method_config("ours-stability", "hopper-medium-v2", get_budget("cpu")).learner
    epi = method_config("ours-seeds-epistemic", "hopper-medium-v2", get_budget("cpu"))  # ... and this one in U's terms only
    assert epi.learner.penalty.u_keys == ("epistemic",) and seeds.learner.penalty.u_keys == ("aleatoric", "epistemic")
    assert replace(epi.learner, penalty=seeds.learner.penalty) == seeds.learner
    # Eq. 8's U leaves the run key as it was before u_keys existed (cached runs stay valid); the variant's differs
    assert "u_keys" not in method_key(seeds)["spec"] and method_key(epi)["spec"]["u_keys"] == ("epistemic",)
    tsr = method_config("clare+ddm+tsr-stability", "hopper-medium-v2", get_budget("cpu")).learner
    assert tsr.penalty.kind == "ddm" and tsr.penalty.coef == 0 and tsr.weight_uncertainty.kind == "ddm"


@pytest.mark.parametrize("dataset", ["hopper-medium-v2", "walker2d-medium-v2"])
def test_clare_keeps_its_published_schedule_at_every_budget(dataset):
    """10 outer iterations x 5 reward steps = 50 reward steps (not ML-IRL's one per iteration), the
    first outer iteration short, and the same SAC updates as the budget's ML-IRL round count."""
    from docirl.irl.clare import outer_iteration_ends

    for budget in ("cpu", "paper"):
        clare = method_config("clare", dataset, get_budget(budget)).learner
        b_iters = {"cpu": 100, "paper": 1000}[budget]
        assert clare.iterations == b_iters and clare.outer_iterations == 10
        ends = outer_iteration_ends(clare.iterations, clare.outer_iterations, clare.first_outer_epochs,
                                    clare.later_outer_epochs)
        assert len(ends) * clare.reward_updates_per_iteration == 50
        assert ends[0] < ends[1] - ends[0]  # the short first outer iteration
        assert clare.diverse_tuples is None and clare.weight_uncertainty_kwargs == {}
        ddm = method_config("clare+ddm", dataset, get_budget(budget)).learner
        assert ddm.weight_uncertainty_kwargs == {"K": 8, "M": 8}
        assert ddm.uncertainty_kwargs["K"] < 8  # the rollouts keep the cheap estimate


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_method_runs_end_to_end_on_the_smoke_budget(method, tmp_path, hopper_data, hopper_expert,
                                                          ensemble_model, ddm_model, ddm_seeds_model):
    """Two iterations with the REAL tiny EnsembleDynamics / Bayesian DDM / seed ensemble, evaluation in Hopper-v5."""
    model = {"ddm": ddm_model, "ensemble": ensemble_model, "ddm_seeds": ddm_seeds_model,
             "none": None}[METHODS[method].model_kind]
    summary = run_experiment(method, "hopper-medium-v2", "smoke", 0, str(tmp_path), dynamics=model,
                             progress=False, data=hopper_data, expert=hopper_expert, eval_every=2, eval_episodes=1)
    assert summary["iterations"] == 2 and math.isfinite(summary["final_return_mean"])
    assert math.isfinite(summary["total_time_sac"])
    assert summary["total_time_rollout"] > 0 or METHODS[method].model_kind == "none"  # BC rolls nothing out


def test_task_rule_reward_output_is_nonnegative_only_where_episodes_terminate(monkeypatch):
    from docirl.irl import methods

    monkeypatch.setattr(methods, "CHOICES", methods.Choices())  # the tuning's starting point: the task rule
    for method in ("mlirl", "clare", "ours"):
        assert method_config(method, "hopper-medium-v2", get_budget("cpu")).learner.reward.output == "sigmoid"
        assert method_config(method, "halfcheetah-medium-v2", get_budget("cpu")).learner.reward.output == "clamp"


def test_adopted_reward_outputs_reach_each_family_separately(monkeypatch):
    """``Choices.reward_output`` sets the ML-IRL family's output on every task, ``clare_reward_output``
    CLARE's, and neither leaks into the other."""
    from docirl.irl import methods

    monkeypatch.setattr(methods, "CHOICES", methods.Choices(reward_output="sigmoid", clare_reward_output="clamp"))
    for dataset in ("hopper-medium-v2", "halfcheetah-medium-v2"):
        for method in ("mlirl", "mlirl+bc", "mlirl+ddm-nopenalty", "ours"):
            assert method_config(method, dataset, get_budget("cpu")).learner.reward.output == "sigmoid", (method, dataset)
        assert method_config("clare", dataset, get_budget("cpu")).learner.reward.output == "clamp", dataset


def test_config_dict_names_precisions_only_when_not_fp32():
    """fp32 SAC and reward keep the cache key runs had before the precision option; bf16 gets its own."""
    from dataclasses import replace

    mc = method_config("mlirl", "hopper-medium-v2", get_budget("cpu"))
    assert mc.learner.sac.precision == "fp32" and "precision" not in method_key(mc)["learner"]["sac"]
    bf16 = replace(mc, learner=replace(mc.learner, sac=replace(mc.learner.sac, precision="bf16")))
    assert method_key(bf16)["learner"]["sac"]["precision"] == "bf16"
    assert method_key(mc)["learner"]["sac"] == {k: v for k, v in method_key(bf16)["learner"]["sac"].items()
                                              if k != "precision"}
    assert "precision" in mc.learner.sac.__dataclass_fields__  # the dict drops it, the config has it
    assert mc.learner.reward.precision == "fp32" and "precision" not in method_key(mc)["learner"]["reward"]
    r16 = replace(mc, learner=replace(mc.learner, reward=replace(mc.learner.reward, precision="bf16")))
    assert method_key(r16)["learner"]["reward"]["precision"] == "bf16"


@pytest.mark.parametrize("dataset", ["hopper-medium-v2", "halfcheetah-medium-v2"])
def test_the_no_penalty_control_is_ours_without_u_and_z(dataset):
    """Ours -> its control changes the penalty alone: the same DDM, BC term, reward, SAC and rollouts."""
    ours = method_config("ours-stability", dataset, get_budget("cpu"))
    control = method_config("mlirl+ddm-nopenalty", dataset, get_budget("cpu"))
    assert control.spec.model_kind == ours.spec.model_kind == "ddm"
    assert not control.learner.penalty.active and ours.learner.penalty.active
    assert control.learner.penalty.reward_floor == ours.learner.penalty.reward_floor
    same = {k: v for k, v in vars(ours.learner).items() if k not in ("penalty", "uncertainty_kwargs")}
    assert same == {k: v for k, v in vars(control.learner).items() if k not in ("penalty", "uncertainty_kwargs")}
    assert control.learner.sac.bc_weight == ours.learner.sac.bc_weight > 0


@pytest.mark.parametrize("dataset", ["hopper-medium-v2", "halfcheetah-medium-v2"])
def test_the_ensemble_no_penalty_control_sits_one_change_from_each_neighbour(dataset):
    """mlirl+bc -> mlirl+bc-nopenalty removes the ensemble's λ u and nothing else; mlirl+bc-nopenalty ->
    mlirl+ddm-nopenalty swaps the model (and the DDM's sampler settings) and nothing else."""
    b = get_budget("cpu")
    with_pen, control, ddm = (method_config(m, dataset, b) for m in ("mlirl+bc", "mlirl+bc-nopenalty",
                                                                     "mlirl+ddm-nopenalty"))
    assert with_pen.learner.penalty.active and not control.learner.penalty.active
    assert replace(control.learner, penalty=with_pen.learner.penalty) == with_pen.learner
    assert (control.spec.model_kind, ddm.spec.model_kind) == ("ensemble", "ddm")
    assert replace(ddm.learner, uncertainty_kwargs={}) == control.learner
    assert control.learner.sac.bc_weight == ddm.learner.sac.bc_weight > 0


def test_a_choice_that_turns_a_row_into_its_control_makes_two_methods_one_run():
    """``identical_methods``: none among Tables II-III today; ρ = 0 makes Ours (and every penalised DDM
    row) its no-penalty control, a BC weight of 0 makes ``mlirl+bc`` plain ``mlirl``; a changed setting
    that matters (another reward output) is not mistaken for one."""
    from docirl.irl.methods import TABLE2_METHODS, TABLE3_ROWS, Choices
    from docirl.paper.methods import identical_methods, run_identity

    b = get_budget("cpu")
    names = list(TABLE2_METHODS.values()) + list(TABLE3_ROWS.values())
    for ds in ("hopper-medium-v2", "halfcheetah-medium-v2"):
        assert identical_methods(names, ds, b) == []
        assert identical_methods(names, ds, b, Choices(penalty_share=0.0)) == [
            ("mlirl+ddm-nopenalty", "ours-stability"), ("mlirl+ddm-nopenalty", "ours-literal"),
            ("mlirl+ddm-nopenalty", "mlirl+ddm"), ("clare+ddm", "clare+ddm+tsr-stability"),
            ("clare+ddm", "clare+ddm+tsr-literal")]  # not Ours-E: its model is another (3 DDMs)
        assert identical_methods(names, ds, b, Choices(ddm_bc_weight=0.0)) == [("mlirl", "mlirl+bc")]
    ours = method_config("ours-stability", "hopper-medium-v2", b, Choices(penalty_share=0.0))
    other_output = replace(ours, learner=replace(ours.learner, reward=replace(ours.learner.reward, output="clamp")))
    assert run_identity(other_output) != run_identity(ours)
