import math

import pytest
import torch

from docirl.irl.base import penalized_rewards
from docirl.irl import methods
from docirl.irl.methods import ddm_penalty_coefficients
from docirl.paper.methods import method_config
from docirl.irl.mlirl import MLIRL, MLIRLConfig
from docirl.irl.penalty import PenaltyConfig, floored_penalized_reward, penalty_terms
from docirl.irl.reward import RewardConfig
from docirl.rl.sac import SACConfig
from docirl.config import get_budget

UNC = {"mopo_max_std": torch.tensor([0.1, 0.4]), "ensemble_var": torch.tensor([0.04, 0.25]),
       "ensemble_std": torch.tensor([0.2, 0.5]), "aleatoric": torch.tensor([0.1, 0.3]),
       "epistemic": torch.tensor([0.05, 0.2]), "tsr_var": torch.tensor([0.0, 2.0])}


@pytest.mark.parametrize("kind,key", [("mopo_max_sigma", "mopo_max_std"), ("ensemble_var", "ensemble_var"),
                                      ("ensemble_std", "ensemble_std")])
def test_ensemble_penalty_is_lambda_times_its_term(kind, key):
    out = penalty_terms(UNC, PenaltyConfig(kind=kind, coef=3.0))
    torch.testing.assert_close(out["penalty"], 3.0 * UNC[key])
    torch.testing.assert_close(out["z"], torch.zeros(2))


def test_missing_key_error_lists_what_the_model_returned():
    with pytest.raises(KeyError, match="ensemble_std"):
        penalty_terms({"aleatoric": torch.ones(2)}, PenaltyConfig(kind="ensemble_std"))


def test_ddm_penalty_is_eq8_in_both_tsr_orientations():
    u = UNC["aleatoric"] + UNC["epistemic"]
    lit = penalty_terms(UNC, PenaltyConfig(kind="ddm", coef=2.0, tsr_coef=0.5, tsr="literal"))
    stab = penalty_terms(UNC, PenaltyConfig(kind="ddm", coef=2.0, tsr_coef=0.5, tsr="stability"))
    torch.testing.assert_close(lit["penalty"], 2.0 * u + 0.5 * torch.exp(-UNC["tsr_var"]))
    torch.testing.assert_close(stab["penalty"], 2.0 * u + 0.5 * (1 - torch.exp(-UNC["tsr_var"])))
    # literal Z punishes the stable (zero-variance) transition hardest; stability does the opposite
    assert lit["z"][0] == 1.0 and lit["z"][1] < lit["z"][0]
    assert stab["z"][0] == 0.0 and stab["z"][1] > stab["z"][0]
    scaled = penalty_terms(UNC, PenaltyConfig(kind="ddm", coef=2.0), u_scale=4.0)
    torch.testing.assert_close(scaled["penalty"], 2.0 * u / 4.0)


def test_invalid_penalty_configs_raise():
    with pytest.raises(ValueError, match="kind='ddm'"):
        PenaltyConfig(kind="ensemble_std", tsr_coef=1.0)
    with pytest.raises(ValueError, match="tsr"):
        PenaltyConfig(kind="ddm", tsr="inverse")
    assert not PenaltyConfig(kind="none").active


def test_penalty_lowers_the_critic_target_by_exactly_the_penalty(hopper_data, hopper_expert, drift_model):
    """Eq. 8: y = r_θ - δU - ηZ + γ(1-d)V(s'); the model transitions of a SAC batch carry their
    penalty, the real ones none."""
    cfg = MLIRLConfig(iterations=1, horizon=3, rollout_batch=20, sac_updates_per_iteration=1,
                      real_ratio=0.25, sac=SACConfig(hidden=(16, 16), batch_size=16),
                      penalty=PenaltyConfig(kind="ddm", coef=2.0, tsr_coef=1.0, tsr="literal"))
    learner = MLIRL(hopper_data, hopper_expert, drift_model, "hopper", cfg, seed=0)
    learner.rollout_phase()
    batch, penalty = learner.sac_batch()
    n_real = 4
    assert torch.all(penalty[:n_real] == 0) and torch.all(penalty[n_real:] > 0)
    r = learner.reward(batch["observations"], batch["actions"]).detach()
    torch.testing.assert_close(batch["rewards"], r - penalty)
    torch.testing.assert_close(penalized_rewards(learner.reward, batch["observations"], batch["actions"],
                                                 penalty), r - penalty)
    # the model penalties are the Eq. 8 terms at the stored (s, a)
    unc = drift_model.uncertainty(batch["observations"][n_real:], batch["actions"][n_real:])
    expect = 2.0 * (unc["aleatoric"] + unc["epistemic"]) + torch.exp(-unc["tsr_var"])
    torch.testing.assert_close(penalty[n_real:], expect)
    # critic targets with and without the penalty differ by exactly -penalty (same SAC noise)
    targets = []
    for rewards in (r, r - penalty):
        torch.manual_seed(5)
        targets.append(learner.sac.critic_target_values(rewards, batch["next_observations"], batch["terminals"]))
    torch.testing.assert_close(targets[1] - targets[0], -penalty)


