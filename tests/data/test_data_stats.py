import numpy as np

from docirl.data.stats import behaviour_returns, policy_infos, source_label, state_statistics, summary
from docirl.data.transitions import Transitions


def _data(meta):
    n = 6
    return Transitions(np.zeros((n, 2), np.float32), np.zeros((n, 1), np.float32), np.ones((n, 2), np.float32),
                       np.arange(n, dtype=np.float32), np.array([0, 0, 1, 0, 0, 0], bool),
                       np.array([0, 0, 0, 0, 0, 1], bool), meta)


def test_summary_counts_and_returns():
    s = summary(_data({}))
    assert (s["transitions"], s["trajectories"], s["terminals"], s["timeouts"]) == (6, 2, 1, 1)
    assert s["return_max"] == 3 + 4 + 5 and s["return_min"] == 0 + 1 + 2
    assert list(state_statistics(_data({})).columns) == ["mean", "std", "min", "max"]


def test_source_label_never_calls_a_standin_d4rl():
    label = source_label(_data({"source": "standin", "policy_info": {"provisional": True}}))
    assert "not D4RL" in label and "provisional" in label
    mixed = source_label(_data({"source": "standin", "policy_info": {"medium": {"provisional": False},
                                                                      "expert": {"provisional": True}}}))
    assert "provisional" in mixed
    assert source_label(_data({"source": "d4rl", "path": "/x/hopper_medium-v2.hdf5"})) == "D4RL (hopper_medium-v2.hdf5)"


def test_behaviour_returns_one_line_per_behaviour_policy():
    single = _data({"source": "standin", "level": "expert",
                    "policy_info": {"return_mean": 3259.5, "provisional": True}})
    assert behaviour_returns(single) == {"expert behaviour policy (eval)": 3259.5}
    # medium-expert is the union of two policies' data: one reference return each (no single one)
    union = _data({"source": "standin", "level": "medium-expert",
                   "policy_info": {"medium": {"return_mean": 1141.4}, "expert": {"return_mean": 3259.5}}})
    assert behaviour_returns(union) == {"medium behaviour policy (eval)": 1141.4,
                                        "expert behaviour policy (eval)": 3259.5}
    assert set(policy_infos(union.meta)) == {"medium", "expert"}
    # D4RL / Minari files have no policy_info; a policy without a measured return gives no line
    assert behaviour_returns(_data({"source": "d4rl", "path": "/x/hopper_medium_expert-v2.hdf5"})) == {}
    assert behaviour_returns(_data({"source": "standin", "level": "medium",
                                    "policy_info": {"kind": "random-weights"}})) == {}
