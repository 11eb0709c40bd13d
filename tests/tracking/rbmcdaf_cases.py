"""Random particle sets and measurements for RBMC-DAF's bit-identity tests (not a test)."""

from __future__ import annotations

import numpy as np


def particle_problem(seed: int, n_p: int, n_t: int, n_m: int
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``mean (n_p, n_t, 4)``, ``cov (n_p, n_t, 4, 4)``, ``z (n_m, 2)``, ``R (n_m, 2, 2)``."""
    rng = np.random.default_rng(seed)
    mean = np.concatenate([rng.uniform(0, 1, (n_p, n_t, 2)), rng.normal(0, 1, (n_p, n_t, 2))],
                          axis=2)
    cov = np.broadcast_to(np.diag([0.05, 0.05, 0.1, 0.1]), (n_p, n_t, 4, 4)).copy()
    z = rng.uniform(0, 1, (n_m, 2))
    R = np.broadcast_to(np.eye(2) * 0.01, (n_m, 2, 2)).copy()
    return mean, cov, z, R
