"""The learning curve a committed behaviour policy came from, with the selected checkpoints."""

from __future__ import annotations

import json
import os

ASSETS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "assets")


def learning_curve(task: str):
    """(curve DataFrame or None, {level: (training_steps, return_mean)}) for ``task``."""
    import pandas as pd

    folder = os.path.join(ASSETS, task)
    path = os.path.join(folder, "curve.csv")
    curve = pd.read_csv(path) if os.path.exists(path) else None
    marks = {}
    for level in ("medium", "expert"):
        info_path = os.path.join(folder, f"{level}.json")
        if os.path.exists(info_path):
            with open(info_path) as f:
                info = json.load(f)
            marks[level] = (info["training_steps"], info["return_mean"])
    return curve, marks
