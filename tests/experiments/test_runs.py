"""The runner: directory layout, resume, skip-when-complete, dynamics cache, and that the IRL learner
never sees the true reward."""

import csv
import json
import math
import os

import numpy as np
import pytest
import torch

from tests.irl.irl_helpers import DriftModel, tiny_ddm

from docirl.data.transitions import Transitions
from docirl.irl.clare import CLARE
from docirl.paper.store import _config_key, given_model_key, load_or_train_dynamics, model_config_key
from docirl.irl.methods import METHODS, build_learner
from docirl.paper.methods import method_config
from docirl.irl.mlirl import MLIRL
from docirl.experiments.runs import blind, run_dir, run_experiment, run_experiments
import docirl.experiments.runs as runs_module
from docirl.utils import AlreadyRunningError, FileFormatError, directory_lock, lock_path
from docirl.config import get_budget

DATASET = "hopper-medium-v2"


@pytest.fixture(scope="module")
def ddm(data):
    return tiny_ddm(data)


def _rows(directory):
    with open(os.path.join(directory, "metrics.csv")) as f:
        return list(csv.DictReader(f))


def _training_columns(rows, drop=()):
    return [{k: v for k, v in r.items() if not k.startswith("time_") and k not in drop} for r in rows]


def _weights(directory):
    return [torch.load(os.path.join(directory, f), weights_only=True) for f in ("reward.pt", "policy.pt")]


def _same_weights(a, b):
    for da, db in zip(a, b):
        assert da.keys() == db.keys()
        for k in da:
            torch.testing.assert_close(da[k], db[k], rtol=0, atol=0)


KW = dict(progress=False, overrides={"iterations": 3}, eval_every=2, eval_episodes=1)


def test_resume_after_interruption_equals_an_uninterrupted_run(tmp_path, data, expert, ddm):
    """The paper's method with a real (tiny, Bayesian) DDM; interrupted twice, resumed from checkpoints."""
    full = run_experiment("ours", DATASET, "smoke", 0, str(tmp_path / "a"), dynamics=ddm, data=data, expert=expert,
                          **KW)
    b = str(tmp_path / "b")
    assert run_experiment("ours", DATASET, "smoke", 0, b, dynamics=ddm, data=data, expert=expert,
                          stop_after_iterations=1, **KW) is None
    d_b = run_dir(b, "smoke", DATASET, "ours", 0)
    assert len(_rows(d_b)) == 1 and not os.path.exists(os.path.join(d_b, "summary.json"))
    assert run_experiment("ours", DATASET, "smoke", 0, b, dynamics=ddm, data=data, expert=expert,
                          stop_after_iterations=1, **KW) is None
    resumed = run_experiment("ours", DATASET, "smoke", 0, b, dynamics=ddm, data=data, expert=expert, **KW)
    d_a = run_dir(str(tmp_path / "a"), "smoke", DATASET, "ours", 0)
    assert _training_columns(_rows(d_a)) == _training_columns(_rows(d_b))
    _same_weights(_weights(d_a), _weights(d_b))
    strip = lambda s: {k: v for k, v in s.items() if not k.startswith("total_time")}  # noqa: E731
    assert strip(full) == strip(resumed)


