"""IRL runs and the ledger: a completed run is recorded, a recorded run is restored without
computing, a record of another configuration is never used, a damaged record is named."""

import json
import os

import pytest

from tests.irl.irl_helpers import DriftModel

import docirl.experiments.runs as runs_module
from docirl import ledger
from docirl.experiments import run_records
from docirl.experiments.report import learned_vs_true_reward
from docirl.experiments.runs import run_dir, run_experiment, run_state
from docirl.config import get_budget

DATASET = "hopper-medium-v2"
KW = dict(progress=False, overrides={"iterations": 3}, eval_every=2, eval_episodes=1)


def _records(root):
    return list(ledger.iter_records(str(root), kind="irl"))


@pytest.fixture
def recorded(tmp_path, data, expert):
    """One complete smoke run in ``tmp_path/a`` recorded in the ledger ``tmp_path/ledger``."""
    root = str(tmp_path / "ledger")
    summary = run_experiment("mlirl", DATASET, "smoke", 1, str(tmp_path / "a"), dynamics=DriftModel(), data=data,
                             expert=expert, ledger=root, **KW)
    return root, summary


def test_a_completed_run_writes_one_small_record_with_every_row(tmp_path, recorded):
    root, summary = recorded
    (path, record), = _records(root)
    assert os.path.getsize(path) < 200_000
    directory = run_dir(str(tmp_path / "a"), "smoke", DATASET, "mlirl", 1)
    with open(os.path.join(directory, "config.json")) as f:
        assert record["key"] == json.load(f)
    result = record["result"]
    assert result["summary"] == summary
    assert ledger.rows(result["metrics"]) == run_records.read_metrics(os.path.join(directory, "metrics.csv"))
    episodes = result["final_episodes"]
    assert len(episodes["returns"]) == len(episodes["lengths"]) == summary["final_episodes"]
    assert sum(episodes["returns"]) / len(episodes["returns"]) == pytest.approx(summary["final_return_mean"])
    assert result["reward_sample"]["rows"] == len(result["reward_sample"]["learned"]) > 0
    assert record["provenance"]["wall_seconds"] > 0
    assert record["provenance"]["command"].startswith("run_experiment('mlirl'")  # overridden: no CLI for it


def test_a_recorded_run_is_restored_without_computing(tmp_path, recorded, data, expert, monkeypatch):
    root, summary = recorded
    monkeypatch.setattr(runs_module, "build_learner", lambda *a, **k: pytest.fail("restoring must not compute"))
    fresh = str(tmp_path / "fresh")  # a new machine: no results, the ledger only
    assert run_state("mlirl", DATASET, get_budget("smoke"), 1, fresh, data=data, expert=expert, ledger=root) == "missing"  # default config
    again = run_experiment("mlirl", DATASET, "smoke", 1, fresh, dynamics=DriftModel(), data=data, expert=expert,
                           ledger=root, **KW)
    assert again == summary
    old, new = (run_dir(r, "smoke", DATASET, "mlirl", 1) for r in (str(tmp_path / "a"), fresh))
    assert run_records.read_metrics(os.path.join(new, "metrics.csv")) == \
        run_records.read_metrics(os.path.join(old, "metrics.csv"))
    assert not os.path.exists(os.path.join(new, "policy.pt"))
    assert run_records.ledger_source(new)["record"].endswith(".json")
    true_new, learned_new = learned_vs_true_reward(fresh, "smoke", DATASET, "mlirl", 1, expert)
    true_old, learned_old = learned_vs_true_reward(str(tmp_path / "a"), "smoke", DATASET, "mlirl", 1, expert)
    assert (learned_new == learned_old).all() and (true_new == true_old).all()


def test_a_record_of_another_configuration_is_not_used(tmp_path, recorded, data, expert):
    root, _ = recorded
    other = {**KW, "overrides": {"iterations": 2}}
    s = run_experiment("mlirl", DATASET, "smoke", 1, str(tmp_path / "b"), dynamics=DriftModel(), data=data,
                       expert=expert, ledger=root, **other)
    assert s["iterations"] == 2
    assert run_records.ledger_source(run_dir(str(tmp_path / "b"), "smoke", DATASET, "mlirl", 1)) is None
    assert len(_records(root)) == 2  # both configurations recorded side by side


