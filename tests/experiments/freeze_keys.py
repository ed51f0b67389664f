"""The configuration keys of every run and model of the smoke and cpu plans, as digests: what the
key-freeze test holds (``test_keys_are_frozen.py``). Regenerate only for a change that is meant to
invalidate records, and say so in the commit:

    python tests/experiments/freeze_keys.py > tests/experiments/data/frozen_keys.json
"""

import json
import sys

from docirl import ledger
from docirl.config import get_budget
from docirl.paper.store import method_key, model_config_key
from docirl.measure.table1 import TABLE1_MODELS
from docirl.campaign import plan
from docirl.tuning.plan import run_overrides
from docirl.paper.methods import method_config

BUDGETS = ("smoke", "cpu")


def current_keys() -> dict[str, str]:
    """``{"<budget> <kind> <dataset> <name> seed<k> [variant]": digest}``: an IRL cell's method config
    (overrides applied) and its model's config; a Table I cell's model config. Data fingerprints are
    left out (they follow the behaviour policies, not the code)."""
    from dataclasses import replace

    out = {}
    for budget in BUDGETS:
        b = get_budget(budget)
        for c in plan(b):
            label = f"{budget} {c.kind} {c.dataset} {c.name} seed{c.seed}" + (f" [{c.variant}]" if c.variant else "")
            if c.kind == "dynamics":
                spec = TABLE1_MODELS[c.name]
                key = model_config_key(spec.kind, b, c.seed, spec.overrides)
            else:
                mc = method_config(c.name, c.dataset, b)
                ov = run_overrides(c.variant, c.dataset, b) if c.variant else None
                if ov:
                    mc = replace(mc, learner=replace(mc.learner, **ov))
                kind = mc.spec.model_kind
                key = {"method_config": method_key(mc),
                       "model": None if kind == "none" else model_config_key(kind, b, c.seed, mc.dynamics_overrides)}
            out[label] = ledger.key_digest(key)
    return out


if __name__ == "__main__":
    json.dump(current_keys(), sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")
