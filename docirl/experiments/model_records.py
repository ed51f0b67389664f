"""Dynamics models' ledger records (``docirl.ledger``): Table I's scores, the fit history (Fig. 3), the
fit's wall-clock and the parameter count (Fig. 2) of each (dataset, Table I model, seed), so that
notebook 02 renders them on a machine that has no fitted model.

A record's key is the model's comparable config (``docirl.paper.store.model_config_key``), the
fingerprint of the data it is fit on, the budget's held-out share and the scoring protocol
(``TABLE1_ROWS`` held-out rows, ``TABLE1_MEAN_SAMPLES`` samples for the mean prediction, the seed
as scoring seed). ``table1_book`` returns every record of a grid, fitting (side by side) and scoring
only the models the ledger lacks.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Optional

import numpy as np

from docirl import ledger
from docirl.config import Budget
from docirl.paper.store import FIT_TIME_FILE, dynamics_dir, fit_job, model_config_key
from docirl.measure.table1 import TABLE1_MODELS
from docirl.utils import read_json

TABLE1_ROWS = 10_000
"""Held-out transitions each Table I score uses."""
TABLE1_MEAN_SAMPLES = 8
"""Samples averaged into a DDM's mean prediction for Table I."""
FIT_HISTORY = "fit_history.json"


def model_key(name: str, dataset: str, budget: Budget, seed: int, fingerprint: str) -> dict:
    """What determines the record of Table I model ``name`` (``TABLE1_MODELS``) on ``dataset``."""
    spec = TABLE1_MODELS[name]
    return {"budget": budget.name, "dataset": dataset, "model": name, "kind": spec.kind, "seed": int(seed),
            "config": model_config_key(spec.kind, budget, seed, spec.overrides), "data": fingerprint,
            "heldout_fraction": budget.heldout_fraction,
            "table1": {"rows": TABLE1_ROWS, "mean_samples": TABLE1_MEAN_SAMPLES, "scoring_seed": int(seed)}}


def parameter_count(model: Any) -> dict[str, int]:
    """``{"total": every stored parameter (a Bayesian weight's μ and ρ both), "without_scales": the
    same without the ρ's (the size of a non-Bayesian copy)}``."""
    total = int(model.num_parameters())
    scales = sum(p.numel() for m in model.modules_to_count() for n, p in m.named_parameters() if n.endswith("_rho"))
    return {"total": total, "without_scales": total - int(scales)}


def _score(name: str, dataset: str, data, budget: Budget, seed: int, results: str, device: str) -> dict:
    """Fit (if not cached) and score one model: what its record's result holds."""
    from docirl.paper.data import train_heldout_split
    from docirl.paper.store import cached_model
    from docirl.measure.table1 import table1_metrics

    spec = TABLE1_MODELS[name]
    model = cached_model(spec.kind, dataset, data, budget, seed, results, device, overrides=spec.overrides, variant=name)
    _, heldout = train_heldout_split(data, budget, seed)
    directory = dynamics_dir(results, budget.name, dataset, name, seed)
    history_path, time_path = os.path.join(directory, FIT_HISTORY), os.path.join(directory, FIT_TIME_FILE)
    return {"table1": table1_metrics(model, heldout, rows=TABLE1_ROWS, seed=seed, n_mean=TABLE1_MEAN_SAMPLES),
            "fit_history": read_json(history_path, "a model's fit history") if os.path.exists(history_path) else None,
            "fit_time": read_json(time_path, "a model's fit time") if os.path.exists(time_path) else None,
            "parameters": parameter_count(model)}