def test_ours_uses_a_unit_free_ddm_penalty(hopper_data, hopper_expert, drift_model):
    mc = method_config("ours-literal", "hopper-medium-v2", get_budget("smoke"))
    assert mc.learner.penalty.kind == "ddm" and mc.learner.penalty.tsr == "literal"
    learner = MLIRL(hopper_data, hopper_expert, drift_model, "hopper", mc.learner, seed=0)
    learner.prepare()
    u = drift_model.uncertainty(hopper_data.observations, hopper_data.actions)
    expect = float((u["aleatoric"] + u["epistemic"]).mean())
    assert math.isclose(learner.u_scale, expect, rel_tol=1e-5)

    z = 1 - torch.exp(-u["tsr_var"])  # literal's complement: the literal Z is exp(-Var)
    assert math.isclose(learner.z_scale, float((1 - z).mean()), rel_tol=1e-5)


def test_z_scale_divides_the_tsr_term_only():
    cfg = PenaltyConfig(kind="ddm", coef=2.0, tsr_coef=0.5, tsr="stability")
    u = UNC["aleatoric"] + UNC["epistemic"]
    out = penalty_terms(UNC, cfg, u_scale=4.0, z_scale=0.25)
    torch.testing.assert_close(out["penalty"], 2.0 * u / 4.0 + 0.5 * (1 - torch.exp(-UNC["tsr_var"])) / 0.25)
    torch.testing.assert_close(out["z"], 1 - torch.exp(-UNC["tsr_var"]))  # returned unscaled
    with pytest.raises(ValueError, match="z_scale"):
        penalty_terms(UNC, cfg, z_scale=0.0)
    with pytest.raises(ValueError, match="z_scale"):
        PenaltyConfig(kind="ddm", z_scale="data_median")


def test_reward_floor_caps_the_penalty_and_never_raises_a_reward():
    r, p = torch.tensor([5.0, 0.5, -1.0, 0.2]), torch.tensor([1.0, 2.0, 1.0, 0.0])
    torch.testing.assert_close(floored_penalized_reward(r, p, None), r - p)
    # 5 - 1 stays; 0.5 - 2 stops at the floor 0; -1 (already below) is left at -1, not lowered or raised
    torch.testing.assert_close(floored_penalized_reward(r, p, 0.0), torch.tensor([4.0, 0.0, -1.0, 0.2]))


def test_floor_reaches_the_sac_batch_and_the_survival_diagnostics(hopper_data, hopper_expert, drift_model):
    cfg = MLIRLConfig(iterations=1, horizon=3, rollout_batch=20, sac_updates_per_iteration=1, real_ratio=0.25,
                      sac=SACConfig(hidden=(16, 16), batch_size=16),
                      penalty=PenaltyConfig(kind="ddm", coef=50.0, reward_floor=0.0),
                      reward=RewardConfig(hidden=(16, 16), output="sigmoid"))
    learner = MLIRL(hopper_data, hopper_expert, drift_model, "hopper", cfg, seed=0)
    stats = learner.rollout_phase()
    assert stats["penalized_negative_fraction"] > 0.5  # a huge δ: most model rewards would go negative
    assert stats["model_reward_mean"] > 0 and stats["penalized_reward_mean"] >= 0.0  # sigmoid reward, floor 0
    batch, penalty = learner.sac_batch()
    r = learner.reward(batch["observations"], batch["actions"]).detach()
    torch.testing.assert_close(batch["rewards"], torch.maximum(r - penalty, r.clamp(max=0.0)))
    assert bool((batch["rewards"] >= 0).all())


def test_penalty_rule_and_survival_guard_per_task():
    for name in ("ours", "mlirl+ddm", "mlirl", "clare+ddm+tsr"):
        hop = method_config(name, "hopper-medium-v2", get_budget("cpu")).learner.penalty
        cheetah = method_config(name, "halfcheetah-medium-v2", get_budget("cpu")).learner.penalty
        assert hop.reward_floor == methods.CHOICES.floor("hopper-medium-v2") and cheetah.reward_floor is None, name
        assert methods.Choices().floor("hopper-medium-v2") == 0.0  # the task rule: 0 on a terminating task
    ours = method_config("ours", "hopper-medium-v2", get_budget("cpu")).learner
    assert ddm_penalty_coefficients(ours.reward) == (1.0, 1.0)  # ρ = PENALTY_SHARE (0.1) of the bound 10
    share = methods.CHOICES.penalty_share  # the adopted ρ (the tuning rule's choice)
    delta, eta = ddm_penalty_coefficients(ours.reward, share=share)
    assert (ours.penalty.coef, ours.penalty.tsr_coef) == (delta, eta) == (10 * share, 10 * share)
    assert ours.penalty.u_scale == ours.penalty.z_scale == "data_mean"
    assert ddm_penalty_coefficients(ours.reward, share=0.2) == (2.0, 2.0)
    plain = method_config("mlirl+ddm", "hopper-medium-v2", get_budget("cpu")).learner.penalty
    assert plain.tsr_coef == 0.0 and plain.coef == delta  # the +TSR step of Table III adds η only
