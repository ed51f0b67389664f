import numpy as np
import pytest
import torch

torch.set_num_threads(1)


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded numpy generator for tests."""
    return np.random.default_rng(0)


class _Payload:
    """Unpickling this object creates the directory ``marker`` (``os.mkdir``): a stand-in for code
    a malicious checkpoint would run."""

    def __init__(self, marker: str):
        self.marker = marker

    def __reduce__(self):
        import os

        return os.mkdir, (self.marker,)


@pytest.fixture
def plant_payload(tmp_path):
    """``plant(path, bare=False, **state)`` writes a ``torch.save`` file (``bare``: a plain pickle) at
    ``path`` holding ``state`` plus an object whose unpickling would run code; returns the marker
    path that code would create."""
    def plant(path, bare: bool = False, **state) -> str:
        import os
        import pickle

        marker = str(tmp_path / f"payload-ran-{len(os.listdir(tmp_path))}")
        os.makedirs(os.path.dirname(str(path)), exist_ok=True)
        obj = {**state, "payload": _Payload(marker)}
        if bare:
            with open(path, "wb") as f:
                pickle.dump(obj, f, protocol=2)  # torch.save's protocol
        else:
            torch.save(obj, str(path))
        return marker
    return plant
