"""The named methods of Tables II and III: what each is made of, and the rules their configs follow.

Each method's config at a budget: ``docirl.paper.methods.method_config``.

=========================  =======  ========  =================================================
name                       learner  model     conservative terms
=========================  =======  ========  =================================================
``bc``                     BC       none      none: behaviour cloning of the demonstrations (``docirl.irl.bc``)
``mlirl``                  ML-IRL   ensemble  λ u (u per dataset from the public configs)
``mlirl+bc``               ML-IRL   ensemble  λ u; BC (the control for the BC term, see below)
``mlirl+bc-nopenalty``     ML-IRL   ensemble  none; BC (the control for the model: ``mlirl+ddm-nopenalty``
                                              with the ensemble's rollouts)
``clare``                  CLARE    ensemble  CLARE's reward weights from max_k ||σ_k||
``mlirl+ddm``              ML-IRL   DDM       δ U, U = U_aleatoric + U_epistemic (Eq. 8, η = 0); BC
``mlirl+ddm-nopenalty``    ML-IRL   DDM       none; BC (the control for the penalty: Ours minus U and Z)
``ours-<tsr>``             ML-IRL   DDM       δ U + η Z (Eq. 8-9), the paper's method; BC
``clare+ddm``              CLARE    DDM       CLARE's weights from U
``clare+ddm+tsr-<tsr>``    CLARE    DDM       CLARE's weights from U, - η Z in the Bellman target
``ours-seeds``             ML-IRL   3 DDMs    as ``ours-stability``, U's epistemic term the spread
                                              across 3 plain DDMs (a labelled variant, docirl)
``ours-seeds-epistemic``   ML-IRL   3 DDMs    as ``ours-seeds`` with U = that spread alone (no
                                              aleatoric term; a labelled variant, docirl)
=========================  =======  ========  =================================================

``ours-seeds-epistemic`` exists because the aleatoric term can dominate Eq. 8's U = U_aleatoric +
U_epistemic, while the spread across independently trained DDMs follows the model's error off the data
more closely (docs/measurement-log.md#uncertainty-term-ratios); no reported number depends on it
(docs/measurement-log.md#ours-seeds-epistemic).

``<tsr>`` is ``stability`` (Z = 1 - exp(-Var[s']), the text's intent) or ``literal``
(Z = exp(-Var[s']), Eq. 9 as printed). ``ours`` and ``clare+ddm+tsr`` are aliases of the
``stability`` variants. The paper gives no δ, η; docirl's rule (``ddm_penalty_coefficients``):
U and Z are each divided by their mean on the offline data (unit-free), and δ = η = ρ · c with c
the reward's output bound (ML-IRL's clamp, 10) and ρ = ``PENALTY_SHARE`` = 0.1, so on data-like
transitions each term costs on average a tenth of the reward bound (δ = η = 1 at c = 10; the rule's
history: docs/measurement-log.md#penalty-rule). On the terminating tasks every penalised method clips
the penalised reward at 0 (``reward_floor``, the survival-bias guard of ``docirl.irl.penalty``). These
are the tuning protocol's starting point; the reported runs use ``CHOICES`` (ρ = 0.3, no floor, the
sigmoid reward output for ML-IRL and the clamp for CLARE). The
DDM is Bayesian (epistemic term) with a few-step Euler sampler (speed, ``docirl.dynamics.sampler``).

**BC term (a docirl addition, not in the paper).** ML-IRL's SAC gets CLARE's behaviour-cloning
term (weight ``DDM_BC_WEIGHT`` = 0.25 on -log π(a_E|s_E) of expert pairs) whenever its model is
the DDM (``mlirl+ddm``, ``ours-*``); the ensemble ``mlirl`` keeps the public ML-IRL's SAC, and
``mlirl+bc`` (ensemble + the same BC term, a docirl control) makes each step of Tables II / III
change one thing: mlirl -> mlirl+bc is the BC term, mlirl+bc -> mlirl+ddm the model with its
uncertainty (λ u of the ensemble, δ U of the DDM). Table II also takes the penalty out on both models:
mlirl+bc -> mlirl+bc-nopenalty removes λ u, mlirl+bc-nopenalty -> mlirl+ddm-nopenalty swaps the model
alone, and mlirl+ddm-nopenalty -> ours-* adds δ U + η Z. Why BC:
the DDM's U does not see off-data *actions*, so without the term the SAC inside the DDM finds
actions where the model is wrong and the policy collapses (chosen by measurement on a reported seed,
``docirl.tuning.choices.TUNED_VALUES``: docs/measurement-log.md#bc-term).

CLARE follows its own paper's schedule (``docirl.irl.clare``): 10 outer iterations of 5 reward steps
(50 in all), the first outer iteration 20/500 of the others, and D_B as large as D_E (w- = -2); its
rounds (rollouts + SAC updates) number the budget's ``irl_iterations``, so it gets the same SAC
updates as ML-IRL on every dataset but Walker2d (ML-IRL: twice as many, from the public configs).
With the DDM, CLARE's once-per-run weights use K = M = 8 samples (cpu and paper budgets; the
rollouts' penalties keep the cheap K = M = 2 / 4). Which committed CLARE cells predate this
schedule: docs/measurement-log.md#clare-schedule.

Budgets: ``paper`` uses the public ML-IRL settings (50k branches per iteration, 1000 SAC updates,
3 x 256 SAC); ``cpu`` keeps each dataset's horizon and penalty but rolls out about 5k model
transitions per iteration (buffer: 5 iterations), 400 SAC updates of a 2 x 256 SAC per iteration
and the budget's 100 iterations (40k SAC updates); ``smoke`` is for tests. Run times:
docs/measurement-log.md#make-paper-run-time (``bench/irl_iteration.py`` splits an iteration into its
parts).

The cpu budget keeps ML-IRL's one reward step per iteration although it has a tenth of the paper's
iterations: more steps per iteration drive the reward into ML-IRL's ±10 clamp (chosen by measurement
on a reported seed: docs/measurement-log.md#reward-steps-cpu).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Optional

from docirl.irl.base import ModelBasedIRL
from docirl.irl.bc import BehaviourCloning
from docirl.irl.clare import CLARE, CLAREConfig
from docirl.irl.mlirl import MLIRL
from docirl.irl.reward import RewardConfig
from docirl.uncertainty import TSR_KINDS

PENALTY_SHARE = 0.1
"""ρ of the penalty rule: each of δ U / mean(U) and η Z / mean(Z) costs ρ · (reward bound) on
average over the offline data (module docstring; δ = 1 as before at the default bound 10).