@dataclass
class Table1Book:
    """The records of a (datasets x Table I models x seeds) grid."""

    results: dict = field(default_factory=dict)
    """``{(dataset, model, seed): result}`` (``table1``, ``fit_history``, ``fit_time``, ``parameters``)."""
    sources: dict = field(default_factory=dict)
    """``{(dataset, model, seed): the record's provenance, or None when computed here}``."""

    def per_seed(self) -> dict:
        """``{(dataset, model): {seed: Table I metrics}}`` (``docirl.measure.table1.table1_frame``'s input)."""
        out: dict = {}
        for (ds, name, seed), r in self.results.items():
            out.setdefault((ds, name), {})[seed] = r["table1"]
        return out

    def from_ledger(self) -> int:
        """How many of the cells were read from the ledger (not computed here)."""
        return sum(1 for s in self.sources.values() if s is not None)

    def source_summary(self) -> str:
        """One line for a table's provenance: how many cells came from the ledger, and from where."""
        return ledger.sources_phrase(list(self.sources.values()))


def table1_book(results: str, budget: Budget, datasets: Iterable[str], seeds: Iterable[int],
                models: Iterable[str] = tuple(TABLE1_MODELS), device: str = "cpu", ledger_path: Optional[str] = None,
                workers: Optional[int] = None) -> Table1Book:
    """Every (dataset, model, seed) record: read from the ledger ``ledger_path``
    (``docirl.ledger.ledger_root``) where it holds one, else the models fit side by side
    (``docirl.experiments.models.fit_models``), scored and recorded (with ``DOCIRL_COMPUTE=none``, a
    missing record raises ``docirl.ledger.NotRecorded`` before any fit)."""
    from docirl.paper.data import load_dataset
    from docirl.experiments.models import fit_models

    b, root = budget, ledger.ledger_root(ledger_path)
    datasets, seeds, models = list(datasets), [int(s) for s in seeds], list(models)
    book, missing, data = Table1Book(), [], {}
    for ds in datasets:
        data[ds] = load_dataset(ds, b, seed=0)
        for name in models:
            for seed in seeds:
                key = model_key(name, ds, b, seed, data[ds].fingerprint())
                found = ledger.find(root, "dynamics", b.name, ds, name, seed, key)
                if found is None:
                    missing.append((ds, name, seed, key))
                else:
                    book.results[ds, name, seed] = found["result"]
                    book.sources[ds, name, seed] = found["provenance"]
    ledger.require_compute([f"dynamics {n} of {ds} seed {s}" for ds, n, s, _ in missing], b.name)
    fit_models([fit_job(TABLE1_MODELS[n].kind, ds, b, s, results, device, overrides=TABLE1_MODELS[n].overrides,
                        replace_stale=True, variant=n) for ds, n, s, _ in missing], device, workers)
    for ds, name, seed, key in missing:
        result, _ = ledger.recorded(root, "dynamics", b.name, ds, name, seed, key,
                                    lambda: _score(name, ds, data[ds], b, seed, results, device),
                                    command=f"python -m docirl.campaign --budget {b.name}")
        book.results[ds, name, seed] = result
        book.sources[ds, name, seed] = None
    return book


def fit_time_frame(book: Table1Book, datasets: Iterable[str], models: dict):
    """The wall-clock of each fit (``docirl.experiments.report_inputs.fit_time_table``'s table) from
    the records: one row per (dataset, model), the fit seconds as mean ± sample std over seeds."""
    import pandas as pd

    from docirl.measure.table1 import mean_pm_sample_std

    rows = []
    for ds in datasets:
        for name, spec in models.items():
            times = [r["fit_time"] for (d, n, _), r in book.results.items() if d == ds and n == name]
            timed = [t for t in times if t is not None]
            rows.append({"dataset": ds, "model": spec.label,
                         "gradient steps": "/".join(sorted({str(t["steps"]) for t in timed})) or "—",
                         "torch threads": "/".join(sorted({str(t["torch_threads"]) for t in timed})) or "—",
                         "fit seconds": mean_pm_sample_std([t["seconds"] for t in timed], digits=0) if timed else "—",
                         "seeds without a time": len(times) - len(timed)})
    return pd.DataFrame(rows)


