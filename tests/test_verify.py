"""verify: recomputing a record's beginning reproduces it on this machine, and a record whose numbers
were changed (and re-signed) is caught."""

import json
import math

import pytest

from docirl import ledger
from docirl import campaign
from docirl.config import get_budget
from docirl import verify


@pytest.fixture(scope="module")
def smoke_ledger(tmp_path_factory):
    root, results = str(tmp_path_factory.mktemp("ledger")), str(tmp_path_factory.mktemp("results"))
    for table, kind, name in (("Table I", "dynamics", "ensemble"), ("Table II", "irl", "mlirl")):
        assert campaign.compute_cell(table, kind, "hopper-medium-v2", name, 0, "smoke", results,
                                     ledger_path=root) == "recorded"
    return root, results


def test_records_recomputed_on_this_machine_agree(smoke_ledger):
    root, results = smoke_ledger
    rows = verify.verify_sample("smoke", 2, results, root, irl_iterations=1, dynamics_steps=100)
    assert sorted(r["kind"] for r in rows) == ["dynamics", "irl"]
    for r in rows:
        assert r["verdict"] == "ok" and r["compared"] > 10 and r["rel"] == 0.0 and r["same cpu"] is True
    (irl,) = [r for r in rows if r["kind"] == "irl"]
    assert irl["first iteration"]["rel"] == 0.0 and 0 < irl["first iteration, SAC"]["compared"] < irl["compared"]


def test_a_changed_and_re_signed_number_is_caught(smoke_ledger, tmp_path):
    root, results = smoke_ledger
    (path, record), = [(p, r) for p, r in ledger.iter_records(root, "smoke", "irl")]
    record["result"]["metrics"]["reward_loss"][0] += 1.0
    record["sha256"] = ledger.body_digest(record)
    forged = tmp_path / "forged"
    target = forged / path[len(root):].lstrip("/")
    target.parent.mkdir(parents=True)
    target.write_text(json.dumps(record))
    (row,) = verify.verify_sample("smoke", 1, results, str(forged), irl_iterations=1)
    assert row["verdict"].startswith("differs") and row["column"] == "reward_loss"


def test_largest_difference_aligns_rows_and_treats_nan():
    a = [{"step": 1, "x": 1.0, "time_fit": 5.0}, {"step": 2, "x": float("nan")}, {"step": 3, "x": 2.0}]
    b = [{"step": 2, "x": float("nan")}, {"step": 1, "x": 1.5, "time_fit": 9.0}]
    d = verify.largest_difference(a, b, "step")
    assert d["compared"] == 2 and d["abs"] == 0.5 and d["rel"] == pytest.approx(0.5 / 1.5) and d["column"] == "x"
    assert math.isinf(verify.largest_difference([{"step": 1, "x": 1.0}], [{"step": 1, "x": float("nan")}], "step")["rel"])


def test_is_current_tells_a_recomputable_record_from_a_stale_one(smoke_ledger):
    root, _ = smoke_ledger
    for _, record in ledger.iter_records(root, "smoke"):
        assert verify.is_current(record, get_budget("smoke"))
        stale = json.loads(json.dumps(record))
        stale["key_sha256"] = "0" * 64  # the key today's code computes is another one
        assert not verify.is_current(stale, get_budget("smoke"))
        check = verify.verify_irl if record["kind"] == "irl" else verify.verify_dynamics
        assert check(stale, 1)["verdict"] == "stale"  # refused before anything is recomputed
    with pytest.raises(ValueError, match="not recomputed"):
        verify.is_current({"kind": "measurement", "key": {"budget": "smoke"}}, get_budget("smoke"))


def test_a_record_from_another_cpu_is_held_to_its_kinds_cross_cpu_tolerance():
    small, large = {"compared": 5, "rel": 0.01}, {"compared": 5, "rel": 0.3}
    assert verify.verdict({"compared": 5, "rel": 0.0}, "irl", True) == "ok"
    assert verify.verdict(small, "dynamics", True).startswith("differs")  # this CPU: bitwise is expected
    assert verify.verdict(small, "dynamics", False) == "ok (another CPU)"
    assert verify.verdict(large, "dynamics", False).startswith("differs")
    assert verify.verdict(large, "irl", False) == "not comparable (another CPU)"  # RL diverges within an iteration
    assert verify.verdict({"compared": 0, "rel": 0.0}, "irl", False) == "nothing compared"
    # a record that names its CPU model only ("AMD EPYC" covers CPUs with and without AVX-512): never failed
    # for a difference the cross-CPU rule allows, and said to be unidentified
    assert verify.verdict(small, "dynamics", None) == "ok (CPU not identified)"
    assert verify.verdict(large, "irl", None) == "not comparable (CPU not identified)"
    assert verify.verdict(large, "dynamics", None).startswith("differs")
    assert [verify.cpu_relation(s) for s in (True, False, None)] == ["", "another CPU", "CPU not identified"]


def test_a_tuning_run_s_record_is_recomputed_with_its_variant(tmp_path, monkeypatch):
    """A tuning run's key is its method's with the variant's overrides: verify finds those overrides
    (``irl_overrides``) and reproduces the run; without them the record would count as stale."""
    from docirl.irl import methods

    monkeypatch.setattr(methods, "CHOICES", methods.Choices())  # nothing adopted: the variant's override alone
    root, results = str(tmp_path / "ledger"), str(tmp_path / "results")
    assert campaign.compute_cell("Tuning", "irl", "hopper-medium-v2", "mlirl", 100, "smoke", results,
                                 ledger_path=root, variant="reward_steps=5") == "recorded"
    (_, record), = ledger.iter_records(root, "smoke", "irl")
    current, overrides = verify.irl_overrides(record, get_budget("smoke"))
    assert current and overrides == {"reward_updates_per_iteration": 5}
    (row,) = verify.verify_sample("smoke", 1, results, root, irl_iterations=1)
    assert row["verdict"] == "ok" and row["compared"] > 10 and row["rel"] == 0.0
