"""The dynamics cache's config key: precision at its fp32 default does not invalidate older models."""

import json
import os

import numpy as np
import pytest

from docirl.config import get_budget
from docirl.data.transitions import Transitions
from docirl.paper.store import load_or_train_dynamics

TINY = {"members": 3, "elites": 2, "hidden": (8, 8), "weight_decays": (1e-5, 1e-5, 1e-5), "max_steps": 5}


def _data(n=400, seed=0):
    r = np.random.default_rng(seed)
    s = r.normal(size=(n, 11)).astype(np.float32)
    a = r.uniform(-1, 1, (n, 3)).astype(np.float32)
    ends = np.zeros(n, bool)
    ends[99::100] = True
    return Transitions(s, a, s + 0.1 * a.sum(1, keepdims=True), np.zeros(n, np.float32), np.zeros(n, bool), ends)


def test_model_cached_before_the_precision_option_still_loads_for_fp32(tmp_path):
    d, data = str(tmp_path / "dyn"), _data()
    m1 = load_or_train_dynamics("ensemble", data, get_budget("smoke"), 0, d, overrides=TINY, progress=False)
    meta_path = os.path.join(d, "model.json")
    with open(meta_path) as f:
        meta = json.load(f)
    assert meta["config"]["precision"] == "fp32"
    del meta["config"]["precision"]  # as a model.json written before the option existed
    with open(meta_path, "w") as f:
        json.dump(meta, f)
    stamp = os.stat(meta_path).st_mtime_ns
    m2 = load_or_train_dynamics("ensemble", data, get_budget("smoke"), 0, d, overrides=TINY, progress=False)
    assert os.stat(meta_path).st_mtime_ns == stamp  # loaded, not refit (a fit rewrites model.json)
    assert m2.steps_done == m1.steps_done and m2.config.precision == "fp32"
    with pytest.raises(ValueError, match="different config"):
        load_or_train_dynamics("ensemble", data, get_budget("smoke"), 0, d, overrides={**TINY, "precision": "bf16"},
                               progress=False)


def test_the_store_owns_the_model_path_and_the_fit_job(tmp_path):
    from docirl.paper.store import dynamics_dir, fit_job

    root = str(tmp_path)
    expected = os.path.join(root, "smoke", "dynamics", "hopper-medium-v2", "ddm", "seed3")
    assert dynamics_dir(root, "smoke", "hopper-medium-v2", "ddm", 3) == expected
    job = fit_job("ddm", "hopper-medium-v2", get_budget("smoke"), 3, root)
    assert job == dict(kind="ddm", dataset="hopper-medium-v2", budget=get_budget("smoke"), seed=3, directory=expected,
                       device="cpu", overrides={}, replace_stale=False)
    variant = fit_job("ddm", "hopper-medium-v2", get_budget("smoke"), 0, root, overrides={"target": "next"}, variant="ddm-next")
    assert variant["directory"].endswith(os.path.join("hopper-medium-v2", "ddm-next", "seed0"))
    assert variant["overrides"] == {"target": "next"}


def test_cached_model_fits_once_into_its_directory_then_loads(tmp_path):
    from docirl.paper.store import cached_model, dynamics_dir

    data = _data()
    m1 = cached_model("ensemble", "hopper-medium-v2", data, get_budget("smoke"), 0, str(tmp_path), overrides=TINY)
    d = dynamics_dir(str(tmp_path), "smoke", "hopper-medium-v2", "ensemble", 0)
    assert os.path.exists(os.path.join(d, "model.json"))
    stamp = os.path.getmtime(os.path.join(d, "model.json"))
    m2 = cached_model("ensemble", "hopper-medium-v2", data, get_budget("smoke"), 0, str(tmp_path), overrides=TINY)
    assert os.path.getmtime(os.path.join(d, "model.json")) == stamp  # loaded, not refit
    obs, act = data.observations[:5], data.actions[:5]
    assert np.allclose(m1.predict_members(obs, act)[0].detach().numpy(), m2.predict_members(obs, act)[0].detach().numpy())


def test_a_fit_records_its_wall_clock_and_an_old_model_has_none(tmp_path):
    from docirl.paper.store import FIT_TIME_FILE, fit_time

    d = str(tmp_path / "dyn")
    load_or_train_dynamics("ensemble", _data(), get_budget("smoke"), 0, d, overrides=TINY, progress=False)
    record = fit_time(d)
    assert record["seconds"] > 0 and record["steps"] > 0 and record["torch_threads"] >= 1
    os.remove(os.path.join(d, FIT_TIME_FILE))  # as a model cached before fit times were recorded
    assert fit_time(d) is None


