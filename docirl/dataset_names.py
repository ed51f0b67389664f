"""The paper's twelve dataset names (Table IV): ``{ant,halfcheetah,hopper,walker2d}-{medium,expert,medium-expert}-v2``.

A leaf module: the data registry (which loads them) and the budgets (which pick some) both read it.
"""

from __future__ import annotations

TASK_NAMES: tuple[str, ...] = ("ant", "halfcheetah", "hopper", "walker2d")
"""The four MuJoCo tasks of the paper."""
LEVELS: tuple[str, ...] = ("medium", "expert", "medium-expert")
"""D4RL's data levels the paper uses."""
ALL_DATASETS: tuple[str, ...] = tuple(f"{task}-{level}-v2" for task in TASK_NAMES for level in LEVELS)
"""Every dataset name, task-major."""
