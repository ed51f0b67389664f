"""Ledger records of the probe measurements of notebooks 03 and 04 (``probe_uncertainties`` of each
model on each input probe): computed once, read back on any machine without the models' weights.

A record's key holds what determines the measurement: the budget, dataset, seed, the data's
fingerprint, each model's comparable config (``model_config_key``; a seed ensemble's members each),
the probe settings (rows, level, seed), the error samples and the measurement's options (e.g. the
sampler). Its result holds every array of the measurement as float32, zlib-compressed and
base64-encoded (``encode_array``: text, exact, about a quarter of the size of decimal text), plus the
scalars the notebook draws with (``extras``). The first computation and every later read return the
decoded record, so a notebook renders the same numbers either way.
"""

from __future__ import annotations

import base64
import zlib
from typing import Any, Callable, Iterable, Mapping, Optional

import numpy as np

from docirl import ledger
from docirl.config import Budget

MEASUREMENT = "probe_uncertainties"
"""The ledger name of a probe measurement (one record per model kind and options)."""


def encode_array(a: Any) -> dict:
    """``{"shape", "float32_zlib_b64"}`` of a numeric array (values as float32, exactly)."""
    arr = np.ascontiguousarray(np.asarray(a, dtype=np.float32))
    return {"shape": list(arr.shape), "float32_zlib_b64": base64.b64encode(zlib.compress(arr.tobytes(), 9)).decode()}


def decode_array(d: Mapping) -> np.ndarray:
    """``encode_array``'s inverse; a malformed entry raises ``ValueError`` naming what is wrong."""
    try:
        raw = zlib.decompress(base64.b64decode(d["float32_zlib_b64"]))
        arr = np.frombuffer(raw, dtype=np.float32).copy()
        return arr.reshape(d["shape"])
    except (KeyError, ValueError, zlib.error, TypeError) as exc:
        raise ValueError(f"probe record: a malformed array entry ({exc}); expected shape and float32_zlib_b64") from None


def encode_measured(measured: Mapping[str, Mapping]) -> dict:
    """``probe_uncertainties``' ``{probe: {"terms": {name: [B]}, <error arrays>: [B]}}`` as JSON, with
    the probes' and terms' order (canonical JSON sorts keys)."""
    out = {}
    for probe, entry in measured.items():
        out[probe] = {k: ({t: encode_array(v) for t, v in val.items()} if k == "terms" else encode_array(val))
                      for k, val in entry.items()}
    terms = list(next(iter(measured.values()), {}).get("terms", {}))
    return {"order": list(measured), "term_order": terms, "probes": out}


def decode_measured(encoded: Mapping) -> dict:
    """``encode_measured``'s inverse (numpy float32 arrays), probes and terms in their first order."""
    probes, terms = encoded["probes"], encoded.get("term_order", [])
    out = {}
    for probe in encoded["order"]:
        entry = probes[probe]
        out[probe] = {k: ({t: decode_array(val[t]) for t in terms + sorted(set(val) - set(terms))}
                          if k == "terms" else decode_array(val)) for k, val in entry.items()}
    return out


def probe_key(dataset: str, budget: Budget, seed: int, fingerprint: str, models: Mapping[str, Any], level: Optional[str],
              error_samples: int, options: Optional[Mapping] = None) -> dict:
    """What determines one probe measurement (``models``: kind -> its comparable config key)."""
    b = budget
    return {"measurement": MEASUREMENT, "budget": b.name, "dataset": dataset, "seed": int(seed), "data": fingerprint,
            "models": dict(models), "probes": {"rows": b.probe_rows, "level": level, "seed": int(seed)},
            "heldout_fraction": b.heldout_fraction, "error_samples": int(error_samples),
            "options": dict(options or {})}


def model_keys(kind: str, budget: Budget, seed: int) -> Any:
    """The comparable config of the model notebook 03/04 measure as ``kind``: a store kind
    (``ddm``, ``ensemble``, ...) or ``ddm-seeds``, the seed ensemble's members."""
    from docirl.paper.store import model_config_key
    from docirl.experiments.models import SEED_ENSEMBLE_MEMBERS, _seed_member

    if kind == "ddm-seeds":
        return [model_config_key("ddm", budget, seed, overrides) for _, overrides in
                (_seed_member(k, seed) for k in range(SEED_ENSEMBLE_MEMBERS))]
    return model_config_key(kind, budget, seed)


