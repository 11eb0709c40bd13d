"""Pure, vectorised 2-D geometry: polar ↔ Cartesian, SE(2) transforms, angles."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from crowdscan.types import FloatArray, ScannerPose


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
