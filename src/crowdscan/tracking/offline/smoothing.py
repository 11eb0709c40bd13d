"""Rauch–Tung–Striebel smoothing of every tracklet at once, and the rows of its gaps.

A tracklet's rows are the causal filter's Gaussians, frame by frame: the
filtered estimates the smoother runs back over
(:func:`crowdscan.tracking.kalman.rts_step`).  Tracklets differ in length,
so they are smoothed in lockstep *from their ends*: sorted by length, at
backward step ``s`` the tracklets longer than ``s`` are a prefix of that
order and take one batched :func:`~crowdscan.tracking.kalman.rts_step`.  The
cost is ``O(N)`` row updates in ``L_max`` batched calls (``L_max`` = the
longest tracklet's rows); only the smoothed means are kept for every row,
the smoothed covariances only where the caller asks (the gaps' anchors and
the link states).

A frame inside a gap (no row) is a step without data: its filtered Gaussian
is the prediction from the last row before it, and one RTS step from the
smoothed row after it gives its smoothed estimate (:func:`gap_rows`) —
exactly what smoothing a sequence with that frame in it would give (the
constant-velocity model's predictions compose:
``A(a) A(b) = A(a + b)``, ``Q(a + b) = A(b) Q(a) A(b)ᵀ + Q(b)``).
"""

from __future__ import annotations

import numpy as np

from crowdscan.tracking import kalman
from crowdscan.tracking.offline.rows import Packed, unpack_cov
from crowdscan.types import FloatArray, IntArray

# backward steps whose gains are computed in one batch (bounds the memory of a block)
_BLOCK_ROWS = 65_536


def smooth_segments(mean: FloatArray, cov: Packed, time: FloatArray, bounds: IntArray,
                    q: float, want_cov: IntArray) -> tuple[FloatArray, FloatArray]:
    """Smoothed means of every row; smoothed covariances of the rows ``want_cov``.

    Parameters
    ----------
    mean : (N, 4) ndarray
        Filtered means, segment after segment, in time order within each.
    cov : (N, 10) ndarray
        Filtered covariances, packed (:func:`~crowdscan.tracking.offline.rows.pack_cov`).
    time : (N,) ndarray
        Each row's time, seconds (steps of ``dt < 0`` are taken as 0).
    bounds : (G + 1,) ndarray of int
        Segment ``g`` is the rows ``bounds[g]:bounds[g + 1]`` (non-empty).
    q : float
        Acceleration spectral density of the motion model, m² s⁻³.
    want_cov : (W,) ndarray of int
        Rows whose smoothed covariance is returned.

    Returns
    -------
    mean : (N, 4) ndarray
    cov : (W, 4, 4) ndarray
        In the order of ``want_cov``.

    Notes
    -----
    The gains depend on the filtered Gaussians alone
    (:func:`~crowdscan.tracking.kalman.rts_gain`): they are computed for a
    block of backward steps at once, and each step is then a few array
    operations on the segments still active
    (:func:`~crowdscan.tracking.kalman.rts_apply`).
    """
    n = mean.shape[0]
    out_m = np.array(mean, dtype=np.float64)
    out_P = np.empty((want_cov.size, 4, 4))
    if n == 0:
        return out_m, out_P
    slot = np.full(n, -1, np.int64)
    slot[want_cov] = np.arange(want_cov.size)
    lengths = np.diff(bounds)
    order = np.argsort(-lengths, kind="stable")
    last = (bounds[1:] - 1)[order]
    desc = lengths[order]
    cur_m = out_m[last]
    cur_P = unpack_cov(cov[last])
    _keep(out_P, slot[last], cur_P)
    # active at step s: the segments longer than s, a prefix of the length order
    active = np.searchsorted(-desc, -np.arange(int(desc[0]) + 1), side="left")
    s = 1
    while s < int(desc[0]):
        # a block of steps s … e − 1 with about _BLOCK_ROWS rows in all
        e = int(np.searchsorted(np.cumsum(active[s:]), _BLOCK_ROWS)) + s + 1
        e = min(max(e, s + 1), int(desc[0]))
        counts = active[s:e]
        rows = np.concatenate([last[:k] - step for step, k in zip(range(s, e), counts.tolist(),
                                                                  strict=True)])
        dt = np.maximum(time[rows + 1] - time[rows], 0.0)
        fm, fP = mean[rows], unpack_cov(cov[rows])
        pm, pP, gain = kalman.rts_gain(fm, fP, dt, q)
        block_m, block_P = np.empty_like(fm), np.empty_like(fP)
        at = 0
        # the active segments only shrink: the next step's are a prefix of this one's
        for k in counts.tolist():
            b = slice(at, at + k)
            cur_m, cur_P = kalman.rts_apply(fm[b], fP[b], pm[b], pP[b], gain[b], cur_m[:k],
                                            cur_P[:k])
            block_m[b], block_P[b] = cur_m, cur_P
            at += k
        out_m[rows] = block_m
        _keep(out_P, slot[rows], block_P)
        s = e
    return out_m, out_P


def _keep(out: FloatArray, slot: IntArray, P: FloatArray) -> None:
    """Store the covariances of the rows that have a slot."""
    sel = slot >= 0
    if sel.any():
        out[slot[sel]] = P[sel]


def gap_rows(left_mean: FloatArray, left_cov: FloatArray, left_t: FloatArray,
             right_mean: FloatArray, right_cov: FloatArray, right_t: FloatArray,
             t: FloatArray, q: float) -> FloatArray:
    """Smoothed means at times ``t`` strictly inside gaps, one row per gap frame.

    Parameters
    ----------
    left_mean, left_cov, left_t : (K, 4), (K, 4, 4), (K,) ndarrays
        The filtered Gaussian before each frame's gap and its time.
    right_mean, right_cov, right_t : (K, 4), (K, 4, 4), (K,) ndarrays
        The smoothed Gaussian after it and its time.
    t : (K,) ndarray
        The frames' times.
    q : float

    Returns
    -------
    (K, 4) ndarray
    """
    if not t.size:
        return np.zeros((0, 4))
    fm, fP = kalman.predict(left_mean, left_cov, np.maximum(t - left_t, 0.0), q)
    m, _ = kalman.rts_step(fm, fP, right_mean, right_cov, np.maximum(right_t - t, 0.0), q)
    return m
