"""Helpers shared by the DDM tests: a linear-Gaussian system and a small DDM config."""

import numpy as np

from docirl.data.transitions import Transitions
from docirl.dynamics.ddm import DDMConfig

A = np.array([[0.9, 0.2], [-0.1, 0.8]])
B = np.array([[0.5], [0.3]])


def linear_data(n, seed):
    """s' = A s + B a + 0.05 noise."""
    r = np.random.default_rng(seed)
    s = r.normal(size=(n, 2)).astype(np.float32)
    a = r.uniform(-1, 1, (n, 1)).astype(np.float32)
    sp = (s @ A.T + a @ B.T + 0.05 * r.normal(size=(n, 2))).astype(np.float32)
    z = np.zeros(n, bool)
    return Transitions(s, a, sp, np.zeros(n, np.float32), z, z)


SMALL = DDMConfig(hidden=32, emb_dim=16, batch_size=128, eval_every=200, ema_decay=0.99,
                  uncertainty_M=4, uncertainty_K=4)
