"""Model-based offline IRL: offline ML-IRL (and the paper's method on it), CLARE, their pieces.

* ``reward``: the reward net r(s, a; θ); ``penalty``: Eq. 8's δU + ηZ and the MOPO penalties;
* ``rollout``: branched model rollouts and the model buffer; ``base``: the shared loop;
* ``mlirl`` / ``clare``: the two learners; ``methods``: the named methods of Tables II-III.

Each method's config at a budget: ``docirl.paper.methods.method_config``; the dynamics models
they use are fitted once and cached by ``docirl.paper.store``.
"""

from docirl.irl.clare import CLARE, CLAREConfig, clare_reward_loss, clare_weights
from docirl.irl.methods import METHODS, build_learner, canonical_method, method_spec
from docirl.irl.mlirl import MLIRL, MLIRLConfig, mlirl_reward_loss
from docirl.irl.penalty import PenaltyConfig, penalty_terms
from docirl.irl.reward import RewardConfig, RewardNet

__all__ = ["CLARE", "CLAREConfig", "MLIRL", "MLIRLConfig", "PenaltyConfig", "RewardConfig", "RewardNet",
           "METHODS", "build_learner", "canonical_method", "clare_reward_loss", "clare_weights",
           "method_spec", "mlirl_reward_loss", "penalty_terms"]
