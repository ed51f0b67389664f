"""Each dynamics model's config at a budget: the one place a budget's sizes reach a model.

Every function takes a resolved ``Budget`` and keyword overrides of the model config's fields, and
returns the concrete config the model class takes (``docirl.dynamics``).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from docirl.config import Budget, expect_budget
from docirl.dynamics.ddm import DDMConfig
from docirl.dynamics.ddm_seeds import DDMSeedsConfig
from docirl.dynamics.ensemble import EnsembleConfig
from docirl.dynamics.score_sde_model import ScoreSDEConfig


def _ema_decay(steps: int) -> float:
    return 0.99 if steps < 5000 else 0.999


def ddm_config_for(budget: Budget, **overrides: Any) -> DDMConfig:
    """The DDM config of a budget (``smoke``: a 64-wide net; ``cpu``/``paper``: App. F's 256).

    This is the one DDM every notebook and IRL run shares (cached per dataset and seed): Bayesian
    layers on (epistemic uncertainty, Eq. 7), Euler sampling with ``Budget.ddm_sampler_steps`` steps.
    The posterior's ``init_sigma`` 0.002, ``kl_weight`` 0.01 and ``prediction_weights``
    ``posterior_sample`` are the choice of ``docirl.tuning.bayes_tuning`` on a tuning seed: the most
    accurate Bayesian variant whose epistemic term rises off-data (docs/measurement-log.md#ddm-posterior;
    notebook 02 shows the measurement).
    """
    b = expect_budget(budget, "ddm_config_for")
    steps = b.dynamics_train_steps
    base = DDMConfig(hidden=b.ddm_hidden, emb_dim=b.ddm_emb_dim,
                     train_steps=steps, eval_every=max(1, steps // 20), ema_decay=_ema_decay(steps),
                     # the paper's DDM has Bayesian layers (Sec. III-B); few-step Euler for speed
                     bayesian=True, init_sigma=0.002, kl_weight=0.01, prediction_weights="posterior_sample",
                     sampler="euler", sampler_steps=b.ddm_sampler_steps)
    return replace(base, **overrides)


def ensemble_config_for(budget: Budget, **overrides: Any) -> EnsembleConfig:
    """The ensemble config of a budget: ``max_steps = budget.dynamics_train_steps``."""
    return replace(EnsembleConfig(max_steps=expect_budget(budget, "ensemble_config_for").dynamics_train_steps), **overrides)


def score_sde_config_for(budget: Budget, **overrides: Any) -> ScoreSDEConfig:
    """The score-SDE config of a budget: ``train_steps = budget.dynamics_train_steps``; the budget's
    network widths, sampler steps and evaluation rows, and a faster EMA below 5000 steps."""
    b = expect_budget(budget, "score_sde_config_for")
    steps = b.dynamics_train_steps
    base: dict[str, Any] = {"train_steps": steps, "eval_every": max(1, steps // 20), "ema_decay": _ema_decay(steps),
                            "hidden": b.score_sde_hidden, "emb_dim": b.score_sde_emb_dim,
                            "sampler_steps": b.score_sde_sampler_steps, "eval_rows": b.score_sde_eval_rows}
    return ScoreSDEConfig(**{**base, **overrides})


def ddm_seeds_config_for(budget: Budget, **overrides: Any) -> DDMSeedsConfig:
    """The budget's seed ensemble: ``members`` plain copies of the budget's DDM (``ddm_config_for``)."""
    return DDMSeedsConfig(member=ddm_config_for(budget, bayesian=False), **overrides)