def test_layout_skip_when_complete_and_changed_config_refused(tmp_path, data, expert):
    model = DriftModel()
    s1 = run_experiment("mlirl", DATASET, "smoke", 1, str(tmp_path), dynamics=model, data=data, expert=expert, **KW)
    d = run_dir(str(tmp_path), "smoke", DATASET, "mlirl", 1)
    assert d == os.path.join(str(tmp_path), "smoke", "irl", DATASET, "mlirl", "seed1")
    for f in ("config.json", "metrics.csv", "summary.json", "checkpoint.pt", "reward.pt", "policy.pt"):
        assert os.path.exists(os.path.join(d, f)), f
    rows = _rows(d)
    assert len(rows) == 3
    for col in ("time_rollout", "time_sac", "time_reward", "penalty_mean", "reward_loss", "sac_critic_loss"):
        assert all(r[col] != "" for r in rows), col
    evals = [r for r in rows if r["eval_return_mean"] != ""]
    assert [r["iteration"] for r in evals] == ["2.0", "3.0"]
    assert all(math.isfinite(float(r[c])) for r in evals for c in ("reward_corr_expert", "reward_corr_policy"))
    mtime, calls = os.path.getmtime(os.path.join(d, "summary.json")), model.calls
    assert run_experiment("mlirl", DATASET, "smoke", 1, str(tmp_path), dynamics=model, data=data,
                          expert=expert, **KW) == s1
    assert model.calls == calls and os.path.getmtime(os.path.join(d, "summary.json")) == mtime
    with pytest.raises(ValueError, match="different configuration"):
        run_experiment("mlirl", DATASET, "smoke", 1, str(tmp_path), dynamics=model, data=data, expert=expert,
                       **{**KW, "overrides": {"iterations": 4}})
    with open(os.path.join(d, "config.json")) as f:
        assert json.load(f)["method_config"]["learner"]["penalty"]["kind"] == "ensemble_std"
    with pytest.warns(UserWarning, match="differs in \\['method_config'\\]"):
        s4 = run_experiment("mlirl", DATASET, "smoke", 1, str(tmp_path), dynamics=model, data=data, expert=expert,
                            replace_stale=True, **{**KW, "overrides": {"iterations": 4}})
    assert s4["iterations"] == 4
    stale = [p for p in os.listdir(os.path.dirname(d)) if p.startswith("seed1.stale-")]
    assert len(stale) == 1  # the old run is set aside, not deleted
    with open(os.path.join(os.path.dirname(d), stale[0], "summary.json")) as f:
        assert json.load(f) == s1


def test_a_run_records_its_models_config_and_goes_stale_when_the_model_changes(tmp_path, data, expert):
    """A cached run is reused only with the dynamics model it was made with: the config.json
    records the model's resolved config (not only its kind and overrides), so a changed model
    default or a model of another config makes the run stale (raised, or set aside)."""
    from dataclasses import replace as dc_replace

    from docirl.dynamics.ddm import DDMConfig

    class ConfiguredDrift(DriftModel):
        def __init__(self, config):
            super().__init__()
            self.config = config

    first, other = DDMConfig(), dc_replace(DDMConfig(), sigma_max=DDMConfig().sigma_max / 4)
    s1 = run_experiment("mlirl", DATASET, "smoke", 1, str(tmp_path), dynamics=ConfiguredDrift(first), data=data,
                        expert=expert, **KW)
    d = run_dir(str(tmp_path), "smoke", DATASET, "mlirl", 1)
    with open(os.path.join(d, "config.json")) as f:
        recorded = json.load(f)["dynamics"]
    assert recorded["given"] == "ConfiguredDrift" and recorded["config"]["sigma_max"] == first.sigma_max
    assert run_experiment("mlirl", DATASET, "smoke", 1, str(tmp_path), dynamics=ConfiguredDrift(first), data=data,
                          expert=expert, **KW) == s1  # the same model: the cached run
    with pytest.raises(ValueError, match="differs in \\['dynamics'\\]"):
        run_experiment("mlirl", DATASET, "smoke", 1, str(tmp_path), dynamics=ConfiguredDrift(other), data=data,
                       expert=expert, **KW)
    # the store's path: the key is the config load_or_train_dynamics builds, so it moves with a default
    assert model_config_key("ddm", get_budget("smoke"), 0) != model_config_key("ddm", get_budget("smoke"), 0, {"sigma_max": 1.0})
    assert model_config_key("ddm", get_budget("smoke"), 0)["sigma_max"] == DDMConfig().sigma_max
    assert model_config_key("ddm", get_budget("smoke"), 0) != model_config_key("ddm", get_budget("smoke"), 1)  # the seed initialises it


def _with_rewards(t: Transitions, rewards) -> Transitions:
    return Transitions(t.observations, t.actions, t.next_observations, np.asarray(rewards, np.float32),
                       t.terminals, t.timeouts, meta=dict(t.meta))