Chosen on a reported seed (``docirl.tuning.choices.TUNED_VALUES``); re-checked, not re-chosen,
on a tuning seed (``reports/cpu/tables/tuning-penalty-ours-*``): docs/measurement-log.md#penalty-rule."""
DDM_BC_WEIGHT = CLAREConfig().sac.bc_weight
"""CLARE's BC weight (0.25), given to ML-IRL's SAC when the model is the DDM (see the module docstring)."""

RULE_OUTPUTS = ("task-rule", "clamp", "sigmoid")
"""Values of ``Choices.reward_output``: ``task-rule`` is ``reward_output(dataset)``, the others one output
on every task."""


@dataclass(frozen=True)
class Choices:
    """The settings docirl chose by measurement, in one place. ``method_config`` builds every method
    from ``CHOICES``; the tuning protocol (``docirl.tuning.plan``) measures each one from ``Choices()``,
    the values it started from, so that adopting a choice (``CHOICES = Choices(<field>=<value>)``)
    changes the reported runs' configs and leaves every tuning run's key as it was. The defaults below
    are that starting point and never change."""

    ddm_bc_weight: float = DDM_BC_WEIGHT
    """Weight of the BC term in the SAC of every ML-IRL with the DDM and of ``mlirl+bc``."""
    penalty_share: float = PENALTY_SHARE
    """ρ of the penalty rule (``ddm_penalty_coefficients``: δ = η = ρ·c)."""
    reward_output: str = "task-rule"
    """The ML-IRL methods' reward output (``RULE_OUTPUTS``; ``task-rule``: ``reward_output(dataset)``)."""
    clare_reward_output: str = "task-rule"
    """CLARE's reward output (as ``reward_output``)."""
    reward_floor: str = "task-rule"
    """``task-rule`` (``reward_floor(dataset)``: 0 on terminating tasks) or ``none`` (Eq. 8 unclipped)."""
    mlirl_reward_steps: int = 1
    """Reward steps per iteration of the ML-IRL methods (``ModelIRLConfig.reward_updates_per_iteration``)."""

    def __post_init__(self) -> None:
        for name in ("reward_output", "clare_reward_output"):
            if getattr(self, name) not in RULE_OUTPUTS:
                raise ValueError(f"Choices.{name} must be one of {RULE_OUTPUTS}, got {getattr(self, name)!r}")
        if self.reward_floor not in ("task-rule", "none"):
            raise ValueError(f"Choices.reward_floor must be 'task-rule' or 'none', got {self.reward_floor!r}")
        if self.ddm_bc_weight < 0 or self.penalty_share < 0 or self.mlirl_reward_steps < 1:
            raise ValueError(f"Choices: ddm_bc_weight and penalty_share must be >= 0 and mlirl_reward_steps >= 1, "
                             f"got {self.ddm_bc_weight}, {self.penalty_share}, {self.mlirl_reward_steps}")

    def output(self, dataset: str, clare: bool = False) -> str:
        """The reward output on ``dataset`` (CLARE's when ``clare``)."""
        value = self.clare_reward_output if clare else self.reward_output
        return reward_output(dataset) if value == "task-rule" else value

    def floor(self, dataset: str) -> Optional[float]:
        """The penalty's reward floor on ``dataset``."""
        return reward_floor(dataset) if self.reward_floor == "task-rule" else None


