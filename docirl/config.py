"""Budgets: the scale of everything, defined once (DESIGN.md "Budgets").

``smoke`` is what tests and nbval run (seconds to a minute per notebook); ``cpu`` is the default
of ``make paper``, sized for a 2-core laptop (about two hours in all); ``paper`` is the paper's
scale, meant for a GPU. Each module turns a budget into its own config with a small function
(e.g. ``docirl.dynamics.ddm_config_for(budget)``); the numbers that several modules share live here.
"""

from __future__ import annotations

from dataclasses import dataclass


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
    ablation_seeds: tuple[int, ...] = (0,)
    """Seeds of the ablation runs."""

    def table1_datasets(self) -> tuple[str, ...]:
        """The datasets notebook 02 (Table I, Fig. 2, Fig. 3) runs on by default."""
        return self.dynamics_datasets or self.datasets

    def table1_seeds(self) -> tuple[int, ...]:
        """The seeds notebook 02 (Table I, Fig. 3) runs on by default."""
        return self.dynamics_seeds or self.seeds


ALL_DATASETS: tuple[str, ...] = tuple(
    f"{task}-{level}-v2"
    for task in ("ant", "halfcheetah", "hopper", "walker2d")
    for level in ("medium", "expert", "medium-expert")
)

BUDGETS: dict[str, Budget] = {
    "smoke": Budget(
        name="smoke", dataset_transitions=4_000, seeds=(0,),
        datasets=("hopper-medium-v2",), expert_trajectories=5, expert_trajectory_length=50,
        eval_episodes=2, dynamics_train_steps=200, irl_iterations=2, monte_carlo_paths=4_000,
        ablation_datasets=("hopper-medium-v2",), ablation_seeds=(0,),
    ),
    "cpu": Budget(
        name="cpu", dataset_transitions=100_000, seeds=(0, 1),
        datasets=("hopper-medium-v2", "halfcheetah-medium-v2"), expert_trajectories=50,
        expert_trajectory_length=200, eval_episodes=10, dynamics_train_steps=10_000,
        irl_iterations=100, ablation_datasets=("halfcheetah-medium-v2",), ablation_seeds=(0,),
        dynamics_datasets=("hopper-medium-v2", "halfcheetah-medium-v2", "walker2d-medium-v2", "ant-medium-v2"),
        dynamics_seeds=(0, 1, 2),
    ),
    "paper": Budget(
        name="paper", dataset_transitions=1_000_000, seeds=(0, 1, 2, 3, 4),
        datasets=ALL_DATASETS, expert_trajectories=50, expert_trajectory_length=200,
        eval_episodes=10, dynamics_train_steps=1_000_000, irl_iterations=1_000, monte_carlo_paths=200_000,
        ablation_datasets=("ant-medium-expert-v2", "halfcheetah-medium-expert-v2", "walker2d-medium-expert-v2"),
        ablation_seeds=(0, 1, 2, 3, 4),
    ),
}


def get_budget(budget: "str | Budget") -> Budget:
    """The ``Budget`` named ``budget`` (or ``budget`` itself); a clear error lists valid names."""
    if isinstance(budget, Budget):
        return budget
    if budget not in BUDGETS:
        raise KeyError(f"unknown budget {budget!r}; expected one of {sorted(BUDGETS)}")
    return BUDGETS[budget]
