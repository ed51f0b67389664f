"""Probe measurements as ledger records: exact round trip, computed once, keyed on what determines them."""

import numpy as np
import pytest

from docirl.experiments import probe_records as pr
from docirl.config import get_budget


def _measured(rng):
    return {"data": {"terms": {"aleatoric": rng.random(50) * 1e-6, "U": rng.random(50)}, "error": rng.random(50)},
            "random_actions": {"terms": {"aleatoric": rng.random(50), "U": rng.random(50)}, "error": rng.random(50)}}


def test_arrays_round_trip_exactly_as_float32_and_a_damaged_entry_is_named():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(3, 7)) * 1e-7
    back = pr.decode_array(pr.encode_array(a))
    assert back.shape == (3, 7) and back.dtype == np.float32 and np.array_equal(back, a.astype(np.float32))
    m = _measured(rng)
    again = pr.decode_measured(pr.encode_measured(m))
    assert np.array_equal(again["data"]["terms"]["aleatoric"], m["data"]["terms"]["aleatoric"].astype(np.float32))
    m = {"random_actions": m["random_actions"], "data": m["data"]}  # not sorted: the order survives the JSON
    from docirl.ledger import _canonical as canonical_json
    import json
    again = pr.decode_measured(json.loads(canonical_json(pr.encode_measured(m))))
    assert list(again) == ["random_actions", "data"] and list(again["data"]["terms"]) == ["aleatoric", "U"]
    with pytest.raises(ValueError, match="malformed array"):
        pr.decode_array({"shape": [2], "float32_zlib_b64": "not base64!"})


def test_a_measurement_is_computed_once_then_read_back_and_the_key_follows_its_inputs(tmp_path):
    rng = np.random.default_rng(1)
    calls = []

    def compute(kind):
        calls.append(kind)
        return _measured(rng), {"max_sigma_norm": 3.5}

    args = dict(dataset="hopper-medium-v2", budget=get_budget("smoke"), seed=0, fingerprint="abc", level="medium",
                kinds=["ddm", "ensemble"], compute=compute, error_samples=4, ledger_path=str(tmp_path))
    first, extras, sources = pr.recorded_probes(**args)
    assert calls == ["ddm", "ensemble"] and sources == [None, None]  # computed here (and recorded)
    assert extras["ensemble"] == {"max_sigma_norm": 3.5}
    second, _, sources = pr.recorded_probes(**args)
    assert calls == ["ddm", "ensemble"]  # read from the ledger, not recomputed
    assert all(s is not None and "commit" in s for s in sources)
    assert np.array_equal(first["ddm"]["data"]["error"], second["ddm"]["data"]["error"])
    pr.recorded_probes(**{**args, "fingerprint": "other data"})  # other data: a new record
    pr.recorded_probes(**{**args, "kinds": ["ddm"], "options": {"sampler": "euler"}, "label": "ddm-rollout-sampler"})
    assert calls == ["ddm", "ensemble", "ddm", "ensemble", "ddm"]
    off, _, recs = pr.recorded_probes(**{**args, "ledger_path": ""})  # the ledger off: computed, not recorded
    assert recs == [None, None] and len(calls) == 7


def test_the_seed_ensemble_key_names_each_member():
    keys = pr.model_keys("ddm-seeds", get_budget("smoke"), 0)
    assert isinstance(keys, list) and len(keys) == 3 and len({repr(k) for k in keys}) == 3
    assert pr.model_keys("ddm", get_budget("smoke"), 0) != pr.model_keys("ddm", get_budget("smoke"), 1)
