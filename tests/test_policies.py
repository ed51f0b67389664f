"""Committed behaviour policies load and act; selection and pruning work on a fake training run."""

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from docirl import policies
from docirl.envs import get_task, make_env
from docirl.policies import ASSETS_DIR, LEVELS, committed_tasks, load
from docirl.policies.select import (
    SelectionError, prune_snapshots, read_curve, select_policies, snapshots, write_assets,
)
from docirl.rl.sac import TanhGaussianActor


# ---- committed assets ---------------------------------------------------------------------------

def test_every_committed_task_has_working_policies():
    """Every task with an assets folder has all levels; each runs a real episode. A missing file
    fails (never skips)."""
    for task in committed_tasks():
        spec = get_task(task)
        assert (ASSETS_DIR / task / "curve.csv").is_file(), f"{task}: curve.csv missing"
        for level in LEVELS:
            pol = load(task, level)
            assert pol.info["task"] == task and pol.info["level"] == level
            assert pol.info["env_id"] == spec.gym_id and pol.obs_dim == spec.obs_dim
            assert math.isfinite(pol.info["return_mean"]) and pol.info["eval_episodes"] >= 10
            env = make_env(task)
            obs, _ = env.reset(seed=0)
            total = 0.0
            for _ in range(50):
                a = pol.act(obs)
                assert a.shape == (spec.act_dim,) and np.all(np.abs(a) <= 1.0)
                obs, rew, term, trunc, _ = env.step(a)
                total += rew
                if term or trunc:
                    break
            assert math.isfinite(total)
            env.close()
        expert, medium = load(task, "expert"), load(task, "medium")
        assert medium.info["return_mean"] < expert.info["return_mean"]
        if not expert.info["provisional"]:  # the final selection keeps the medium at 25-50 % of the expert
            assert 0.25 <= medium.info["return_mean"] / expert.info["return_mean"] <= 0.5, task


def test_hopper_policies_are_committed():
    """Hopper is the task every budget uses; its policies must be committed."""
    assert "hopper" in committed_tasks(), (
        f"no {ASSETS_DIR / 'hopper'}; run `make behaviour-policies` (train + docirl.policies.select)")


# ---- a fake run: snapshots whose policies are constant actions with known Hopper returns -----------
# Deterministic returns of constant actions in Hopper-v5 (about, over seeds): a=(0,0,0.5) 231,
# (0.3,0,0.2) 213, (0.3,0,0.5) 151 (65 % of 231: outside the medium window), (0,0.3,0.5) 72 (31 %),
# (-0.2,0,0.5) 16.
FAKE = {  # step: (constant action, curve return written to curve.csv)
    10: ((-0.2, 0.0, 0.5), 10.0),
    20: ((0.0, 0.3, 0.5), 60.0),
    30: ((0.3, 0.0, 0.5), 77.0),   # nearest the curve's 1/3 target, but really 65 % of the expert
    40: ((0.0, 0.0, 0.5), 220.0),  # the real expert
    50: ((0.3, 0.0, 0.2), 250.0),  # top of the curve, worse when re-evaluated
}


def _constant_actor(action, hidden=(8, 8)) -> TanhGaussianActor:
    actor = TanhGaussianActor(11, 3, hidden)
    with torch.no_grad():
        for p in actor.parameters():
            p.zero_()
        actor.trunk[-1].bias[:3] = torch.atanh(torch.tensor(action))
    return actor


