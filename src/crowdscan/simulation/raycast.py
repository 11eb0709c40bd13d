"""Exact, vectorised ray casting of 2-D beams against circles, ellipses and segments.

Every function takes one ray origin and ``B`` unit directions and intersects
all beams with all shapes in one array operation (``B × C``), returning for
each beam the distance to the nearest intersection in front of the origin
and the index of the shape hit.  Nearest-hit-wins is what makes people
occlude each other and the scene.
"""

from __future__ import annotations

import numpy as np

from crowdscan.types import FloatArray, IntArray

_CHUNK = 1 << 20  # beams × shapes per array op, to bound temporary memory


def _nearest(t: FloatArray) -> tuple[FloatArray, IntArray]:
    """Per row, the smallest ``t`` and its column (``inf``, ``-1`` when none)."""
    if t.shape[1] == 0:
        return np.full(t.shape[0], np.inf), np.full(t.shape[0], -1, np.int64)
    idx = np.argmin(t, axis=1)
    best = t[np.arange(t.shape[0]), idx]
    idx = np.where(np.isfinite(best), idx, -1).astype(np.int64)
    return best, idx


def _chunked(n_beams: int, n_shapes: int) -> list[slice]:
    step = max(1, _CHUNK // max(n_beams, 1))
    return [slice(a, min(a + step, n_shapes)) for a in range(0, max(n_shapes, 1), step)]


def _merge(parts: list[tuple[FloatArray, IntArray, int]], n_beams: int
           ) -> tuple[FloatArray, IntArray]:
    best = np.full(n_beams, np.inf)
    idx = np.full(n_beams, -1, np.int64)
    for t, i, offset in parts:
        better = t < best
        best = np.where(better, t, best)
        idx = np.where(better, i + offset, idx)
    return best, idx


def cast_circles(origin: FloatArray, dirs: FloatArray, centers: FloatArray,
                 radii: FloatArray) -> tuple[FloatArray, IntArray]:
    """Intersect beams with circles.

    Parameters
    ----------
    origin : (2,) ndarray
        Ray origin (outside every circle).
    dirs : (B, 2) ndarray
        Unit beam directions.
    centers : (C, 2) ndarray
    radii : (C,) ndarray

    Returns
    -------
    ranges : (B,) ndarray
        Distance to the nearest entry point, ``inf`` where nothing is hit.
    index : (B,) ndarray of int64
        Circle hit, ``-1`` where nothing is hit.

    Notes
    -----
    With ``c`` the centre relative to the origin, ``t_c = d·c`` and
    ``δ = a² − (|c|² − t_c²)``, the beam enters the circle at
    ``t = t_c − √δ`` when ``δ ≥ 0`` and ``t > 0`` (tangent beams, ``δ = 0``,
    hit at ``t_c``).
    """
    rel = np.asarray(centers, np.float64).reshape(-1, 2) - origin
    radii = np.asarray(radii, np.float64).reshape(-1)
    parts = []
    for s in _chunked(dirs.shape[0], rel.shape[0]):
        r = rel[s]
        tc = dirs @ r.T                                   # (B, C)
        disc = (radii[s] ** 2 - (r * r).sum(axis=1)) + tc * tc
        with np.errstate(invalid="ignore"):
            t = tc - np.sqrt(disc)
        t = np.where((disc >= 0.0) & (t > 0.0), t, np.inf)
        best, idx = _nearest(t)
        parts.append((best, idx, s.start))
    return _merge(parts, dirs.shape[0])


def cast_ellipses(origin: FloatArray, dirs: FloatArray, centers: FloatArray,
                  axes: FloatArray, angles: FloatArray) -> tuple[FloatArray, IntArray]:
    """Intersect beams with ellipses.

    Parameters
    ----------
    origin : (2,) ndarray
    dirs : (B, 2) ndarray
        Unit beam directions.
    centers : (E, 2) ndarray
    axes : (E, 2) ndarray
        Semi-axes along the ellipse's own x and y.
    angles : (E,) ndarray
        Orientation of the ellipse's x axis, radians.

    Returns
    -------
    ranges : (B,) ndarray
    index : (B,) ndarray of int64

    Notes
    -----
    In the ellipse frame scaled by ``1/axes`` the ellipse is the unit circle;
    the beam parameter ``t`` is unchanged by the affine map, so solving
    ``|P + t D|² = 1`` gives the world range directly.
    """
    centers = np.asarray(centers, np.float64).reshape(-1, 2)
    axes = np.asarray(axes, np.float64).reshape(-1, 2)
    angles = np.asarray(angles, np.float64).reshape(-1)
    parts = []
    for s in _chunked(dirs.shape[0], centers.shape[0]):
        c, sn = np.cos(angles[s]), np.sin(angles[s])
        p = origin - centers[s]                            # (E, 2)
        px = (p[:, 0] * c + p[:, 1] * sn) / axes[s, 0]
        py = (-p[:, 0] * sn + p[:, 1] * c) / axes[s, 1]
        dx = (np.outer(dirs[:, 0], c) + np.outer(dirs[:, 1], sn)) / axes[s, 0]   # (B, E)
        dy = (-np.outer(dirs[:, 0], sn) + np.outer(dirs[:, 1], c)) / axes[s, 1]
        qa = dx * dx + dy * dy
        qb = dx * px + dy * py                             # half of the linear coefficient
        qc = px * px + py * py - 1.0
        disc = qb * qb - qa * qc
        with np.errstate(invalid="ignore"):
            t = (-qb - np.sqrt(disc)) / qa
        t = np.where((disc >= 0.0) & (t > 0.0), t, np.inf)
        best, idx = _nearest(t)
        parts.append((best, idx, s.start))
    return _merge(parts, dirs.shape[0])


def cast_segments(origin: FloatArray, dirs: FloatArray, segments: FloatArray
                  ) -> tuple[FloatArray, IntArray]:
    """Intersect beams with line segments.

    Parameters
    ----------
    origin : (2,) ndarray
    dirs : (B, 2) ndarray
        Unit beam directions.
    segments : (K, 4) ndarray
        ``x0, y0, x1, y1`` per segment.

    Returns
    -------
    ranges : (B,) ndarray
    index : (B,) ndarray of int64

    Notes
    -----
    Solving ``o + t d = a + u (b − a)`` with 2-D cross products:
    ``t = (a − o) × r / (d × r)``, ``u = (a − o) × d / (d × r)``, a hit when
    ``0 ≤ u ≤ 1`` and ``t > 0``; parallel beams (``d × r = 0``) never hit.
    """
    seg = np.asarray(segments, np.float64).reshape(-1, 4)
    parts = []
    for s in _chunked(dirs.shape[0], seg.shape[0]):
        a = seg[s, :2] - origin                            # (K, 2)
        r = seg[s, 2:] - seg[s, :2]
        denom = np.outer(dirs[:, 0], r[:, 1]) - np.outer(dirs[:, 1], r[:, 0])   # d × r
        ar = a[:, 0] * r[:, 1] - a[:, 1] * r[:, 0]                              # a × r
        ad = np.outer(dirs[:, 1], a[:, 0]) - np.outer(dirs[:, 0], a[:, 1])      # a × d
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ar / denom
            u = ad / denom
        ok = (denom != 0.0) & (u >= 0.0) & (u <= 1.0) & (t > 0.0)
        t = np.where(ok, t, np.inf)
        best, idx = _nearest(t)
        parts.append((best, idx, s.start))
    return _merge(parts, dirs.shape[0])


def beam_directions(yaw: float, angles: FloatArray) -> FloatArray:
    """(B, 2) world unit directions of beams at scanner-frame ``angles``, scanner at ``yaw``."""
    a = yaw + np.asarray(angles, np.float64)
    return np.stack((np.cos(a), np.sin(a)), axis=1)


def fan_candidates(origin: FloatArray, yaw: float, angle_min: float, angle_increment: float,
                   n_beams: int, centers: FloatArray, extent: FloatArray
                   ) -> tuple[IntArray, IntArray]:
    """The (shape, beam) pairs that can intersect, for a fan of evenly spaced beams.

    Parameters
    ----------
    origin : (2,) ndarray
    yaw : float
        Scanner heading; beam ``i`` points at ``yaw + angle_min + i·angle_increment``.
    angle_min, angle_increment : float
    n_beams : int
    centers : (C, 2) ndarray
    extent : (C,) ndarray
        Radius of a circle enclosing each shape.

    Returns
    -------
    shape, beam : (P,) ndarray of int64
        Every beam whose direction lies within the angular extent
        ``±asin(extent/d)`` of a shape at distance ``d``: a superset of the
        beams that hit it, typically a few per shape instead of all ``B``.

    Notes
    -----
    Angles are wrapped about the fan's centre direction, so a shape straddling
    the seam directly behind a 360° scanner loses the beams past the seam.
    """
    rel = np.asarray(centers, np.float64).reshape(-1, 2) - origin
    d = np.hypot(rel[:, 0], rel[:, 1])
    centre = angle_min + angle_increment * (n_beams - 1) / 2
    ang = np.arctan2(rel[:, 1], rel[:, 0]) - yaw - centre
    ang = (ang + np.pi) % (2 * np.pi) - np.pi
    u = ang / angle_increment + (n_beams - 1) / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        half = np.arcsin(np.clip(extent / d, 0.0, 1.0)) / abs(angle_increment)
    lo = np.maximum(np.ceil(u - half - 1e-9), 0).astype(np.int64)
    hi = np.minimum(np.floor(u + half + 1e-9), n_beams - 1).astype(np.int64)
    count = np.where(d > extent, np.maximum(hi - lo + 1, 0), 0)
    shape = np.repeat(np.arange(rel.shape[0], dtype=np.int64), count)
    start = np.cumsum(count) - count
    beam = lo[shape] + np.arange(shape.shape[0], dtype=np.int64) - start[shape]
    return shape, beam


def _nearest_pairs(t: FloatArray, shape: IntArray, beam: IntArray, n_beams: int
                   ) -> tuple[FloatArray, IntArray]:
    best = np.full(n_beams, np.inf)
    np.minimum.at(best, beam, t)
    idx = np.full(n_beams, -1, np.int64)
    win = np.isfinite(t) & (t == best[beam])
    idx[beam[win]] = shape[win]
    return best, idx


def cast_circles_fan(origin: FloatArray, dirs: FloatArray, shape: IntArray, beam: IntArray,
                     centers: FloatArray, radii: FloatArray) -> tuple[FloatArray, IntArray]:
    """:func:`cast_circles` restricted to candidate pairs from :func:`fan_candidates`.

    Same results as the dense version (the pairs are a superset of the hits)
    at a cost proportional to the number of pairs.
    """
    rel = centers[shape] - origin
    dv = dirs[beam]
    tc = (dv * rel).sum(axis=1)
    disc = radii[shape] ** 2 - (rel * rel).sum(axis=1) + tc * tc
    with np.errstate(invalid="ignore"):
        t = tc - np.sqrt(disc)
    t = np.where((disc >= 0.0) & (t > 0.0), t, np.inf)
    return _nearest_pairs(t, shape, beam, dirs.shape[0])


def cast_ellipses_fan(origin: FloatArray, dirs: FloatArray, shape: IntArray, beam: IntArray,
                      centers: FloatArray, axes: FloatArray, angles: FloatArray
                      ) -> tuple[FloatArray, IntArray]:
    """:func:`cast_ellipses` restricted to candidate pairs (extent = the major semi-axis)."""
    c, sn = np.cos(angles[shape]), np.sin(angles[shape])
    ax = axes[shape]
    p = origin - centers[shape]
    px = (p[:, 0] * c + p[:, 1] * sn) / ax[:, 0]
    py = (-p[:, 0] * sn + p[:, 1] * c) / ax[:, 1]
    dv = dirs[beam]
    dx = (dv[:, 0] * c + dv[:, 1] * sn) / ax[:, 0]
    dy = (-dv[:, 0] * sn + dv[:, 1] * c) / ax[:, 1]
    qa = dx * dx + dy * dy
    qb = dx * px + dy * py
    qc = px * px + py * py - 1.0
    disc = qb * qb - qa * qc
    with np.errstate(invalid="ignore"):
        t = (-qb - np.sqrt(disc)) / qa
    t = np.where((disc >= 0.0) & (t > 0.0), t, np.inf)
    return _nearest_pairs(t, shape, beam, dirs.shape[0])