def common_steps(curves: list) -> tuple:
    """``(steps [T], values [S, T])`` of curves ``[(steps [T_s], values [T_s]), ...]`` on common steps:
    the shared steps when all curves have the same ones, else the first curve's steps within the
    range every curve covers, each curve interpolated there (``np.interp``)."""
    first = curves[0][0]
    if all(len(st) == len(first) and np.array_equal(st, first) for st, _ in curves):
        return first, np.stack([v for _, v in curves])
    lo, hi = max(st[0] for st, _ in curves), min(st[-1] for st, _ in curves)
    grid = first[(first >= lo) & (first <= hi)]
    return grid, np.stack([np.interp(grid, st, v) for st, v in curves])


def fit_history_curves(book: Table1Book, datasets: Iterable[str], models: Iterable[str],
                       key: str = "heldout_pearson_delta") -> dict:
    """``{(dataset, model): (steps [T], values [S, T], seeds)}`` of ``key`` in the records' fit
    histories (``docirl.experiments.report_inputs.fit_histories``' output, same alignment)."""
    import numpy as np

    out = {}
    for ds in datasets:
        for name in models:
            per_seed = {}
            for (d, n, seed), r in sorted(book.results.items()):
                hist = r.get("fit_history") if d == ds and n == name else None
                if hist and key in hist:
                    steps = np.asarray(hist["step"], float)
                    order = np.argsort(steps, kind="stable")
                    per_seed[seed] = (steps[order], np.asarray(hist[key], float)[order])
            if per_seed:
                out[ds, name] = (*common_steps(list(per_seed.values())), list(per_seed))
    return out


def parameter_frame(book: Table1Book, datasets: Iterable[str], seed: int):
    """``docirl.experiments.report_inputs.parameter_counts``' table (``ddm``, ``ddm_means``,
    ``ensemble`` per dataset) from the records of ``seed``."""
    import pandas as pd

    rows = {}
    for ds in datasets:
        row = {}
        for kind in ("ddm", "ensemble"):
            r = book.results.get((ds, kind, seed))
            if r is not None:
                row[kind] = r["parameters"]["total"]
                if kind == "ddm":
                    row["ddm_means"] = r["parameters"]["without_scales"]
        rows[ds] = row
    df = pd.DataFrame(rows).T
    df.index.name = "dataset"
    return df[[c for c in ("ddm", "ddm_means", "ensemble") if c in df.columns]]


def measurement_key(what: str, model_keys: list, **protocol: Any) -> dict:
    """The key of a measurement ``what`` made on the models of ``model_keys`` with ``protocol``."""
    return json.loads(json.dumps({"measurement": what, "models": model_keys, "protocol": protocol}, default=str))


NFE_SAMPLERS = (("euler", (1, 2, 3, 4, 6, 10)), ("heun", (4, 8, 18)))
"""(sampler kind, step counts) of the NFE sweep (notebook 02)."""
SWEEP_ROWS = 5_000
"""Held-out rows of the NFE sweep."""


def _load(name: str, dataset: str, data, budget: Budget, seed: int, results: str, device: str,
          overrides: Optional[dict] = None, kind: Optional[str] = None):
    from docirl.paper.store import cached_model

    spec = TABLE1_MODELS.get(name)
    return cached_model(kind or spec.kind, dataset, data, budget, seed, results, device,
                        overrides=spec.overrides if overrides is None else overrides, variant=name)


def _recorded_measurement(root: Optional[str], budget: Budget, dataset: str, name: str, seed: int, key: dict,
                          compute: Callable[[], Any]) -> tuple[Any, Optional[dict]]:
    """``(result, source)``: ``docirl.ledger.recorded``'s result, and the record's provenance when it
    was read from the ledger (None when computed here: ``docirl.ledger.sources_phrase`` counts it so)."""
    computed = []

    def work():
        computed.append(True)
        return compute()

    result, record = ledger.recorded(root, "measurement", budget.name, dataset, name, seed, key, work,
                                     command=f"make paper BUDGET={budget.name}")
    return result, None if computed or record is None else record.get("provenance")