def _fake_run(root, entries=FAKE):
    run = root / "run"
    (run / "snapshots").mkdir(parents=True)
    with open(run / "curve.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "episodes", "return_mean", "return_std"])
        for step, (action, ret) in entries.items():
            torch.save(_constant_actor(action).state_dict(), run / "snapshots" / f"actor_{step:07d}.pt")
            w.writerow([step, step, ret, 1.0])
    (run / "config.json").write_text(json.dumps({"seed": 3}))
    return run


def test_select_and_write_assets_on_fake_run(tmp_path):
    run = _fake_run(tmp_path)
    picks = select_policies("hopper", run, episodes=2, report_episodes=2, expert_candidates=2,
                            medium_candidates=2)
    assert picks["expert"].step == 40  # re-evaluation beats the curve's favourite (step 50)
    assert picks["medium"].step == 20  # step 30 is nearer on the curve but outside 25-50 %
    ratio = picks["medium"].select_returns.mean() / picks["expert"].select_returns.mean()
    assert 0.25 <= ratio <= 0.5
    infos = write_assets("hopper", run, picks, provisional=True, assets_dir=tmp_path / "assets")
    assert infos["expert"]["provisional"] is True and infos["expert"]["training_steps"] == 40
    assert infos["medium"]["seed"] == 3 and infos["medium"]["hidden"] == [8, 8]
    assert (tmp_path / "assets/hopper/curve.csv").read_text() == (run / "curve.csv").read_text()
    assert not list((tmp_path / "assets/hopper").glob("*.tmp"))

    pol = load("hopper", "expert", assets_dir=tmp_path / "assets")
    assert pol.info == json.loads((tmp_path / "assets/hopper/expert.json").read_text())
    obs = np.random.default_rng(0).normal(size=(4, 11))
    np.testing.assert_allclose(pol.act(obs), np.tile([0.0, 0.0, 0.5], (4, 1)), atol=1e-6)
    np.testing.assert_allclose(pol.act(obs[0]), [0.0, 0.0, 0.5], atol=1e-6)
    assert committed_tasks(tmp_path / "assets") == ["hopper"]


def test_expert_is_the_reliable_candidate_not_the_best_mean(tmp_path, monkeypatch):
    # step 50 has the higher mean but falls in 4 of 30 episodes; step 40 never falls
    import docirl.policies.select as select
    returns = {40: np.full(30, 210.0), 50: np.r_[np.full(26, 250.0), np.zeros(4)],  # means 210 vs 217
               10: np.full(30, 16.0), 20: np.full(30, 72.0), 30: np.full(30, 151.0)}
    monkeypatch.setattr(select, "evaluate_snapshot", lambda task, path, episodes, seed: returns[
        int(Path(path).stem.split("_")[1])][:episodes])
    picks = select.select_policies("hopper", _fake_run(tmp_path), expert_candidates=2, medium_candidates=3,
                                   finalist_episodes=0)
    assert picks["expert"].step == 40 and picks["medium"].step == 20
    assert select.expert_score(returns[50]) < select.expert_score(returns[40]) < returns[50].mean()
    with pytest.raises(ValueError, match="non-empty 1-d"):
        select.expert_score(np.array([]))


def test_finalists_extra_episodes_catch_a_rare_fall(tmp_path, monkeypatch):
    # on the first 30 episodes step 50 never falls and beats step 40; on the 100 more it falls in 1 of 5
    import docirl.policies.select as select
    first = {40: np.full(30, 210.0), 50: np.full(30, 250.0), 10: np.full(30, 16.0), 20: np.full(30, 72.0),
             30: np.full(30, 151.0)}
    later = {40: np.full(100, 210.0), 50: np.tile([250.0, 250.0, 250.0, 250.0, 0.0], 20)}
    seeds = []

    def fake_eval(task, path, episodes, seed):
        seeds.append(seed)
        step = int(Path(path).stem.split("_")[1])
        if seed == select.REPORT_SEED:
            return first[step][:episodes]
        return (first if seed == select.SELECT_SEED else later)[step][:episodes]

    monkeypatch.setattr(select, "evaluate_snapshot", fake_eval)
    kw = dict(episodes=30, report_episodes=5, expert_candidates=2, medium_candidates=3)
    assert select.select_policies("hopper", _fake_run(tmp_path), expert_finalists=1, **kw)["expert"].step == 50
    picks = select.select_policies("hopper", _fake_run(tmp_path / "b"), expert_finalists=2, **kw)
    assert picks["expert"].step == 40 and picks["expert"].select_returns.size == 130
    assert select.SELECT_SEED + 30 in seeds  # the extra episodes are new seeds, not the first round's again
    with pytest.raises(ValueError, match="REPORT_SEED"):
        select.select_policies("hopper", _fake_run(tmp_path / "c"), finalist_episodes=20_000, **kw)


def test_medium_comes_from_before_the_expert(tmp_path):
    # step 60 repeats step 20's policy and sits nearer the curve's 1/3 target: a late iterate that
    # collapsed to a medium return; the medium must be the partially trained step 20
    run = _fake_run(tmp_path, {**FAKE, 60: ((0.0, 0.3, 0.5), 72.0)})
    picks = select_policies("hopper", run, episodes=1, report_episodes=1, expert_candidates=2,
                            medium_candidates=3)
    assert (picks["expert"].step, picks["medium"].step) == (40, 20)
    late_expert = _fake_run(tmp_path / "late", {s: FAKE[s] for s in (10, 40)} | {5: ((0.0, 0.0, 0.5), 230.0)})
    with pytest.raises(SelectionError, match="no snapshot before the expert's"):
        select_policies("hopper", late_expert, episodes=1, report_episodes=1, expert_candidates=1)


def test_select_fails_clearly_without_a_medium(tmp_path):
    run = _fake_run(tmp_path, {s: FAKE[s] for s in (10, 30, 40)})
    with pytest.raises(SelectionError, match=r"no medium snapshot within \[25%, 50%\].*step 30"):
        select_policies("hopper", run, episodes=1, report_episodes=1, expert_candidates=1)


def test_select_cli(tmp_path):
    run = _fake_run(tmp_path, {s: FAKE[s] for s in (20, 40)})
    out = subprocess.run(
        [sys.executable, "-m", "docirl.policies.select", "--task", "hopper", "--run", str(run),
         "--episodes", "1", "--report-episodes", "1", "--assets", str(tmp_path / "a")],
        capture_output=True, text=True, check=True)
    assert "hopper/expert: step 40" in out.stdout and "hopper/medium: step 20" in out.stdout
    assert json.loads((tmp_path / "a/hopper/medium.json").read_text())["provisional"] is False


def test_select_pinned_medium(tmp_path):
    run = _fake_run(tmp_path)
    kw = dict(episodes=1, report_episodes=1, expert_candidates=2)
    # step 10 would never be found by the search (its curve return is far from 1/3), but pinned it is checked
    with pytest.raises(SelectionError, match=r"no medium snapshot within.*step 10"):
        select_policies("hopper", run, medium_step=10, **kw)
    with pytest.raises(SelectionError, match="medium_step=40 is not a snapshot"):
        select_policies("hopper", run, medium_step=40, **kw)  # the expert itself
    assert select_policies("hopper", run, medium_step=20, medium_candidates=1, **kw)["medium"].step == 20
    # a provisional pick may skip the bounds (the expert still trains); only with a pinned medium
    assert select_policies("hopper", run, medium_step=10, check_medium_bounds=False, **kw)["medium"].step == 10
    with pytest.raises(ValueError, match="needs a pinned medium_step"):
        select_policies("hopper", run, check_medium_bounds=False, **kw)


def test_select_cli_keep_medium_leaves_the_medium_files_alone(tmp_path):
    run = _fake_run(tmp_path, {s: FAKE[s] for s in (10, 20, 40)})
    cli = [sys.executable, "-m", "docirl.policies.select", "--task", "hopper", "--run", str(run),
           "--episodes", "1", "--report-episodes", "1", "--assets", str(tmp_path / "a")]
    missing = subprocess.run(cli + ["--keep-medium"], capture_output=True, text=True)
    assert missing.returncode != 0 and "medium.json does not exist" in missing.stderr
    subprocess.run(cli, capture_output=True, text=True, check=True)
    medium = (tmp_path / "a/hopper/medium.json").read_bytes()
    out = subprocess.run(cli + ["--keep-medium", "--provisional"], capture_output=True, text=True, check=True)
    assert "hopper/medium: kept the committed step 20" in out.stdout
    assert (tmp_path / "a/hopper/medium.json").read_bytes() == medium  # datasets keyed on it stay valid
    assert json.loads(medium)["fraction_of_expert"] == pytest.approx(72 / 231, abs=0.1)
    # an early provisional pick outside the bounds is written with a warning; keeping it is refused
    early = subprocess.run(cli + ["--provisional", "--medium-step", "10"], capture_output=True, text=True, check=True)
    assert "warning: hopper/medium is" in early.stdout
    kept = subprocess.run(cli + ["--keep-medium", "--provisional"], capture_output=True, text=True)
    assert kept.returncode != 0 and "no medium snapshot within" in kept.stderr
    assert json.loads((tmp_path / "a/hopper/expert.json").read_text())["provisional"] is True


def test_select_refuses_a_run_of_another_task_before_evaluating(tmp_path, monkeypatch):
    """``select --task walker2d`` on a hopper run: refused by the task its config.json records, and for
    older runs without one by the snapshots' obs/act dims (was: a matmul shape error mid-evaluation)."""
    import docirl.policies.select as select

    def no_evaluation(*args, **kwargs):
        raise AssertionError("evaluated a snapshot of the wrong task")

    monkeypatch.setattr(select, "evaluate_snapshot", no_evaluation)
    run = _fake_run(tmp_path, {s: FAKE[s] for s in (20, 40)})  # config.json without a task: old run
    with pytest.raises(ValueError, match=r"actor_0000040.pt: the actor takes obs_dim=11, act_dim=3, task "
                                         r"'walker2d' has obs_dim=17, act_dim=6"):
        select.main(["--task", "walker2d", "--run", str(run), "--assets", str(tmp_path / "a")])
    (run / "config.json").write_text(json.dumps({"seed": 3, "task": "walker2d"}))
    with pytest.raises(ValueError, match=r"a training run of task 'walker2d' \(.*config.json\), not 'hopper'"):
        select.main(["--task", "hopper", "--run", str(run), "--assets", str(tmp_path / "a")])
    assert not (tmp_path / "a").exists()


def test_train_records_the_task_and_refuses_a_planted_checkpoint(tmp_path, plant_payload):
    from docirl.policies import train

    out = tmp_path / "run"
    train.main(["--task", "hopper", "--out", str(out), "--steps", "5"])
    assert json.loads((out / "config.json").read_text())["task"] == "hopper"
    with pytest.raises(ValueError, match=r"config.json: this run was started with \{'task': 'hopper', "
                                         r"'env_id': 'Hopper-v5'\}, not \{'task': 'walker2d'"):
        train.main(["--task", "walker2d", "--out", str(out), "--steps", "5"])
    planted = tmp_path / "planted"
    marker = plant_payload(planted / "checkpoint.pt", step=1)
    with pytest.raises(ValueError, match=rf"{planted / 'checkpoint.pt'}: refused to load"):
        train.main(["--task", "hopper", "--out", str(planted), "--steps", "5"])
    assert not os.path.exists(marker)


def test_prune_snapshots(tmp_path):
    run = tmp_path / "run"
    (run / "snapshots").mkdir(parents=True)
    curve = {10: 5.0, 20: 400.0, 30: 90.0, 40: 110.0, 50: 1000.0, 60: 100.0}
    with open(run / "curve.csv", "w") as f:
        f.write("step,return_mean\n" + "".join(f"{s},{r}\n" for s, r in curve.items()))
    for s in [*curve, 70]:  # step 70: written, not yet in the curve
        torch.save({}, run / "snapshots" / f"actor_{s:07d}.pt")
    removed = prune_snapshots(run)
    # best so far 1000 -> threshold 250: steps 10, 30, 40 go; 60 is below too but 70 is the latest
    assert sorted(p.name for p in removed) == ["actor_0000010.pt", "actor_0000030.pt",
                                              "actor_0000040.pt", "actor_0000060.pt"]
    assert sorted(snapshots(run)) == [20, 50, 70]
    assert prune_snapshots(run) == []
    assert read_curve(run)[50] == 1000.0


# ---- loading and acting ---------------------------------------------------------------------------

def test_load_errors(tmp_path):
    with pytest.raises(KeyError, match=r"unknown task 'pendulum'.*'hopper'"):
        load("pendulum", "expert")
    with pytest.raises(KeyError, match=r"unknown behaviour level 'random'.*\['medium', 'expert'\]"):
        load("hopper", "random")
    with pytest.raises(FileNotFoundError, match=r"hopper/expert\.pt.*make behaviour-policies"):
        load("hopper", "expert", assets_dir=tmp_path)
    (tmp_path / "hopper").mkdir()
    torch.save(_constant_actor((0.0, 0.0, 0.0), hidden=(4,)).state_dict(), tmp_path / "hopper/expert.pt")
    with pytest.raises(FileNotFoundError, match=r"expert\.json"):
        load("hopper", "expert", assets_dir=tmp_path)
    info = {k: None for k in policies.INFO_KEYS}
    info.update(obs_dim=11, act_dim=3, hidden=[8, 8], task="hopper", level="expert")
    (tmp_path / "hopper/expert.json").write_text(json.dumps(info))
    with pytest.raises(ValueError, match=r"do not match the architecture.*hidden=\[8, 8\]"):
        load("hopper", "expert", assets_dir=tmp_path)
    (tmp_path / "hopper/expert.json").write_text(json.dumps({"obs_dim": 11}))
    with pytest.raises(ValueError, match=r"expert.json: missing key\(s\) \['task'"):
        load("hopper", "expert", assets_dir=tmp_path)


def test_behaviour_policy_stochastic_act():
    torch.manual_seed(0)
    actor = TanhGaussianActor(11, 3, (16,))
    pol = policies.BehaviourPolicy(actor, {"task": "hopper", "level": "expert"})
    obs = np.random.default_rng(1).normal(size=(256, 11)).astype(np.float32)
    det = pol.act(obs)
    np.testing.assert_allclose(det, actor.act(torch.from_numpy(obs)).numpy(), atol=1e-6)
    a1 = pol.act(obs, deterministic=False, rng=np.random.default_rng(5))
    a2 = pol.act(obs, deterministic=False, rng=np.random.default_rng(5))
    a3 = pol.act(obs, deterministic=False, rng=torch.Generator().manual_seed(5))
    a4 = pol.act(obs, deterministic=False, rng=torch.Generator().manual_seed(5))
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(a3, a4)
    assert a1.dtype == np.float32 and np.all(np.abs(a1) <= 1.0)
    assert np.abs(a1 - det).mean() > 0.05  # really stochastic
    with pytest.raises(ValueError, match=r"obs must be \[11\] or \[B, 11\], got shape \(2, 5\)"):
        pol.act(np.zeros((2, 5)))


def test_policies_package_import_is_light():
    code = ("import sys, docirl.policies; "
            "print(any(m in sys.modules for m in ('torch', 'gymnasium', 'mujoco')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