@pytest.mark.parametrize("method", sorted(METHODS))
def test_learner_numbers_do_not_depend_on_the_rewards_column(method, data, expert):
    """Every method of Tables II and III: rewards NaN, garbage or true give identical training
    numbers, all finite."""
    mc = method_config(method, DATASET, get_budget("smoke"))
    rng = np.random.default_rng(0)
    runs = []
    for fill in ("true", "nan", "garbage"):
        if fill == "true":
            d, e = data, expert
        elif fill == "nan":
            d, e = blind(data), blind(expert)
        else:
            d, e = (_with_rewards(t, rng.normal(0, 1e3, len(t))) for t in (data, expert))
        learner = build_learner(mc, d, e, DriftModel(), "hopper", seed=3)
        runs.append([learner.step() for _ in range(2)])
        runs[-1].append({k: float(v.abs().sum()) for k, v in learner.policy.state_dict().items()})
    clean = [[{k: v for k, v in m.items() if not k.startswith("time_")} for m in r] for r in runs]
    assert clean[0] == clean[1] == clean[2]
    assert all(math.isfinite(v) for m in clean[0] for v in m.values())


def test_runner_blinds_the_learner(tmp_path, data, expert):
    """The runner with garbage instead of true rewards trains identically (only evaluation's reward
    correlation on the expert data, which reads the given rewards, differs)."""
    rng = np.random.default_rng(1)
    out = {}
    for name, (d, e) in {"true": (data, expert),
                         "garbage": tuple(_with_rewards(t, rng.normal(0, 50, len(t))) for t in (data, expert))}.items():
        run_experiment("mlirl", DATASET, "smoke", 0, str(tmp_path / name), dynamics=DriftModel(), data=d,
                       expert=e, **KW)
        out[name] = run_dir(str(tmp_path / name), "smoke", DATASET, "mlirl", 0)
    drop = ("reward_corr_expert",)
    assert _training_columns(_rows(out["true"]), drop) == _training_columns(_rows(out["garbage"]), drop)
    _same_weights(_weights(out["true"]), _weights(out["garbage"]))
    with pytest.raises(ValueError, match="true rewards"):
        run_experiment("mlirl", DATASET, "smoke", 0, str(tmp_path / "nan"), dynamics=DriftModel(),
                       data=blind(data), expert=expert, **KW)


def test_dynamics_are_trained_once_and_cached(tmp_path, data):
    tiny = {"members": 3, "elites": 2, "hidden": (16, 16), "weight_decays": (1e-5, 1e-5, 1e-5), "max_steps": 10}
    d = str(tmp_path / "dyn")
    m1 = load_or_train_dynamics("ensemble", blind(data), get_budget("smoke"), 0, d, overrides=tiny, progress=False)
    assert os.path.exists(os.path.join(d, "model.json")) and os.path.exists(os.path.join(d, "fit_history.json"))
    stamp = os.stat(os.path.join(d, "model.json")).st_mtime_ns
    m2 = load_or_train_dynamics("ensemble", blind(data), get_budget("smoke"), 0, d, overrides=tiny, progress=False)
    assert os.stat(os.path.join(d, "model.json")).st_mtime_ns == stamp  # loaded, not refit
    o, a = data.observations[:7], data.actions[:7]
    for k in ("ensemble_std", "mopo_max_std"):
        torch.testing.assert_close(m1.uncertainty(o, a)[k], m2.uncertainty(o, a)[k])
    assert m2.steps_done == m1.steps_done
    # a run's key of this model (store path and given path) is the comparable config the store wrote
    with open(os.path.join(d, "model.json")) as f:
        saved = _config_key(json.load(f)["config"])
    assert model_config_key("ensemble", get_budget("smoke"), 0, tiny) == saved == given_model_key(m2)["config"]
    with pytest.raises(ValueError, match="different config"):
        load_or_train_dynamics("ensemble", data, get_budget("smoke"), 0, d, overrides={**tiny, "max_steps": 11}, progress=False)
    with pytest.raises(KeyError, match="unknown dynamics kind"):
        load_or_train_dynamics("gp", data, get_budget("smoke"), 0, d)
    other = data.subset(slice(0, len(data) - 1))  # different data behind the same directory
    with pytest.raises(ValueError, match="other data"):
        load_or_train_dynamics("ensemble", other, get_budget("smoke"), 0, d, overrides=tiny, progress=False)
    with pytest.warns(UserWarning, match="other data"):
        m3 = load_or_train_dynamics("ensemble", other, get_budget("smoke"), 0, d, overrides=tiny, progress=False,
                                    replace_stale=True)
    assert m3.steps_done == 10 and len([p for p in os.listdir(tmp_path) if p.startswith("dyn.stale-")]) == 1
    assert load_or_train_dynamics("ensemble", other, get_budget("smoke"), 0, d, overrides=tiny, progress=False).steps_done == 10


