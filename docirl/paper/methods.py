"""Each named method's config (``docirl.irl.methods``) on one dataset at one budget.

The budget's ``IRLSizes`` (``docirl.config``) give the inner loop's sizes (``_scale``); the dataset's
public settings (``docirl.irl.dataset_settings``) its horizon, penalty and iterations; the method's
spec its learner, model and conservative terms. See ``docirl.irl.methods`` for the table of methods
and the rules (reward output, reward floor, δ and η) applied here.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Optional

from docirl.config import Budget, expect_budget
from docirl.irl.bc import BCConfig
from docirl.irl.clare import CLAREConfig
from docirl.irl.dataset_settings import clare_u0, mlirl_setting
from docirl.irl import methods as _methods
from docirl.irl.methods import Choices, MethodConfig, ddm_penalty_coefficients, method_spec
from docirl.irl.mlirl import MLIRLConfig
from docirl.irl.penalty import PenaltyConfig
from docirl.irl.reward import RewardConfig
from docirl.rl.sac import SACConfig


def _scale(b: Budget, horizon: int) -> dict[str, Any]:
    """Budget-dependent sizes shared by every method (``Budget.irl``)."""
    z = b.irl
    if z is None:
        raise ValueError(f"budget {b.name!r} has no IRL sizes (Budget.irl)")
    h = z.horizon(horizon)
    return dict(horizon=h, rollout_batch=z.rollout_batch(h), sac_updates=z.sac_updates, sac_hidden=z.sac_hidden,
                sac_batch=z.sac_batch, reward_hidden=z.reward_hidden, reward_batch=z.reward_batch,
                unc=dict(zip("KM", z.uncertainty_samples)), weight_unc=dict(zip("KM", z.weight_uncertainty_samples)))




def method_config(name: str, dataset: str, budget: Budget, choices: Optional[Choices] = None) -> MethodConfig:
    """The configs of method ``name`` (``docirl.irl.methods.METHODS``) on ``dataset`` at ``budget``, with
    the settings chosen by measurement from ``choices`` (default ``docirl.irl.methods.CHOICES``, the
    adopted ones; the tuning protocol passes its starting point)."""
    spec, b = method_spec(name), expect_budget(budget, "method_config")
    ch = _methods.CHOICES if choices is None else choices
    if spec.learner == "bc":  # as many actor steps as ML-IRL's SAC, the same actor
        s = _scale(b, 5)
        return MethodConfig(spec, BCConfig(iterations=b.irl_iterations, updates_per_iteration=s["sac_updates"],
                                           hidden=s["sac_hidden"], batch_size=s["sac_batch"]), {})
    h, lam, kind, paper_iters = mlirl_setting(dataset)
    # ML-IRL: the public configs' iterations (2000 for walker2d) scaled by the budget; CLARE: the
    # budget's rounds, split into its 10 outer iterations (``docirl.irl.clare``)
    iterations = max(1, round(b.irl_iterations * (paper_iters if spec.learner == "mlirl" else 1000) / 1000))
    s = _scale(b, h if spec.learner == "mlirl" else 5)
    ddm = spec.model_kind in ("ddm", "ddm_seeds")
    unc_kwargs = dict(s["unc"]) if ddm else {}
    sac_common = dict(hidden=s["sac_hidden"], batch_size=s["sac_batch"])
    common = dict(iterations=iterations, horizon=s["horizon"], rollout_batch=s["rollout_batch"],
                  sac_updates_per_iteration=s["sac_updates"], uncertainty_kwargs=unc_kwargs)
    floor = ch.floor(dataset)
    if spec.learner == "mlirl":
        reward = RewardConfig(hidden=s["reward_hidden"], output=ch.output(dataset))
        if spec.name in _methods.NO_PENALTY_CONTROLS:  # the controls of the penalty: the model's rollouts, nothing subtracted
            penalty = PenaltyConfig(kind="none", coef=0.0, reward_floor=floor)
        elif ddm:
            delta, eta = ddm_penalty_coefficients(reward, ch.penalty_share)
            penalty = PenaltyConfig(kind="ddm", coef=delta, tsr_coef=eta if spec.tsr else 0.0,
                                    tsr=spec.tsr or "stability", u_keys=spec.u_keys, u_scale="data_mean",
                                    z_scale="data_mean" if spec.tsr else "none", reward_floor=floor)
        else:
            penalty = PenaltyConfig(kind=kind, coef=lam, reward_floor=floor)
        learner = MLIRLConfig(**common, penalty=penalty, reward=reward, reward_updates_per_iteration=ch.mlirl_reward_steps,
                              sac=SACConfig(**sac_common, target_entropy_scale=0.5,
                                            bc_weight=ch.ddm_bc_weight if ddm or spec.name in _methods.ENSEMBLE_BC_CONTROLS else 0.0),
                              agent_trajectory_length=b.expert_trajectory_length)
    else:
        base = CLAREConfig()
        penalty = PenaltyConfig(kind="none")
        if spec.tsr:
            _, eta = ddm_penalty_coefficients(base.reward, ch.penalty_share)
            penalty = PenaltyConfig(kind="ddm", coef=0.0, tsr_coef=eta, tsr=spec.tsr, z_scale="data_mean",
                                    reward_floor=floor)
        learner = CLAREConfig(
            **common, penalty=penalty,
            reward=replace(base.reward, hidden=b.irl.clare_reward_hidden or base.reward.hidden,
                           output=ch.output(dataset, clare=True)),
            reward_batch_size=s["reward_batch"],
            sac=replace(base.sac, **sac_common),
            weight_uncertainty=PenaltyConfig(kind="ddm" if ddm else "mopo_max_sigma"),
            weight_uncertainty_kwargs=dict(s["weight_unc"]) if ddm else {},
            u0=clare_u0(dataset))
    # The DDM is the budget's shared one (``ddm_config_for``: Bayesian, few-step Euler), so the
    # model cached by notebook 02 is the model the IRL runs use.
    overrides: dict = {}
    return MethodConfig(spec, learner, overrides)


def run_identity(mc: MethodConfig) -> str:
    """What a run of ``mc`` computes, without the method's name: its learner and model kinds, the model's
    overrides and the learner config, where a penalty that computes nothing (``PenaltyConfig.active``
    false: kind ``none`` or δ = η = 0) is written as ``PenaltyConfig(kind="none")``, since its other
    fields (coefficients, scales, orientation, reward floor) then change no training step and no return.
    They may still change an evaluation diagnostic: ``docirl.measure.diagnostics`` logs ``diag_u_*`` for a
    penalty of kind ``ddm`` even at δ = η = 0, on a generator of its own. Two methods with one identity
    are one method under two names."""
    learner = mc.learner
    penalty = getattr(learner, "penalty", None)
    if penalty is not None and not penalty.active:
        learner = replace(learner, penalty=PenaltyConfig(kind="none"))
    return repr((mc.spec.learner, mc.spec.model_kind, learner, sorted(mc.dynamics_overrides.items())))


def identical_methods(names, dataset: str, budget: Budget,
                      choices: Optional[Choices] = None) -> list[tuple[str, str]]:
    """Pairs of ``names`` (in order, each pair once) whose configs on ``dataset`` at ``budget`` under
    ``choices`` (default the adopted ``CHOICES``) are the same run (``run_identity``): e.g. Ours with
    ρ = 0 is the "no penalty" control, ``mlirl+bc`` with a BC weight of 0 is ``mlirl``."""
    seen: dict[str, str] = {}
    pairs = []
    for name in dict.fromkeys(names):
        ident = run_identity(method_config(name, dataset, budget, choices))
        if ident in seen:
            pairs.append((seen[ident], name))
        else:
            seen[ident] = name
    return pairs
