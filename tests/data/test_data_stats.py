import numpy as np

from docirl.data.stats import source_label, state_statistics, summary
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