def test_a_damaged_record_is_named_not_recomputed_over(tmp_path, recorded, data, expert):
    root, _ = recorded
    (path, _), = _records(root)
    with open(path) as f:
        text = f.read()
    with open(path, "w") as f:
        f.write(text.replace('"iterations":3', '"iterations":4', 1))
    with pytest.raises(ledger.LedgerError, match=os.path.basename(path)):
        run_experiment("mlirl", DATASET, "smoke", 1, str(tmp_path / "c"), dynamics=DriftModel(), data=data,
                       expert=expert, ledger=root, **KW)


def test_a_run_completed_before_the_ledger_is_recorded_when_read(tmp_path, data, expert):
    out = str(tmp_path / "a")
    s = run_experiment("mlirl", DATASET, "smoke", 1, out, dynamics=DriftModel(), data=data, expert=expert,
                       ledger="", **KW)
    root = str(tmp_path / "ledger")
    assert _records(root) == []
    assert run_experiment("mlirl", DATASET, "smoke", 1, out, dynamics=DriftModel(), data=data, expert=expert,
                          ledger=root, **KW) == s
    (_, record), = _records(root)
    assert record["result"]["summary"] == s and record["result"]["final_episodes"] is None


def test_metrics_with_a_bad_value_or_no_iteration_column_are_named(tmp_path):
    path = tmp_path / "metrics.csv"
    path.write_text("iteration,loss\n1,0.5\n2,245.0x\n")
    with pytest.raises(run_records.FileFormatError, match="metrics.csv: line 3, column 'loss'"):
        run_records.read_metrics(str(path))
    path.write_text("step,loss\n1,0.5\n")
    with pytest.raises(run_records.FileFormatError, match="no 'iteration' column"):
        run_records.read_metrics(str(path))


@pytest.mark.parametrize("damage", ["deleted", "rows missing"])
def test_a_resume_without_every_metrics_row_is_refused(tmp_path, data, expert, damage):
    """A run whose metrics.csv lost rows up to its checkpoint would be summarised (and recorded) with a
    learning curve full of holes: it is refused, naming the file."""
    out = str(tmp_path)
    kw = {**KW, "overrides": {"iterations": 4}}
    assert run_experiment("mlirl", DATASET, "smoke", 1, out, dynamics=DriftModel(), data=data, expert=expert,
                          ledger="", stop_after_iterations=3, **kw) is None
    path = os.path.join(run_dir(out, "smoke", DATASET, "mlirl", 1), "metrics.csv")
    if damage == "deleted":
        os.remove(path)
    else:
        rows = run_records.read_metrics(path)
        run_records.write_metrics(path, [rows[0], rows[2]])
    with pytest.raises(run_records.FileFormatError, match="metrics.csv: the checkpoint is at iteration 3"):
        run_experiment("mlirl", DATASET, "smoke", 1, out, dynamics=DriftModel(), data=data, expert=expert,
                       ledger="", **kw)
    assert not os.path.exists(os.path.join(os.path.dirname(path), "summary.json"))


def test_a_checkpoint_of_another_learner_or_a_list_as_summary_is_named(tmp_path, data, expert):
    import torch

    out = str(tmp_path)
    kw = {**KW, "overrides": {"iterations": 4}}
    assert run_experiment("bc", DATASET, "smoke", 1, out, data=data, expert=expert, ledger="",
                          stop_after_iterations=2, **kw) is None
    bc_ckpt = os.path.join(run_dir(out, "smoke", DATASET, "bc", 1), "checkpoint.pt")
    assert run_experiment("mlirl", DATASET, "smoke", 1, out, dynamics=DriftModel(), data=data, expert=expert,
                          ledger="", stop_after_iterations=2, **kw) is None
    d = run_dir(out, "smoke", DATASET, "mlirl", 1)
    from docirl.utils import atomic_torch_save

    atomic_torch_save(torch.load(bc_ckpt, weights_only=True), os.path.join(d, "checkpoint.pt"))
    with pytest.raises(run_records.FileFormatError, match="checkpoint.pt: not a checkpoint of this run's learner"):
        run_experiment("mlirl", DATASET, "smoke", 1, out, dynamics=DriftModel(), data=data, expert=expert,
                       ledger="", **kw)
    s = run_experiment("bc", DATASET, "smoke", 1, out, data=data, expert=expert, ledger="", **kw)
    summary = os.path.join(run_dir(out, "smoke", DATASET, "bc", 1), "summary.json")
    os.remove(summary + ".sha256")  # an unchecked summary that holds a list
    with open(summary, "w") as f:
        f.write("[]")
    with pytest.raises(run_records.FileFormatError, match="summary.json: expected the run's summary.json"):
        run_experiment("bc", DATASET, "smoke", 1, out, data=data, expert=expert, ledger="", **kw)
    assert s["iterations"] == 4
