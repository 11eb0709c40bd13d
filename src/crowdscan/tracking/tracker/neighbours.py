"""Who is near whom: nearest tracks, close pairs, per-track centroids (the components' geometry)."""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from crowdscan.geometry import BRUTE_PAIRS, close_pairs, squared_distances
from crowdscan.types import BoolArray, FloatArray, IntArray, isotropic_covariances


def nearest_within(pts: FloatArray, ref: FloatArray, r: float) -> tuple[IntArray, BoolArray]:
    """Index of each point's nearest reference point and whether it is closer than ``r``.

    Parameters
    ----------
    pts : (P, 2) ndarray
    ref : (N, 2) ndarray, N ≥ 1
    r : float

    Returns
    -------
    owner : (P,) ndarray of int
        Nearest row of ``ref`` (meaningful where ``ok``).
    ok : (P,) ndarray of bool
        ``‖pts − ref[owner]‖ < r``.
    """
    if ref.shape[0] * pts.shape[0] <= BRUTE_PAIRS:
        # a few dozen tracks: the squared distances to all, as the tree sums them
        # (an exact tie goes to the lowest index) — a tree build and query cost more
        d2 = squared_distances(pts, ref)
        owner: IntArray = d2.argmin(axis=1)
        # each row's minimum by flat index (a take costs half the 2-D fancy index)
        ok: BoolArray = d2.take(np.arange(0, d2.size, d2.shape[1]) + owner) < r * r
        return owner, ok
    dist, owner = cKDTree(ref).query(pts, distance_upper_bound=r)
    return owner, np.isfinite(dist)


def pair_finder(xy: FloatArray, max_radius: float) -> Callable[[float], IntArray]:
    """``query(r)``: the ``(K, 2)`` index pairs ``i < j`` of ``xy`` (``(N, 2)``) within ``r``.

    The pairs are those of ``cKDTree(xy).query_pairs(r)`` (distance ≤ ``r``),
    for any ``r ≤ max_radius``: the pairs within the largest radius are found
    once (:func:`~crowdscan.geometry.close_pairs`), a query only filters them.
    """
    within, pair_d2 = close_pairs(xy, max_radius)

    def query(radius: float) -> IntArray:
        if not pair_d2.size:
            # nobody within the largest radius (often): no filtering
            return within
        out: IntArray = within.compress(pair_d2 <= radius * radius, axis=0)
        return out

    return query


def centroids(owner: IntArray, pts: FloatArray, count: IntArray, rows: IntArray) -> FloatArray:
    """(K, 2) mean of the points ``pts`` owned by each track of ``rows`` (``count`` per track)."""
    n = count.size
    c = count[rows]
    out: FloatArray = np.empty((rows.size, 2))
    # each column's sums divided straight into the output (np.stack's wrapper cost more)
    np.divide(np.bincount(owner, weights=pts[:, 0], minlength=n)[rows], c, out=out[:, 0])
    np.divide(np.bincount(owner, weights=pts[:, 1], minlength=n)[rows], c, out=out[:, 1])
    return out


isotropic = functools.lru_cache(maxsize=512)(isotropic_covariances)
"""``isotropic(k, sigma)``: (k, 2, 2) read-only covariances σ² I of centroid
measurements, built once per k and σ (the same few every frame)."""
