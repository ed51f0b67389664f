"""The core knows no budget: only the paper layer and the entry points read ``docirl.config``, and a
budget name is resolved (``get_budget``) only where it enters the program."""

import ast
import os

import docirl

PACKAGE = os.path.dirname(os.path.abspath(docirl.__file__))
CORE = ("data", "dynamics", "irl", "rl", "policies", "envs.py", "evaluate.py", "simulate.py", "uncertainty.py",
        "nets.py", "utils.py", "dataset_names.py")
"""The core: data, models, learners, environments (concrete configs only)."""
ABOVE_THE_CORE = ("docirl.config", "docirl.paper", "docirl.experiments", "docirl.tuning", "docirl.measure",
                  "docirl.ledger", "docirl.provenance", "docirl.pipeline", "docirl.claims", "docirl.verify")
ENTRY_POINTS = {
    # where a budget name enters the program: command lines, a notebook's setup, the job API (whose
    # jobs may also carry a name), the pages rendered for a budget name, and records that name theirs
    "experiments/setup.py": {"setup"},
    "experiments/runs.py": {"_resolved_and_locked", "run_seed_batch", "run_experiments"},
    "campaign.py": {"compute_cell", "main"},
    "experiments/score_cached.py": {"main"},
    "verify.py": {"verify_dynamics", "verify_irl"},
    "paper/store.py": {"fit_cached_dynamics"},
    "tuning/choices.py": {"main"},
    "tuning/bayes_tuning.py": {"main"},
    "tuning/noise_range.py": {"main"},
    "tuning/lr_schedule.py": {"main"},
    "pipeline.py": {"main", "is_default_selection", "used_datasets", "write_index"},
    "claims.py": {"budget_fraction"},
}


def _python_files(root: str):
    for folder, _, files in os.walk(root):
        for f in sorted(files):
            if f.endswith(".py"):
                path = os.path.join(folder, f)
                yield os.path.relpath(path, PACKAGE).replace(os.sep, "/"), path


def _imports(path: str) -> set[str]:
    with open(path) as f:
        tree = ast.parse(f.read())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def _core_files():
    for entry in CORE:
        path = os.path.join(PACKAGE, entry)
        if os.path.isdir(path):
            yield from _python_files(path)
        else:
            yield entry, path


def test_no_core_module_imports_the_budgets_or_any_layer_above_the_core():
    offenders = {rel: sorted(m for m in _imports(path) if m.startswith(ABOVE_THE_CORE))
                 for rel, path in _core_files()}
    offenders = {rel: mods for rel, mods in offenders.items() if mods}
    assert not offenders, f"core modules importing the paper layer or above: {offenders}"


def _get_budget_callers(path: str) -> list[str]:
    """The functions (outermost ``def``) that call ``get_budget``; ``<module>`` for a module-level call."""
    with open(path) as f:
        tree = ast.parse(f.read())
    callers = []

    def visit(node, owner):
        for child in ast.iter_child_nodes(node):
            name = child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) and owner == "<module>" else owner
            if (isinstance(child, ast.Call) and isinstance(child.func, ast.Name) and child.func.id == "get_budget"):
                callers.append(owner)
            visit(child, name)

    visit(tree, "<module>")
    return callers


def test_a_budget_name_is_resolved_only_at_the_entry_points():
    found = {}
    for rel, path in _python_files(PACKAGE):
        if rel == "config.py":
            continue
        callers = _get_budget_callers(path)
        if callers:
            found[rel] = callers
    stray = {rel: sorted(set(c) - ENTRY_POINTS.get(rel, set())) for rel, c in found.items()}
    stray = {rel: c for rel, c in stray.items() if c}
    assert not stray, f"get_budget called below the entry points: {stray}"
    assert sum(len(c) for c in found.values()) <= sum(len(v) for v in ENTRY_POINTS.values()) + 2


def test_the_checks_see_a_violation(tmp_path):
    # the scanners themselves: a core-like file importing the budgets, a helper resolving a name
    bad = tmp_path / "bad.py"
    bad.write_text("from docirl.config import get_budget\n\ndef helper(b):\n    return get_budget(b).name\n")
    assert "docirl.config" in _imports(str(bad))
    assert _get_budget_callers(str(bad)) == ["helper"]
