"""Pure, vectorised 2-D geometry: polar ↔ Cartesian, SE(2) transforms, angles, close pairs."""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from crowdscan.types import BoolArray, FloatArray, IntArray, ScannerPose


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Wrap angles to ``[-π, π)``."""
    a = np.asarray(angle, dtype=np.float64)
    return np.asarray((a + np.pi) % (2.0 * np.pi) - np.pi, dtype=np.float64)


def polar_to_xy(ranges: ArrayLike, angles: ArrayLike) -> FloatArray:
    """Convert ranges along beam angles to ``(N, 2)`` points in the scanner frame."""
    r = np.asarray(ranges, dtype=np.float64)
    a = np.asarray(angles, dtype=np.float64)
    return np.stack((r * np.cos(a), r * np.sin(a)), axis=-1)


def xy_to_polar(xy: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Convert ``(N, 2)`` points to ``(ranges, angles)``."""
    p = np.asarray(xy, dtype=np.float64)
    return np.hypot(p[..., 0], p[..., 1]), np.arctan2(p[..., 1], p[..., 0])


def rotation(yaw: float) -> FloatArray:
    """The 2 × 2 rotation matrix of ``yaw``."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


# pose_arrays' cache, by pose object: poses that compare equal may still differ in the sign
# of a zero, which the rounding of p @ Rᵀ + t can show; each entry keeps its pose alive, so
# its id is not reused while cached
_POSE_ARRAYS: dict[int, tuple[ScannerPose, FloatArray, FloatArray]] = {}


def pose_arrays(pose: ScannerPose) -> tuple[FloatArray, FloatArray]:
    """``(Rᵀ, t)`` of ``pose``, read-only: world points are ``p @ Rᵀ + t``.

    ``Rᵀ`` is the transposed view of :func:`rotation` (the layout BLAS is
    called with decides its rounding, so every caller must use this one).
    Cached per pose object: world points are made for every scan, and
    building the two arrays was most of the cost.
    """
    hit = _POSE_ARRAYS.get(id(pose))
    if hit is not None and hit[0] is pose:
        return hit[1], hit[2]
    rot_t = rotation(pose.yaw).T
    t = np.array([pose.x, pose.y])
    rot_t.setflags(write=False)
    t.setflags(write=False)
    if len(_POSE_ARRAYS) >= 256:
        _POSE_ARRAYS.clear()
    _POSE_ARRAYS[id(pose)] = (pose, rot_t, t)
    return rot_t, t


def transform_points(pose: ScannerPose, xy: ArrayLike) -> FloatArray:
    """Map ``(N, 2)`` points from a scanner's frame to the world: ``R p + t``."""
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    rot_t, t = pose_arrays(pose)
    out: FloatArray = p @ rot_t + t
    return out


def inverse_transform_points(pose: ScannerPose, xy: ArrayLike) -> FloatArray:
    """Map ``(N, 2)`` world points into a scanner's frame: ``Rᵀ (p − t)``."""
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    out: FloatArray = (p - np.array([pose.x, pose.y])) @ rotation(pose.yaw)
    return out


def compose(a: ScannerPose, b: ScannerPose) -> ScannerPose:
    """The pose ``a ∘ b`` (first ``b``, then ``a``)."""
    x, y = transform_points(a, [[b.x, b.y]])[0]
    return ScannerPose(float(x), float(y), float(wrap_angle(a.yaw + b.yaw)))


def invert(pose: ScannerPose) -> ScannerPose:
    """The inverse pose: ``compose(invert(p), p)`` is the identity."""
    x, y = inverse_transform_points(pose, [[0.0, 0.0]])[0]
    return ScannerPose(float(x), float(y), float(wrap_angle(-pose.yaw)))


def relative(a: ScannerPose, b: ScannerPose) -> ScannerPose:
    """Pose of ``b`` in the frame of ``a``: ``invert(a) ∘ b``."""
    return compose(invert(a), b)


# up to this many point pairs a distance matrix beats building a k-d tree
BRUTE_PAIRS = 20_000


def squared_distances(a: FloatArray, b: FloatArray) -> FloatArray:
    """``(P, N)`` squared distances ``dx² + dy²`` of the points ``a (P, 2)`` to ``b (N, 2)``.

    The same floats as :class:`scipy.spatial.cKDTree` sums (so a test
    ``d² ≤ r²`` here agrees with its queries), computed on contiguous
    coordinate columns of ``b``.
    """
    bx, by = b.T.copy()
    return squared_distances_to(a, bx, by)


def squared_distances_to(a: FloatArray, bx: FloatArray, by: FloatArray) -> FloatArray:
    """:func:`squared_distances` of ``a (P, 2)`` to the points ``(bx, by)`` given as columns."""
    d2: FloatArray = np.subtract.outer(a[:, 0], bx)
    dy = np.subtract.outer(a[:, 1], by)
    d2 *= d2
    dy *= dy
    d2 += dy
    return d2


@functools.lru_cache(maxsize=256)
def upper_triangle(n: int) -> BoolArray:
    """``(n, n)`` read-only mask of ``i < j`` (built once per ``n``)."""
    out: BoolArray = np.less.outer(np.arange(n), np.arange(n))
    out.setflags(write=False)
    return out


def close_pairs(xy: FloatArray, r: float) -> tuple[IntArray, FloatArray]:
    """The pairs of points closer than ``r``, as ``cKDTree(xy).query_pairs(r)`` finds them.

    Parameters
    ----------
    xy : (N, 2) ndarray
    r : float

    Returns
    -------
    pairs : (K, 2) int64 ndarray
        ``(i, j)``, ``i < j``, with ``dx² + dy² ≤ r²``, in lexicographic order.
    d2 : (K,) ndarray
        Their squared distances (:func:`squared_distances`' floats).

    Notes
    -----
    Up to :data:`BRUTE_PAIRS` point pairs from the whole distance matrix (a
    few dozen people: building a tree cost more), above from a k-d tree.
    """
    n = xy.shape[0]
    if n * n > BRUTE_PAIRS:
        found = cKDTree(xy).query_pairs(r, output_type="ndarray").astype(np.int64, copy=False)
        pairs: IntArray = found[np.lexsort((found[:, 1], found[:, 0]))]
        d = xy.take(pairs[:, 0], axis=0) - xy.take(pairs[:, 1], axis=0)
        d2: FloatArray = np.einsum("ij,ij->i", d, d)
        return pairs, d2
    every = squared_distances(xy, xy)
    close = every <= r * r
    close &= upper_triangle(n)
    # by flat index, split into (i, j) straight into the pairs' columns: a 2-D
    # nonzero and np.stack cost several times the 1-D nonzero and one divmod
    flat = close.reshape(-1).nonzero()[0]
    pairs = np.empty((flat.size, 2), np.int64)
    np.divmod(flat, n, out=(pairs[:, 0], pairs[:, 1]))
    return pairs, every.reshape(-1).take(flat)
