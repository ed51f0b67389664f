"""Table I from whatever dynamics models are cached, fitting nothing (notebook 02's scoring cell).

Notebook 02 fits every Table I model before it scores any, which at the ``cpu`` budget is hours of
fits. While they run, or when only some are wanted, this scores the models already in
``results/<budget>/dynamics/`` the same way (``table1_metrics`` on the seed's held-out trajectories,
10 000 rows, 8 samples for the mean prediction) and prints Table I's cells and the per-seed values:

    python -m docirl.experiments.score_cached --budget cpu --datasets walker2d-medium-v2 ant-medium-v2 \\
        --models ensemble ddm-plain ddm --seeds 0 1 2

A model that is not cached (no ``model.json``) is listed as missing; one cached with another config
or on other data raises, as everywhere (``docirl.paper.store``).
"""

from __future__ import annotations

import argparse
import os
from typing import Iterable, Optional

from docirl.config import Budget, get_budget
from docirl.paper.store import cached_model, dynamics_dir
from docirl.measure.table1 import TABLE1_MODELS, per_seed_frame, table1_frame, table1_metrics
from docirl.experiments.reporting import markdown_table


def score_cached(budget: Budget, datasets: Iterable[str], models: Iterable[str], seeds: Iterable[int],
                 results: str = "results", device: str = "cpu", rows: int = 10_000):
    """(per_seed ``{(dataset, model): {seed: metrics}}``, sources ``{dataset: label}``, missing
    ``[(dataset, model, seed)]``) for the cached models among the requested ones."""
    from docirl.paper.data import load_dataset, train_heldout_split
    from docirl.data.stats import source_label

    models = list(models)
    unknown = [m for m in models if m not in TABLE1_MODELS]
    if unknown:
        raise KeyError(f"score_cached: unknown models {unknown}; expected names of TABLE1_MODELS {list(TABLE1_MODELS)}")
    b = budget
    per_seed, sources, missing = {}, {}, []
    for ds in datasets:
        data = load_dataset(ds, b, seed=0)
        sources[ds] = source_label(data)
        for seed in seeds:
            _, heldout = train_heldout_split(data, b, seed)
            for name in models:
                if not os.path.exists(os.path.join(dynamics_dir(results, b.name, ds, name, seed), "model.json")):
                    missing.append((ds, name, seed))
                    continue
                spec = TABLE1_MODELS[name]
                model = cached_model(spec.kind, ds, data, b, seed, results, device, overrides=spec.overrides,
                                     variant=name)
                per_seed.setdefault((ds, name), {})[seed] = table1_metrics(model, heldout, rows=rows, seed=seed,
                                                                           n_mean=8)
    return per_seed, sources, missing


def main(argv: Optional[list[str]] = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--budget", required=True)
    p.add_argument("--datasets", nargs="+", required=True)
    p.add_argument("--models", nargs="+", default=list(TABLE1_MODELS))
    p.add_argument("--seeds", nargs="+", type=int, required=True)
    p.add_argument("--results", default="results")
    p.add_argument("--device", default="cpu")
    args = p.parse_args(argv)
    per_seed, sources, missing = score_cached(get_budget(args.budget), args.datasets, args.models, args.seeds,
                                              args.results, args.device)
    if per_seed:
        print(markdown_table(table1_frame(per_seed, sources).reset_index().set_index("dataset")))
        print()
        print(markdown_table(per_seed_frame(per_seed, sources).round(4).set_index("dataset")))
    print(f"\nbudget {args.budget}; data: {', '.join(sorted(set(sources.values())))}; "
          f"missing (not cached): {missing or 'none'}")


if __name__ == "__main__":
    main()
