"""Causal tracklets of known people for the offline stage's tests (a helper, not a test).

A tracklet is what a causal tracker reports: a Kalman filter
(:mod:`crowdscan.tracking.kalman`, the tracker's model) run forward over
noisy position measurements of a path, its Gaussian every frame.  Paths are
straight walks; a tracklet may follow one path for some frames and another
after (a swap), or stop and a new one start later (a break).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdscan.tracking import kalman
from crowdscan.tracking.offline import CausalRows
from crowdscan.types import NS_PER_S

PERIOD = 1.0 / 30.0
Q = 0.1
SIGMA = 0.08


def walk(p0: tuple[float, float], v: tuple[float, float], n_frames: int) -> np.ndarray:
    """(F, 2) positions of a straight walk at every frame."""
    t = np.arange(n_frames) * PERIOD
    return np.asarray(p0, float) + np.outer(t, v)


@dataclass
class Tracklet:
    """One causal track id over ``frames``, measuring ``path[frame]`` of its person there."""

    track_id: int
    frames: np.ndarray
    paths: np.ndarray          # (len(frames), 2): the true position it measures each frame


def filtered(points: np.ndarray, rng: np.random.Generator, dt: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """Means (T, 4) and covariances (T, 4, 4) of a filter over noisy measurements of ``points``."""
    z = points + rng.normal(0.0, SIGMA, points.shape)
    R = SIGMA**2 * np.eye(2)
    m = np.array([z[0, 0], z[0, 1], 0.0, 0.0])
    P = np.diag([SIGMA**2, SIGMA**2, 1.0, 1.0])
    steps = np.full(len(z) - 1, PERIOD) if dt is None else dt
    means, covs = [m], [P]
    for k in range(1, len(z)):
        m, P = kalman.predict(m, P, float(steps[k - 1]), Q)
        m, P = kalman.update(m, P, z[k], R)
        means.append(m)
        covs.append(P)
    return np.array(means), np.array(covs)


def rows_of(tracklets: list[Tracklet], n_frames: int, rng: np.random.Generator,
            stamps_ns: np.ndarray | None = None) -> CausalRows:
    """The causal rows of ``tracklets`` over ``n_frames`` frames (stamps every PERIOD)."""
    stamps = (np.arange(n_frames) * round(PERIOD * NS_PER_S) + NS_PER_S
              if stamps_ns is None else np.asarray(stamps_ns, np.int64))
    frame, ids, mean, cov = [], [], [], []
    for tr in tracklets:
        dt = np.diff(stamps[tr.frames]) / NS_PER_S
        m, P = filtered(tr.paths, rng, dt)
        frame.append(tr.frames)
        ids.append(np.full(tr.frames.size, tr.track_id))
        mean.append(m)
        cov.append(P)
    if not tracklets:
        return CausalRows.build(stamps, np.zeros(0, np.int64), np.zeros(0, np.int64),
                                np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros(0))
    n = sum(f.size for f in frame)
    return CausalRows.build(stamps, np.concatenate(frame), np.concatenate(ids),
                            np.concatenate(mean), np.concatenate(cov), np.full(n, 0.9))