def test_a_ddm_cached_before_the_lr_schedule_option_still_loads(tmp_path):
    d, data = str(tmp_path / "ddm"), _data()
    tiny = {"hidden": 16, "emb_dim": 8, "train_steps": 3, "bayesian": False}
    load_or_train_dynamics("ddm", data, get_budget("smoke"), 0, d, overrides=tiny, progress=False)
    meta_path = os.path.join(d, "model.json")
    with open(meta_path) as f:
        meta = json.load(f)
    del meta["config"]["lr_schedule"]  # as a model.json written before the option existed
    with open(meta_path, "w") as f:
        json.dump(meta, f)
    stamp = os.path.getmtime(meta_path)
    m = load_or_train_dynamics("ddm", data, get_budget("smoke"), 0, d, overrides=tiny, progress=False)
    assert os.path.getmtime(meta_path) == stamp and m.config.lr_schedule == "constant"
    with pytest.raises(ValueError, match="different config"):
        load_or_train_dynamics("ddm", data, get_budget("smoke"), 0, d, overrides={**tiny, "lr_schedule": "cosine"},
                               progress=False)


def test_cached_model_refits_a_stale_model_only_when_asked(tmp_path):
    """After a config change the notebooks' loaders (``replace_stale=True``) set the old model aside and
    refit; the default raises with the directory in the message."""
    import warnings

    from docirl.paper.store import StaleResultWarning, cached_model, dynamics_dir

    data, root = _data(), str(tmp_path)
    cached_model("ensemble", "hopper-medium-v2", data, get_budget("smoke"), 0, root, overrides=TINY)
    changed = {**TINY, "max_steps": 6}
    d = dynamics_dir(root, "smoke", "hopper-medium-v2", "ensemble", 0)
    with pytest.raises(ValueError, match="different config"):
        cached_model("ensemble", "hopper-medium-v2", data, get_budget("smoke"), 0, root, overrides=changed)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = cached_model("ensemble", "hopper-medium-v2", data, get_budget("smoke"), 0, root, overrides=changed, replace_stale=True)
    assert m.config.max_steps == 6 and any(issubclass(w.category, StaleResultWarning) for w in caught)
    assert any(name.startswith("seed0.stale-") for name in os.listdir(os.path.dirname(d)))  # set aside, not deleted


def test_seed_ensemble_jobs_pass_replace_stale_on():
    from docirl.experiments.models import SEED_ENSEMBLE_MEMBERS, seed_ensemble_jobs

    jobs = seed_ensemble_jobs("hopper-medium-v2", get_budget("smoke"), 0, "results", replace_stale=True)
    assert len(jobs) == SEED_ENSEMBLE_MEMBERS and all(j["replace_stale"] for j in jobs)
    assert not any(j["replace_stale"] for j in seed_ensemble_jobs("hopper-medium-v2", get_budget("smoke"), 0, "results"))


def test_two_processes_that_need_one_model_fit_it_once_the_second_waits_and_loads_it(tmp_path, monkeypatch):
    """Two campaign workers on two methods of one seed load the same model: the fit lock
    (``fit_lock_directory``) makes the second wait for the first's fit instead of fitting it again.
    Threads stand in for the processes (``flock`` locks each open file, so two threads contend too)."""
    import threading
    import time

    from docirl.dynamics.ensemble import EnsembleDynamics
    from docirl.paper.store import fit_lock_directory
    from docirl.utils import lock_path

    real_fit, fits = EnsembleDynamics.fit, []

    def slow_fit(self, *args, **kwargs):
        fits.append(threading.get_ident())
        time.sleep(0.5)  # long enough for the second thread to arrive while the first fits
        return real_fit(self, *args, **kwargs)

    monkeypatch.setattr(EnsembleDynamics, "fit", slow_fit)
    d, data, models, errors = str(tmp_path / "dyn"), _data(), [], []

    def load():
        try:
            models.append(load_or_train_dynamics("ensemble", data, get_budget("smoke"), 0, d, overrides=TINY,
                                                 progress=False))
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=load) for _ in range(2)]
    for t in threads:
        t.start()
        time.sleep(0.1)
    for t in threads:
        t.join(60)
    assert not errors and len(models) == 2
    assert len(fits) == 1  # fit once: the second thread waited and loaded the first's model
    assert models[0].steps_done == models[1].steps_done > 0
    assert not os.path.exists(lock_path(fit_lock_directory(d)))  # released