CHOICES = Choices(penalty_share=0.3, reward_floor="none", reward_output="sigmoid", clare_reward_output="clamp")
"""The adopted choices, which every reported run uses: the tuning protocol's starting point, with each
choice of its rule adopted here as soon as the rule has made it (``docirl.tuning.plan.frozen`` says
which are still pending). A field left at its ``Choices()`` default is the rule's choice too
(``ddm_bc_weight``, ``mlirl_reward_steps``); the tuning page (``reports/<budget>/tuning.md``) lists every
candidate, its runs and the choice (the freeze: docs/measurement-log.md#tuning-freeze)."""


@dataclass(frozen=True)
class MethodSpec:
    """What a named method is made of."""

    name: str
    """Canonical name (the results directory)."""
    learner: str
    """``mlirl``, ``clare`` or ``bc``."""
    model_kind: str
    """``ensemble``, ``ddm``, ``ddm_seeds`` (``docirl.dynamics.ddm_seeds``) or ``none`` (BC: no model)."""
    tsr: Optional[str]
    """TSR orientation (``stability`` / ``literal``) or None without TSR."""
    description: str
    """One line for tables."""
    u_keys: tuple[str, ...] = ("aleatoric", "epistemic")
    """The DDM uncertainty terms summed into U (``PenaltyConfig.u_keys``): Eq. 8's aleatoric + epistemic,
    or a labelled variant's subset."""


def _specs() -> dict[str, MethodSpec]:
    out = {
        "bc": MethodSpec("bc", "bc", "none", None, "Behaviour cloning of the expert demonstrations (no reward, no model)"),
        "mlirl": MethodSpec("mlirl", "mlirl", "ensemble", None, "Offline ML-IRL (ensemble)"),
        "mlirl+bc": MethodSpec("mlirl+bc", "mlirl", "ensemble", None,
                               "Offline ML-IRL (ensemble) + BC: control, docirl"),
        "mlirl+bc-nopenalty": MethodSpec("mlirl+bc-nopenalty", "mlirl", "ensemble", None,
                                         "Offline ML-IRL (ensemble) + BC, no penalty: control, docirl"),
        "clare": MethodSpec("clare", "clare", "ensemble", None, "CLARE (ensemble)"),
        "mlirl+ddm": MethodSpec("mlirl+ddm", "mlirl", "ddm", None, "Offline ML-IRL + DDM (δU) + BC"),
        "mlirl+ddm-nopenalty": MethodSpec("mlirl+ddm-nopenalty", "mlirl", "ddm", None,
                                          "Offline ML-IRL + DDM, no penalty, + BC: control, docirl"),
        "clare+ddm": MethodSpec("clare+ddm", "clare", "ddm", None, "CLARE + DDM (weights from U)"),
    }
    out["ours-seeds"] = MethodSpec("ours-seeds", "mlirl", "ddm_seeds", "stability",
                                   "Ours with U from 3 DDMs' spread (variant, docirl) + TSR (stability) + BC")
    out["ours-seeds-epistemic"] = MethodSpec(
        "ours-seeds-epistemic", "mlirl", "ddm_seeds", "stability",
        "Ours with U = 3 DDMs' spread alone (variant, docirl) + TSR (stability) + BC", u_keys=("epistemic",))
    for o in TSR_KINDS:
        out[f"ours-{o}"] = MethodSpec(f"ours-{o}", "mlirl", "ddm", o, f"Ours: ML-IRL + DDM + U + TSR ({o}) + BC")
        out[f"clare+ddm+tsr-{o}"] = MethodSpec(f"clare+ddm+tsr-{o}", "clare", "ddm", o,
                                               f"CLARE + DDM + TSR ({o})")
    return out


METHODS: dict[str, MethodSpec] = _specs()
NO_PENALTY_CONTROLS = ("mlirl+ddm-nopenalty", "mlirl+bc-nopenalty")
"""The ML-IRL controls whose Bellman target subtracts nothing (``PenaltyConfig(kind="none")``)."""
ENSEMBLE_BC_CONTROLS = ("mlirl+bc", "mlirl+bc-nopenalty")
"""The ensemble ML-IRL controls whose SAC gets the BC term (every DDM-based ML-IRL has it)."""
ALIASES: dict[str, str] = {"ours": "ours-stability", "clare+ddm+tsr": "clare+ddm+tsr-stability"}


