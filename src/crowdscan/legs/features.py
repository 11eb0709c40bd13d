"""Shape features of scan segments, for a learned leg classifier (leg_tracker's idea).

leg_tracker (Leigh et al., ICRA 2015) classifies every cluster of a scan as
leg or not with a random forest on geometric features (after Arras et al.,
ICRA 2007).  These are the same kind, computed for all segments of
:func:`crowdscan.legs.segments.segment_points` at once (sums per segment by
``np.add.reduceat``, the circle fits batched):

====  ==========================================================
0     number of returns
1     width: distance of the first and last return
2     spread: RMS distance of the returns from their mean
3     linearity: RMS distance from the best line (smallest principal axis)
4     circle radius (algebraic least-squares fit), capped at 1 m
5     circle fit RMS residual
6     path length of the returns / width (1 = straight)
7     range of the nearest return from the scanner
8     in front of both neighbours (0 / 1)
====  ==========================================================
"""

from __future__ import annotations

import numpy as np

from crowdscan.legs.segments import ScanSegments
from crowdscan.types import FloatArray, Points

N_FEATURES = 9


def segment_features(seg: ScanSegments, points: Points, origins: FloatArray) -> FloatArray:
    """(S, N_FEATURES) features of every segment (table in the module docstring)."""
    s = seg.start.size
    if not s:
        return np.zeros((0, N_FEATURES))
    xy = points.xy
    n = seg.size.astype(np.float64)
    d = xy - seg.centre[np.repeat(np.arange(s), seg.size)]
    sxx = np.add.reduceat(d[:, 0] * d[:, 0], seg.start) / n
    syy = np.add.reduceat(d[:, 1] * d[:, 1], seg.start) / n
    sxy = np.add.reduceat(d[:, 0] * d[:, 1], seg.start) / n
    spread = np.sqrt(sxx + syy)
    # smallest eigenvalue of the 2x2 covariance: the variance across the best line
    half = (sxx + syy) / 2
    lam_min = half - np.sqrt(np.maximum(half * half - (sxx * syy - sxy * sxy), 0.0))
    linearity = np.sqrt(np.maximum(lam_min, 0.0))
    radius, residual = _circles(d, seg, n)
    steps = np.hypot(*np.diff(xy, axis=0).T)
    inner = np.concatenate([[0.0], np.cumsum(steps)])
    path = inner[seg.end - 1] - inner[seg.start]
    ratio = path / np.maximum(seg.width, 1e-6)
    rng = np.hypot(*(xy - origins[points.scanner_index]).T)
    nearest = np.minimum.reduceat(rng, seg.start)
    return np.column_stack([n, seg.width, spread, linearity, radius, residual, ratio,
                            nearest, seg.in_front.astype(np.float64)])


def _circles(d: FloatArray, seg: ScanSegments, n: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Kasa's algebraic circle fit per segment (centred coordinates): radius, RMS residual."""
    x, y = d[:, 0], d[:, 1]
    z = x * x + y * y
    st = seg.start

    def mean(v: FloatArray) -> FloatArray:
        return np.add.reduceat(v, st) / n

    # x² + y² = 2a x + 2b y + c: normal equations, batched 3x3 solves
    a = np.stack([np.stack([mean(x * x), mean(x * y), mean(x)], -1),
                  np.stack([mean(x * y), mean(y * y), mean(y)], -1),
                  np.stack([mean(x), mean(y), np.ones_like(n)], -1)], axis=1)
    rhs = np.stack([mean(x * z), mean(y * z), mean(z)], -1)
    a[:, [0, 1, 2], [0, 1, 2]] += 1e-9   # collinear or tiny segments stay solvable
    sol = np.linalg.solve(a, rhs[..., None])[..., 0]
    cx, cy, c = sol[:, 0] / 2, sol[:, 1] / 2, sol[:, 2]
    r = np.sqrt(np.maximum(c + cx * cx + cy * cy, 0.0))
    k = np.repeat(np.arange(st.size), seg.size)
    err = np.hypot(x - cx[k], y - cy[k]) - r[k]
    residual = np.sqrt(mean(err * err))
    return np.minimum(r, 1.0), residual