def recorded_probes(dataset: str, budget: Budget, seed: int, fingerprint: str, level: Optional[str], kinds: Iterable[str],
                    compute: Callable[[str], tuple[dict, dict]], error_samples: int = 1,
                    options: Optional[Mapping] = None, ledger_path: Optional[str] = None,
                    label: str = "") -> tuple[dict[str, dict], dict[str, dict], list[Optional[dict]]]:
    """``({kind: measured}, {kind: extras}, sources)``: each kind's measurement from the ledger when it
    holds one (its source: the record's provenance), else ``compute(kind) -> (measured, extras)`` (which
    may load or fit the models), recorded unless the ledger is off (its source: None, computed here;
    ``docirl.ledger.sources_phrase`` reads the list). ``label`` distinguishes measurements of one kind with other ``options``
    in the ledger's file names (``{kind}`` is filled in, e.g. ``{kind}-rollout-sampler``)."""
    b = budget
    root = ledger.ledger_root(ledger_path)
    measured, extras, records = {}, {}, []
    for kind in kinds:
        key = probe_key(dataset, b, seed, fingerprint, {kind: model_keys(kind, b, seed)}, level, error_samples, options)

        computed = []

        def work(kind=kind):
            computed.append(kind)
            m, e = compute(kind)
            return {"measured": encode_measured(m), "extras": dict(e)}

        result, record = ledger.recorded(root, "measurement", b.name, dataset, f"probes-{label.format(kind=kind) or kind}",
                                         seed, key, work,
                                         command=f"notebook probe measurement ({kind})")
        measured[kind] = decode_measured(result["measured"])
        extras[kind] = dict(result.get("extras", {}))
        records.append(None if computed or record is None else record.get("provenance"))
    return measured, extras, records


SAMPLERS = ("variance", "rollout")
"""Which DDM sampler a measurement's ``uncertainty`` runs: the variance sampler (the DDM's default) or
the fast rollout sampler (``DDM.sampler_cfg``; notebook 04 compares the two)."""


def notebook_probes(dataset: str, budget: Budget, seed: int, kinds: Iterable[str], results: str, device: str = "cpu",
                    error_samples: int = 1, sampler: str = "variance", ledger_path: Optional[str] = None):
    """``(data, {kind: measured}, {kind: extras}, sources)`` for notebooks 03 and 04: each kind's
    ``probe_uncertainties`` on the budget's probes of ``seed``'s held-out split, from the ledger when
    recorded, else computed with the cached (or freshly fitted) model (``ddm-seeds``: the seed
    ensemble, its members fitted side by side). Extras: the ensemble's ``max_sigma_norm``
    (‖exp(ℓ_max / 2)‖, where its max-σ heuristic saturates)."""
    from docirl.paper.data import load_dataset
    from docirl.paper.data import train_heldout_split
    from docirl.measure.analysis import probe_inputs, probe_uncertainties
    from docirl.paper.store import cached_model
    from docirl.experiments.models import fit_models, seed_ensemble, seed_ensemble_jobs

    if sampler not in SAMPLERS:
        raise ValueError(f"notebook_probes: sampler must be one of {SAMPLERS}, got {sampler!r}")
    b = budget
    data = load_dataset(dataset, b, seed=0)
    cache: dict = {}

    def probes() -> dict:
        if "probes" not in cache:
            _, heldout = train_heldout_split(data, b, seed)
            cache["probes"] = probe_inputs(heldout, data.meta["task"], rows=b.probe_rows, seed=seed, level=data.meta["level"])
        return cache["probes"]

    def compute(kind: str) -> tuple[dict, dict]:
        if kind == "ddm-seeds":
            fit_models(seed_ensemble_jobs(dataset, b, seed, results, device, replace_stale=True), device)
            model = seed_ensemble(dataset, data, b, seed, results, device)
        else:
            model = cached_model(kind, dataset, data, b, seed, results, device, replace_stale=True)
        kwargs = {"sampler": model.sampler_cfg} if sampler == "rollout" else {}
        measured = probe_uncertainties(model, probes(), seed=seed, error_samples=error_samples, **kwargs)
        extras = {}
        if kind == "ensemble":
            extras["max_sigma_norm"] = float(model.net.max_logvar.detach().mul(0.5).exp().norm())
        return measured, extras

    options = {} if sampler == "variance" else {"sampler": sampler}
    measured, extras, records = recorded_probes(dataset, b, seed, data.fingerprint(), data.meta.get("level"), kinds,
                                                compute, error_samples, options, ledger_path,
                                                label="" if sampler == "variance" else f"{{kind}}-{sampler}-sampler")
    return data, measured, extras, records
