"""One call at the top of every notebook: the budget resolved once, its seeds and datasets, and
where outputs and results go."""

from __future__ import annotations

from typing import NamedTuple, Optional, Sequence

from docirl import plots
from docirl.config import Budget, get_budget
from docirl.experiments.reporting import resolve_out_dir, results_root


class Setup(NamedTuple):
    """What ``setup`` resolved (unpack it: ``cfg, seeds, datasets, out_dir, results = setup(...)``)."""

    budget: Budget
    """The resolved budget."""
    seeds: list[int]
    """The seeds to run: the ones asked for, else the experiment's defaults at this budget."""
    datasets: list[str]
    """The datasets to run: the ones asked for, else ``Budget.default_datasets(experiment)``."""
    out_dir: str
    """Where figures and tables go (``reports/interactive/<budget>`` unless given)."""
    results: str
    """The results root of cached models and IRL runs (``docirl.experiments.reporting.results_root``)."""


def setup(budget: "str | Budget", seeds: Optional[Sequence[int]] = None, datasets: Optional[Sequence[str]] = None,
          out_dir: Optional[str] = None, results_dir: Optional[str] = None, experiment: str = "irl") -> Setup:
    """Resolve a notebook's parameters once (and set the figure style): ``budget`` (a name of
    ``docirl.config.BUDGETS`` or a ``Budget``; an unknown name raises, listing the valid ones),
    ``seeds`` / ``datasets`` (None or empty: ``experiment``'s defaults at that budget, see
    ``Budget.default_datasets``), ``out_dir`` and ``results_dir``."""
    b = get_budget(budget)
    plots.set_style()
    return Setup(budget=b,
                 seeds=list(b.default_seeds(experiment)) if seeds is None else [int(s) for s in seeds],
                 datasets=list(datasets) if datasets else list(b.default_datasets(experiment)),
                 out_dir=resolve_out_dir(out_dir, b.name), results=results_root(results_dir))