def test_fingerprint_ignores_rewards_but_not_states(data):
    assert blind(data).fingerprint() == data.fingerprint()
    moved = data.subset(slice(None))
    moved.observations = moved.observations + 1e-3
    assert moved.fingerprint() != data.fingerprint()


def test_an_alias_resolves_to_the_same_run(tmp_path, data, expert):
    kw = {**KW, "overrides": {"iterations": 1}, "eval_every": 1}
    s1 = run_experiment("clare+ddm+tsr", DATASET, "smoke", 0, str(tmp_path), dynamics=DriftModel(), data=data,
                        expert=expert, **kw)
    model = DriftModel()
    assert run_experiment("clare+ddm+tsr-stability", DATASET, "smoke", 0, str(tmp_path), dynamics=model,
                          data=data, expert=expert, **kw) == s1
    assert model.calls == 0 and s1["method"] == "clare+ddm+tsr-stability"


def test_run_experiments_in_workers_equal_serial_runs(tmp_path):
    """Two runs in two worker processes give the numbers of the same runs one at a time, and the
    dynamics model they share is fitted once (registry data at smoke budget)."""
    runs = [("mlirl", DATASET, 0), ("clare", DATASET, 0)]
    par = run_experiments(runs, "smoke", str(tmp_path / "par"), workers=2, progress=False)
    ser = run_experiments(runs[1:], "smoke", str(tmp_path / "ser"), workers=1, progress=False)
    strip = lambda s: {k: v for k, v in s.items() if not k.startswith("total_time")}  # noqa: E731
    assert strip(par[runs[1]]) == strip(ser[runs[1]])
    assert par[runs[0]]["method"] == "mlirl" and par[runs[0]]["iterations"] >= 1
    dyn = os.path.join(str(tmp_path / "par"), "smoke", "dynamics", DATASET)
    assert os.listdir(dyn) == ["ensemble"] and os.listdir(os.path.join(dyn, "ensemble")) == ["seed0"]


def test_a_planted_checkpoint_does_not_run_on_resume(tmp_path, data, expert, plant_payload):
    """A checkpoint.pt holding an object whose unpickling runs code: refused naming the file."""
    ckpt = os.path.join(run_dir(str(tmp_path), "smoke", DATASET, "mlirl", 0), "checkpoint.pt")
    marker = plant_payload(ckpt, name="mlirl", iteration=1)
    with pytest.raises(FileFormatError, match=rf"{ckpt}: refused to load: .*could run code; expected an IRL"):
        run_experiment("mlirl", DATASET, "smoke", 0, str(tmp_path), dynamics=DriftModel(), data=data,
                       expert=expert, **KW)
    assert not os.path.exists(marker)


