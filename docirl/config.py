"""Budgets: the scale of everything, defined once (the README's "Budgets" table).

``smoke`` is what tests and nbval run (seconds to a minute per notebook); ``cpu`` is the default
of ``make paper``, sized for a 2-core machine; ``paper`` is the paper's
scale, meant for a GPU. The paper layer (``docirl.paper``) turns a budget into each model's and
method's concrete config with a small function (e.g. ``docirl.paper.model_configs.ddm_config_for``)
that reads the sizes from the budget's fields: no code branches on a budget's name. A name is
resolved (``get_budget``) only at the entry points; everything below them takes the ``Budget``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from docirl.dataset_names import ALL_DATASETS

EXPERIMENTS = ("irl", "dynamics", "ablation", "comparison")
"""What a notebook runs, for its default datasets and seeds (``Budget.default_datasets``)."""


@dataclass(frozen=True)
class IRLSizes:
    """The budget-dependent sizes of every IRL method's inner loop (``docirl.irl.methods``)."""

    sac_updates: int
    """SAC gradient steps per IRL iteration."""
    sac_hidden: tuple[int, ...]
    """Hidden widths of SAC's actor and critics."""
    sac_batch: int
    """SAC minibatch size."""
    reward_hidden: tuple[int, ...]
    """Hidden widths of ML-IRL's reward net."""
    reward_batch: int
    """CLARE's reward minibatch size."""
    uncertainty_samples: tuple[int, int]
    """(K posterior weight samples, M sampler runs) of the DDM's penalty U (Eq. 7)."""
    weight_uncertainty_samples: tuple[int, int]
    """(K, M) of the DDM's uncertainty in CLARE's data weights."""
    rollout_transitions: int = 0
    """Model transitions per iteration: ``rollout_transitions / horizon`` start states."""
    rollout_round_up: bool = True
    """Round that quotient up (else down, at least 1)."""
    rollout_starts: Optional[int] = None
    """Start states per iteration whatever the horizon (overrides ``rollout_transitions``)."""
    horizon_cap: Optional[int] = None
    """Longest model-rollout horizon (None: the method's own)."""
    clare_reward_hidden: Optional[tuple[int, ...]] = None
    """Hidden widths of CLARE's reward net (None: CLARE's own, ``CLAREConfig``)."""

    def horizon(self, horizon: int) -> int:
        """The rollout horizon used for a method whose own is ``horizon``."""
        return horizon if self.horizon_cap is None else min(horizon, self.horizon_cap)

    def rollout_batch(self, horizon: int) -> int:
        """Start states of the model rollouts per iteration at rollout horizon ``horizon``."""
        if self.rollout_starts is not None:
            return self.rollout_starts
        if self.rollout_round_up:
            return math.ceil(self.rollout_transitions / horizon)
        return max(1, self.rollout_transitions // horizon)


@dataclass(frozen=True)
class Budget:
    """One row of the budget table."""

    name: str
    """``smoke``, ``cpu`` or ``paper``."""
    dataset_transitions: int
    """Transitions of a built-in medium or expert dataset (medium-expert holds twice as many)."""
    seeds: tuple[int, ...]
    """Seeds every experiment is repeated over (mean ± std over these)."""
    datasets: tuple[str, ...]
    """Datasets ``make paper`` runs at this budget by default."""
    expert_trajectories: int
    """Expert demonstrations given to IRL (the paper's baselines: 50)."""
    expert_trajectory_length: int
    """Steps kept from the start of each demonstration (the baselines: 200)."""
    eval_episodes: int
    """Real-environment episodes per policy evaluation."""
    dynamics_train_steps: int
    """Gradient steps of every dynamics model."""
    irl_iterations: int
    """Outer iterations of ML-IRL / CLARE / Ours."""
    ddm_sampler_steps: int
    """Euler steps of the DDM's rollout sampler (``DDMConfig.sampler_steps``): stated by every budget,
    the one value the budget's DDM uses (``ddm_config_for``)."""
    heldout_fraction: float = 0.1
    """Share of trajectories held out (dynamics metrics, early stopping)."""
    monte_carlo_paths: int = 50_000
    """Paths of Monte-Carlo checks of the forward SDEs (notebook 01)."""
    dynamics_datasets: tuple[str, ...] = ()
    """Datasets of Table I, Fig. 2 and Fig. 3 (notebook 02); empty: ``datasets``. Fitting dynamics
    models is cheap next to IRL, so the cpu budget covers all four environments here."""
    dynamics_seeds: tuple[int, ...] = ()
    """Seeds of Table I and Fig. 3 (notebook 02); empty: ``seeds``. Table I reports mean ± sample
    std, which needs at least 3 seeds to mean much."""
    ablation_datasets: tuple[str, ...] = ()
    """Datasets of the ablation (Table III; the paper: Ant / HalfCheetah / Walker2d medium-expert)."""
    comparison_datasets: tuple[str, ...] = ()
    """Datasets of Table II (notebook 05 and the campaign's Table II); empty: ``datasets``. At a budget that
    runs fewer than the paper's tasks, a task joins here once the learnability check says the budget learns
    it (``docirl.tuning.learnability``), by a committed change."""
    ablation_seeds: tuple[int, ...] = (0,)
    """Seeds of the ablation runs."""
    irl: Optional[IRLSizes] = None
    """Sizes of the IRL methods' inner loops."""
    ddm_hidden: int = 256
    """Width of the DDM's residual denoiser (App. F: 256)."""
    ddm_emb_dim: int = 64
    """Width of the DDM's noise-level embedding."""
    score_sde_hidden: int = 256
    """Width of the score-SDE models' network."""
    score_sde_emb_dim: int = 64
    """Width of their time embedding."""
    score_sde_sampler_steps: int = 50
    """Their reverse-SDE sampler steps."""
    score_sde_eval_rows: int = 2_000
    """Held-out rows of their evaluation during fitting."""
    probe_rows: int = 2_000
    """Inputs per probe of the uncertainty and TSR measurements (notebooks 03-04)."""

    def default_datasets(self, experiment: str = "irl") -> tuple[str, ...]:
        """The datasets ``experiment`` (one of ``EXPERIMENTS``) runs on by default; the one place
        this is decided (the notebooks' ``docirl.experiments.setup`` and ``make paper`` read it):
        ``irl`` (notebooks 00, 03, 04) ``datasets``; ``dynamics`` (notebook 02: Table I, Fig. 2,
        Fig. 3) ``dynamics_datasets``, else ``datasets``; ``comparison`` (notebook 05: Table II)
        ``comparison_datasets``, else ``datasets``; ``ablation`` (notebook 06) ``ablation_datasets``."""
        if experiment not in EXPERIMENTS:
            raise KeyError(f"unknown experiment {experiment!r}; expected one of {EXPERIMENTS}")
        if experiment == "dynamics":
            return self.dynamics_datasets or self.datasets
        if experiment == "comparison":
            return self.comparison_datasets or self.datasets
        if experiment == "ablation":
            return self.ablation_datasets
        return self.datasets

    def default_seeds(self, experiment: str = "irl") -> tuple[int, ...]:
        """The seeds ``experiment`` runs by default: ``ablation_seeds`` for the ablation,
        ``dynamics_seeds`` (else ``seeds``) for notebook 02, else ``seeds``."""
        if experiment not in EXPERIMENTS:
            raise KeyError(f"unknown experiment {experiment!r}; expected one of {EXPERIMENTS}")
        if experiment == "dynamics":
            return self.dynamics_seeds or self.seeds
        return self.ablation_seeds if experiment == "ablation" else self.seeds


BUDGETS: dict[str, Budget] = {
    "smoke": Budget(
        name="smoke", dataset_transitions=4_000, seeds=(0,),
        datasets=("hopper-medium-v2",), expert_trajectories=5, expert_trajectory_length=50,
        eval_episodes=2, dynamics_train_steps=200, irl_iterations=2, ddm_sampler_steps=3, monte_carlo_paths=4_000,
        ablation_datasets=("hopper-medium-v2",), ablation_seeds=(0,),
        irl=IRLSizes(sac_updates=8, sac_hidden=(32, 32), sac_batch=64, reward_hidden=(32, 32), reward_batch=128,
                     uncertainty_samples=(2, 2), weight_uncertainty_samples=(2, 2), rollout_transitions=256,
                     rollout_round_up=False, horizon_cap=5, clare_reward_hidden=(32, 32, 32, 32)),
        ddm_hidden=64, ddm_emb_dim=32, score_sde_hidden=64, score_sde_emb_dim=32, score_sde_sampler_steps=20,
        score_sde_eval_rows=500, probe_rows=300,
    ),
    "cpu": Budget(
        name="cpu", dataset_transitions=100_000, seeds=(0, 1, 2, 3, 4),
        datasets=("hopper-medium-v2", "halfcheetah-medium-v2"), expert_trajectories=50,
        expert_trajectory_length=200, eval_episodes=10, dynamics_train_steps=10_000,
        irl_iterations=100, ddm_sampler_steps=3, ablation_datasets=("halfcheetah-medium-v2",), ablation_seeds=(0, 1, 2),
        dynamics_datasets=("hopper-medium-v2", "halfcheetah-medium-v2", "walker2d-medium-v2", "ant-medium-v2"),
        # Table II: the tasks Table II ran first, then each task the learnability check says the budget
        # learns (docirl.tuning.learnability; reports/cpu/tuning.md)
        comparison_datasets=("hopper-medium-v2", "halfcheetah-medium-v2", "walker2d-medium-v2", "ant-medium-v2"),
        irl=IRLSizes(sac_updates=400, sac_hidden=(256, 256), sac_batch=256, reward_hidden=(256, 256),
                     reward_batch=5000, uncertainty_samples=(2, 2), weight_uncertainty_samples=(8, 8),
                     rollout_transitions=5_000),
        dynamics_seeds=(0, 1, 2),
    ),
    "paper": Budget(
        name="paper", dataset_transitions=1_000_000, seeds=(0, 1, 2, 3, 4),
        datasets=ALL_DATASETS, expert_trajectories=50, expert_trajectory_length=200,
        eval_episodes=10, dynamics_train_steps=1_000_000, irl_iterations=1_000, ddm_sampler_steps=4,
        monte_carlo_paths=200_000,
        ablation_datasets=("ant-medium-expert-v2", "halfcheetah-medium-expert-v2", "walker2d-medium-expert-v2"),
        ablation_seeds=(0, 1, 2, 3, 4),
        irl=IRLSizes(sac_updates=1000, sac_hidden=(256, 256, 256), sac_batch=256, reward_hidden=(256, 256),
                     reward_batch=5000, uncertainty_samples=(4, 4), weight_uncertainty_samples=(8, 8),
                     rollout_starts=50_000),
    ),
}


def expect_budget(budget: object, where: str) -> Budget:
    """``budget`` itself when it is a ``Budget``; anything else (a name included) is refused naming
    ``where``: below the entry points a budget is handed down resolved, never looked up again."""
    if not isinstance(budget, Budget):
        raise TypeError(f"{where}: budget must be a docirl.config.Budget (resolve a name once, at the entry "
                        f"point, with docirl.config.get_budget); got {budget!r}")
    return budget


def get_budget(budget: "str | Budget") -> Budget:
    """The ``Budget`` named ``budget`` (or ``budget`` itself); a clear error lists valid names."""
    if isinstance(budget, Budget):
        return budget
    if budget not in BUDGETS:
        raise KeyError(f"unknown budget {budget!r}; expected one of {sorted(BUDGETS)}")
    return BUDGETS[budget]