# Table II columns -> docirl method names, each differing from the one before it in one thing: cloning
# alone, ML-IRL, its BC term, no penalty (the ensemble's λ u removed), the DDM in place of the ensemble
# (no penalty either side), the penalty U + TSR (Ours), U = the seed ensemble's spread (Ours-E, a
# labelled variant), and CLARE.
TABLE2_METHODS = {"BC": "bc", "Off. ML-IRL": "mlirl", "Off. ML-IRL+BC (control)": "mlirl+bc",
                  "Off. ML-IRL+BC, no penalty (control)": "mlirl+bc-nopenalty",
                  "Off. ML-IRL+DDM, no penalty (+BC, control)": "mlirl+ddm-nopenalty",
                  "Ours (+BC)": "ours-stability",
                  "Ours-E (U = spread of 3 DDMs; variant, +BC)": "ours-seeds-epistemic", "CLARE": "clare"}

# Table III rows -> docirl method names (TSR rows in both orientations).
# "+BC" marks docirl's behaviour-cloning term (``docirl.irl.methods``); "ML-IRL+BC" is its control.
TABLE3_ROWS = {
    "Ours (TSR stability, +BC)": "ours-stability", "Ours (TSR literal, +BC)": "ours-literal",
    "Off. ML-IRL original": "mlirl", "Off. ML-IRL+BC (control)": "mlirl+bc", "Off. ML-IRL+DDM (+BC)": "mlirl+ddm",
    "CLARE original": "clare", "CLARE+DDM": "clare+ddm",
    "CLARE+DDM+TSR (stability)": "clare+ddm+tsr-stability", "CLARE+DDM+TSR (literal)": "clare+ddm+tsr-literal",
}


def canonical_method(name: str) -> str:
    """The canonical name of ``name`` (resolving aliases); a clear error lists the valid names."""
    key = ALIASES.get(name, name)
    if key not in METHODS:
        raise KeyError(f"unknown method {name!r}; expected one of {sorted(METHODS) + sorted(ALIASES)}")
    return key


def method_spec(name: str) -> MethodSpec:
    return METHODS[canonical_method(name)]


@dataclass(frozen=True)
class MethodConfig:
    """A method, fully configured for one dataset and budget."""

    spec: MethodSpec
    """The method."""
    learner: Any
    """``MLIRLConfig`` or ``CLAREConfig``."""
    dynamics_overrides: dict = field(default_factory=dict)
    """Overrides of the dynamics model's budget config (e.g. DDM ``bayesian``, sampler steps)."""

    def to_dict(self) -> dict:
        """Every field, as plain data (a run record's key is ``docirl.paper.store.method_key``)."""
        return {"spec": asdict(self.spec), "learner": asdict(self.learner),
                "learner_class": type(self.learner).__name__, "dynamics_overrides": dict(self.dynamics_overrides)}


TERMINATING_TASKS = ("hopper", "walker2d", "ant")


def reward_output(dataset: str) -> str:
    """``sigmoid`` (non-negative reward) on tasks that terminate, ML-IRL's ``clamp`` otherwise.

    A deviation from the public ML-IRL/CLARE code, made for every method alike: with a reward that
    can be negative, ending an episode early is worth more than going on, so the policy learns to
    fall (first chosen by measurement on a reported seed: docs/measurement-log.md#reward-output). It is
    the ``task-rule`` candidate the tuning starts from; the reported runs use ``CHOICES.output``, the
    rule's choice on the tuning seeds.
    """
    return "sigmoid" if dataset.split("-")[0] in TERMINATING_TASKS else "clamp"


def ddm_penalty_coefficients(reward: RewardConfig, share: float = PENALTY_SHARE) -> tuple[float, float]:
    """(δ, η) of Eq. 8 by docirl's rule: δ = η = ρ · c, c the reward's output bound
    (``RewardConfig.clamp``), for U and Z each divided by its mean on the offline data."""
    if share < 0:
        raise ValueError(f"ddm_penalty_coefficients: share must be >= 0, got {share}")
    return share * reward.clamp, share * reward.clamp


def reward_floor(dataset: str) -> Optional[float]:
    """0 on tasks that terminate (the penalty may not make a transition worth less than ending the
    episode: ``docirl.irl.penalty``), None (Eq. 8 unclipped) otherwise."""
    return 0.0 if dataset.split("-")[0] in TERMINATING_TASKS else None


def build_learner(mc: MethodConfig, data, expert, model, task: str, seed: int = 0,
                  device="cpu") -> "ModelBasedIRL | BehaviourCloning":
    """The learner of ``mc`` on ``data`` / ``expert`` with dynamics ``model``."""
    cls = {"mlirl": MLIRL, "clare": CLARE, "bc": BehaviourCloning}[mc.spec.learner]
    return cls(data, expert, model, task, mc.learner, seed=seed, device=device)