def test_a_truncated_checkpoint_or_config_is_named(tmp_path, data, expert):
    kw = dict(dynamics=DriftModel(), data=data, expert=expert, **KW)
    assert run_experiment("mlirl", DATASET, "smoke", 0, str(tmp_path), stop_after_iterations=1, **kw) is None
    d = run_dir(str(tmp_path), "smoke", DATASET, "mlirl", 0)
    ckpt, cfg = os.path.join(d, "checkpoint.pt"), os.path.join(d, "config.json")
    good = open(ckpt, "rb").read()
    with open(ckpt, "wb") as f:
        f.write(good[: len(good) // 3])
    with pytest.raises(FileFormatError, match=rf"{ckpt}: its bytes do not match the sha256"):
        run_experiment("mlirl", DATASET, "smoke", 0, str(tmp_path), **kw)
    os.remove(ckpt + ".sha256")  # a checkpoint written before checksums: torch's own error, named
    with pytest.raises(FileFormatError, match=rf"{ckpt}: not a readable torch file \(truncated or corrupt"):
        run_experiment("mlirl", DATASET, "smoke", 0, str(tmp_path), **kw)
    text = open(cfg).read()
    with open(cfg, "w") as f:
        f.write(text[: len(text) // 2])
    with pytest.raises(FileFormatError, match=rf"{cfg}: not valid JSON"):
        run_experiment("mlirl", DATASET, "smoke", 0, str(tmp_path), **kw)


class _Killed(BaseException):
    """A kill -9 stand-in: nothing catches it."""


@pytest.mark.parametrize("method", ["mlirl", "clare"])
@pytest.mark.parametrize("kill", ["before_checkpoint", "after_checkpoint"])
def test_a_kill_at_the_checkpoint_loses_no_learning_curve_row(tmp_path, monkeypatch, data, expert, method, kill):
    """Killed just before or just after iteration 2's checkpoint is written, then resumed: every
    iteration has exactly one row, the same rows as an uninterrupted run (checkpoint first, then
    metrics.csv, lost iteration 2's row forever on a kill between the two)."""
    full = run_dir(str(tmp_path / "a"), "smoke", DATASET, method, 0)
    run_experiment(method, DATASET, "smoke", 0, str(tmp_path / "a"), dynamics=DriftModel(), data=data,
                   expert=expert, **KW)
    real_save = runs_module.atomic_torch_save
    state = {"killed": False}

    def save_then_maybe_die(obj, path):
        die = path.endswith("checkpoint.pt") and obj["iteration"] == 2 and not state["killed"]
        if die and kill == "before_checkpoint":
            state["killed"] = True
            raise _Killed
        real_save(obj, path)
        if die:
            state["killed"] = True
            raise _Killed

    monkeypatch.setattr(runs_module, "atomic_torch_save", save_then_maybe_die)
    b = str(tmp_path / "b")
    with pytest.raises(_Killed):
        run_experiment(method, DATASET, "smoke", 0, b, dynamics=DriftModel(), data=data, expert=expert, **KW)
    run_experiment(method, DATASET, "smoke", 0, b, dynamics=DriftModel(), data=data, expert=expert, **KW)
    rows = _rows(run_dir(b, "smoke", DATASET, method, 0))
    assert [float(r["iteration"]) for r in rows] == [1.0, 2.0, 3.0]
    assert _training_columns(rows) == _training_columns(_rows(full))


def test_run_experiments_runs_an_aliased_run_once(tmp_path, monkeypatch):
    """``ours`` and its alias ``ours-stability`` share one run directory: one job, not two writers."""
    calls = []

    def record(fn, jobs, workers, **kw):
        calls.append((fn.__name__, list(jobs)))
        return [{"job": j} for j in jobs]

    monkeypatch.setattr(runs_module, "run_jobs", record)
    out = run_experiments([("ours", DATASET, 0), ("ours-stability", DATASET, 0), ("mlirl", DATASET, 0),
                           ("ours", DATASET, 0)], "smoke", out_dir=str(tmp_path), workers=1, progress=False)
    irl = dict(calls)["run_experiment"]
    assert [(j["method"], j["seed"]) for j in irl] == [("ours-stability", 0), ("mlirl", 0)]
    assert list(out) == [("ours-stability", DATASET, 0), ("mlirl", DATASET, 0)]
    assert len({run_dir(str(tmp_path), "smoke", j["dataset"], j["method"], j["seed"]) for j in irl}) == len(irl)


def test_a_run_directory_in_use_is_refused_before_any_write(tmp_path, data, expert):
    d = run_dir(str(tmp_path), "smoke", DATASET, "mlirl", 0)
    with directory_lock(d):  # another process (the same pid here) is running this run
        with pytest.raises(AlreadyRunningError, match=rf"{d}: already running"):
            run_experiment("mlirl", DATASET, "smoke", 0, str(tmp_path), dynamics=DriftModel(), data=data,
                           expert=expert, **KW)
        assert not os.path.exists(d)
    assert run_experiment("mlirl", DATASET, "smoke", 0, str(tmp_path), dynamics=DriftModel(), data=data,
                          expert=expert, **KW)["iterations"] == 3
    assert not os.path.exists(lock_path(d))