def nfe_sweep(results: str, budget: Budget, dataset: str, seed: int, device: str = "cpu",
              ledger_path: Optional[str] = None) -> tuple[dict, Optional[dict]]:
    """``({"samplers": [accuracy_vs_nfe rows], "ensemble": heldout_metrics}, source)``: the Bayesian
    DDM's one-sample held-out accuracy (and samples/s) for each sampler of ``NFE_SAMPLERS`` against
    the ensemble's, on ``SWEEP_ROWS`` held-out rows of ``seed``'s split; from the ledger when it holds
    the measurement (source: the record's provenance; None when computed here)."""
    from docirl.paper.data import load_dataset, train_heldout_split
    from docirl.measure.analysis import accuracy_vs_nfe, heldout_metrics
    from docirl.dynamics.sampler import SamplerConfig

    b = budget
    data = load_dataset(dataset, b, seed=0)
    key = measurement_key("nfe-sweep", [model_key(n, dataset, b, seed, data.fingerprint()) for n in ("ddm", "ensemble")],
                          samplers=NFE_SAMPLERS, rows=SWEEP_ROWS, scoring_seed=0)

    def compute() -> dict:
        _, heldout = train_heldout_split(data, b, seed)
        ddm = _load("ddm", dataset, data, b, seed, results, device)
        samplers = [SamplerConfig(kind=k, steps=n, sigma_max=ddm.config.sigma_max) for k, ns in NFE_SAMPLERS for n in ns]
        return {"samplers": accuracy_vs_nfe(ddm, heldout, samplers, rows=SWEEP_ROWS, seed=0),
                "ensemble": heldout_metrics(_load("ensemble", dataset, data, b, seed, results, device), heldout,
                                            rows=SWEEP_ROWS, seed=0)}

    return _recorded_measurement(ledger.ledger_root(ledger_path), b, dataset, "nfe-sweep", seed, key, compute)


def target_comparison(results: str, budget: Budget, dataset: str, seeds: Iterable[int], device: str = "cpu",
                      ledger_path: Optional[str] = None) -> tuple[list, list]:
    """``(rows, sources)``: per seed, the held-out metrics (``TABLE1_ROWS`` rows) of the Bayesian DDM
    predicting Δs (the default) and of the same DDM predicting s' (``target="next"``, cached as
    ``ddm-next``); each seed one ledger measurement (its source: the record's provenance when read
    from the ledger, None when computed here)."""
    from docirl.paper.data import load_dataset, train_heldout_split
    from docirl.measure.analysis import heldout_metrics

    b = budget
    data = load_dataset(dataset, b, seed=0)
    root, rows, records = ledger.ledger_root(ledger_path), [], []
    for seed in seeds:
        next_key = {"kind": "ddm", "variant": "ddm-next", "config": model_config_key("ddm", b, seed, {"target": "next"}),
                    "data": data.fingerprint(), "heldout_fraction": b.heldout_fraction}
        key = measurement_key("ddm-target", [model_key("ddm", dataset, b, seed, data.fingerprint()), next_key],
                              rows=TABLE1_ROWS, scoring_seed=int(seed))

        def compute(seed=int(seed)) -> list:
            _, heldout = train_heldout_split(data, b, seed)
            models = (("Δs (default)", _load("ddm", dataset, data, b, seed, results, device)),
                      ("s'", _load("ddm-next", dataset, data, b, seed, results, device, {"target": "next"}, "ddm")))
            return [{"target": name, "seed": seed, **heldout_metrics(m, heldout, rows=TABLE1_ROWS, seed=seed)}
                    for name, m in models]

        result, source = _recorded_measurement(root, b, dataset, "ddm-target", seed, key, compute)
        rows += result
        records.append(source)
    return rows, records
