import math

import pytest
import torch

from docirl.irl.base import penalized_rewards
from docirl.irl.methods import method_config
from docirl.irl.mlirl import MLIRL, MLIRLConfig
from docirl.irl.penalty import PenaltyConfig, penalty_terms
from docirl.rl.sac import SACConfig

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
    mc = method_config("ours-literal", "hopper-medium-v2", "smoke")
    assert mc.learner.penalty.kind == "ddm" and mc.learner.penalty.tsr == "literal"
    learner = MLIRL(hopper_data, hopper_expert, drift_model, "hopper", mc.learner, seed=0)
    learner.prepare()
    u = drift_model.uncertainty(hopper_data.observations, hopper_data.actions)
    expect = float((u["aleatoric"] + u["epistemic"]).mean())
    assert math.isclose(learner.u_scale, expect, rel_tol=1e-5)
