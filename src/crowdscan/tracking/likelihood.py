"""Measurement likelihood with region coherency ([C] eq. 14–16), foot noise, clutter.

``P(y | x, θ) = Z_position · Z_coherency`` (SPEC.md §5.2):

- ``Z_position = N(y; H x⁻, H P⁻ Hᵀ + R)`` — :func:`crowdscan.tracking.kalman.log_likelihood`;
- ``Z_coherency`` — the geometric mean of the accumulated-image intensity on the
  line from the track's last foot to the measurement.  The legs detector
  provides it as a callable ``coherency(start (K, 2), end (K, 2)) -> (K,)``
  (``crowdscan.legs.accumulation.Accumulator.coherency``); in bodies mode there
  is no accumulated image and :func:`constant_coherency` (1 everywhere) is used.

A foot is not the person: in legs mode the measurement sits up to half a step
ahead of or behind the body centre and half a step width to the side
(SPEC.md §5.6a).  :func:`foot_noise` turns that into an extra measurement
covariance aligned with the track's heading, so that the Kalman mean — the
person's position — averages successive left/right stance feet.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from crowdscan.types import FloatArray, Scanner

Coherency = Callable[[FloatArray, FloatArray], FloatArray]
"""``coherency(start (K, 2), end (K, 2)) -> (K,)`` values in (0, 1]."""


def constant_coherency(start: FloatArray, end: FloatArray) -> FloatArray:
    """``Z_coherency = 1`` for every pair (bodies mode: no accumulated image)."""
    return np.ones(np.asarray(start).shape[0])


def log_coherency(coherency: Coherency | None, start: ArrayLike, end: ArrayLike,
                  floor: float) -> FloatArray:
    """``ln Z_coherency`` for ``K`` start/end pairs, clipped to ``[ln floor, 0]``.

    Parameters
    ----------
    coherency : callable or None
        ``coherency(start (K, 2), end (K, 2)) -> (K,)``; ``None`` means 1.
    start, end : (K, 2) ndarray
        Track's last foot position and candidate measurement, world frame.
    floor : float
        Smallest coherency used: a line over empty floor gives ≈ 0 and one
        such pixel must not make the log infinite; a non-finite value from the
        callable is treated as the floor too.

    Returns
    -------
    (K,) ndarray

    Notes
    -----
    [C] eq. 16: ``Z_coherency = exp((1/|E|) Σ_{p∈E} ln intensity(p))``; the
    callable computes it, this function makes it safe to take the log of.
    """
    s = np.asarray(start, dtype=np.float64).reshape(-1, 2)
    e = np.asarray(end, dtype=np.float64).reshape(-1, 2)
    if s.shape[0] == 0 or coherency is None:
        return np.zeros(s.shape[0])
    c = np.asarray(coherency(s, e), dtype=np.float64).reshape(-1)
    if c.shape[0] != s.shape[0]:
        raise ValueError(f"coherency returned {c.shape[0]} values for {s.shape[0]} pairs")
    c = np.where(np.isfinite(c), c, floor)
    # np.clip as its two ufuncs (the same values, less overhead)
    return np.log(np.minimum(np.maximum(c, floor), 1.0))


_HEADING0 = np.array([1.0, 0.0])
_HEADING0.setflags(write=False)


def foot_noise(velocity: ArrayLike, sigma_along: float, sigma_across: float,
               min_speed: float) -> FloatArray:
    """Covariance of the foot's offset from the body centre, aligned with the heading.

    Parameters
    ----------
    velocity : (N, 2) ndarray
        Track velocities (m/s); the heading is their direction.
    sigma_along, sigma_across : float
        Standard deviations (m) of the stance foot's offset along and across
        the heading.  A foot lands half a step ahead and leaves half a step
        behind, so along the heading the offset is roughly uniform over a step
        length ``L`` (sd ``L/√12``); across it alternates ± half the step width.
    min_speed : float
        Below this speed the heading is unknown and the covariance blends
        smoothly to isotropic ``sigma_along² I``.

    Returns
    -------
    (N, 2, 2) ndarray

    Notes
    -----
    SPEC.md §5.6a ("an anisotropic measurement noise aligned with the heading").
    """
    v = np.asarray(velocity, dtype=np.float64).reshape(-1, 2)
    speed = np.hypot(v[:, 0], v[:, 1])
    # weight 0 → isotropic, 1 → fully anisotropic; smooth so that the filter
    # does not jump when a person starts walking (a speed is ≥ +0, so only the
    # upper clip is needed)
    w = np.minimum(speed / max(min_speed, 1e-9), 1.0)
    across = np.sqrt(w * sigma_across**2 + (1.0 - w) * sigma_along**2)
    moving = speed > 1e-12
    # the heading (cos, sin) as one (N, 2) array, (1, 0) when standing; every
    # product below is the scalar formula's, evaluated left to right on both
    # columns at once (a few dozen tracks: the number of operations is the cost)
    if np.count_nonzero(moving) == moving.size:
        # nobody standing (most frames): the same quotients without the two selections
        cs = v / speed[:, None]
    else:
        safe = np.where(moving, speed, 1.0)
        cs = np.where(moving[:, None], v / safe[:, None], _HEADING0)
    a2, b2 = sigma_along**2, across**2
    a = a2 * cs
    a *= cs                                     # a2·c·c, a2·s·s
    b = b2[:, None] * cs
    b *= cs                                     # b2·c·c, b2·s·s
    R = np.empty((v.shape[0], 2, 2))
    flat = R.reshape(-1, 4)
    np.add(a, b[:, ::-1], out=flat[:, 0::3])    # R₀₀ = a2cc + b2ss, R₁₁ = a2ss + b2cc
    off = (a2 - b2) * cs[:, 0]
    off *= cs[:, 1]                             # (a2 − b2)·c·s
    flat[:, 1:3] = off[:, None]
    return R


def covered_area(scanners: Sequence[Scanner], max_range: float, cell: float = 0.25) -> float:
    """Area (m²) of the union of the scanners' fields of view up to ``max_range``.

    Parameters
    ----------
    scanners : sequence of Scanner
        With their world poses.
    max_range : float
        Range cap, metres (a scanner's nominal ``range_max`` can be tens of
        metres while people are only seen much closer); the effective range of
        each scanner is ``min(range_max, max_range)``.
    cell : float
        Raster cell size for the union, metres.

    Returns
    -------
    float
        0 when there are no scanners.

    Notes
    -----
    SPEC.md §5.1: clutter is uniform over the covered area, density
    ``1 / area`` per clutter measurement.  The union of sectors is rasterised
    (vectorised over cells) rather than intersected exactly.
    """
    if not scanners:
        return 0.0
    reach = [min(s.range_max, max_range) for s in scanners]
    xs = [s.pose.x for s in scanners]
    ys = [s.pose.y for s in scanners]
    x0, x1 = min(x - r for x, r in zip(xs, reach, strict=True)), max(
        x + r for x, r in zip(xs, reach, strict=True))
    y0, y1 = min(y - r for y, r in zip(ys, reach, strict=True)), max(
        y + r for y, r in zip(ys, reach, strict=True))
    # bound the raster so that a huge range cap cannot exhaust memory
    cell = max(cell, math.sqrt((x1 - x0) * (y1 - y0) / 4e6))
    gx = np.arange(x0 + cell / 2, x1, cell)
    gy = np.arange(y0 + cell / 2, y1, cell)
    X, Y = np.meshgrid(gx, gy, indexing="xy")
    covered = np.zeros(X.shape, dtype=bool)
    for s, r in zip(scanners, reach, strict=True):  # a loop over scanners, not beams
        dx, dy = X - s.pose.x, Y - s.pose.y
        rr = np.hypot(dx, dy)
        ang = np.arctan2(dy, dx) - s.pose.yaw
        lo = min(s.angle_min, s.angle_max)
        hi = max(s.angle_min, s.angle_max)
        rel = (ang - lo) % (2.0 * np.pi)
        inside = (rr <= r) & (rr >= s.range_min) & (rel <= (hi - lo) + 0.5 * s.resolution)
        covered |= inside
    return float(covered.sum()) * cell * cell


def clutter_density(area: float, expected_clutter: float) -> float:
    """Spatial clutter intensity ``λ = expected_clutter / area`` (m⁻²).

    Parameters
    ----------
    area : float
        Covered area, m² (non-positive → a 100 m² floor is assumed).
    expected_clutter : float
        Expected number of false measurements per frame.
    """
    return expected_clutter / (area if area > 0 else 100.0)
