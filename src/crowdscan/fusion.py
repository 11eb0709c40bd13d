"""Fusion of the segments of N scanners into extended objects ([R] §6, SPEC §3.7).

For every pair of scanners ``(i, j)`` with a scan in the frame:

1. **Cross-validation.**  The two boundary returns (first and last) of every
   candidate segment ``a`` of scanner ``i`` are transformed into scanner ``j``'s
   frame; ``a`` is *validated* by a segment ``b`` of ``j`` when both boundary
   angles lie within ``b``'s boundary beam angles, widened by the noise
   tolerance ``atan(tolerance / distance)``.  One refinement of [R]: a
   boundary return that ``j`` cannot see (outside its field of view, or behind
   a return of ``j`` nearer by ``occlusion_margin``) is excused, as long as the
   other one lies within ``b`` — otherwise a person partly hidden from one
   scanner by another person is never cross-validated.  ``a`` and ``b`` are
   *cross-validated* when ``a`` is validated by ``b`` and ``b`` by ``a``.
   Candidates are the split-tree nodes with ``P(p) ≥ min_probability`` (every
   threshold segment is a candidate): the thousands of nodes with vanishing
   probability would only inflate the cross-validation counts ``v``.
2. **Extended object** per cross-validated pair: centre = midpoint of the
   crossing of the two bisector rays (of each segment's boundary rays) and the
   mean of all returns of both segments; PCA of the returns about that centre
   gives the orientation and the semi-axes ``sqrt(2 λ)`` (exact for returns
   spread evenly round an ellipse's outline).  If the bisectors are nearly
   parallel, cross behind a scanner, or cross more than ``max_center_shift``
   from the mean, the mean stands in for the crossing.
3. **Probability** ([R] eq. 21–23): ``P(a, b) = ½ (P_cv(a)/v_a + P_cv(b)/v_b) ·
   P_ped(a, b)`` with ``P_cv = P / P_ped(w)`` and ``P_ped(a, b)`` the product of
   two size models (eq. 18) for the length and the width of the ellipse.

**N scanners.**  Each pair gives its own object list.  For ``N > 2`` one person
seen by three scanners appears once in each of the three pair lists; objects of
*different* pairs are merged when each one's centre lies inside the other's
ellipse (mutual containment, transitively).  The merged object's probability
is the mean over the pairs in the group of that pair's summed probability in it
(equal confidence in every pair, as [R] assumes for the two scanners); its
centre is the probability-weighted mean, its ellipse a PCA refit of all returns
of its segments.  With two scanners there is nothing to merge.

**Single-view objects** (an extension of [R], ``single_view = True``): a
candidate segment that is cross-validated with nobody is kept as an object of
its own, with its single-scanner probability ``P(p)`` (eq. 20), when no other
scanner contradicts it: none looked through its boundary returns (a return
there farther by ``occlusion_margin``, or none, inside its field of view) and
no candidate segment of another scanner validates it (then that scanner saw
it too, only as a part of something that failed the cross-validation, and
[R]'s verdict stands).  This covers people hidden from the other scanner and
people it saw only as a sliver too improbable to be a candidate.  A segment
that another scanner looked through is dropped, as in [R].  Without this
[R]'s fused count misses every person hidden from one of two scanners.

With a single scanner in the frame every candidate is a single-view object.
The fused people count is the sum of the object probabilities, except that a
single-view object adds its segment's share of its scanner's count
(``ScanSegmentation.counted``: [R]'s size model, not the partial view's
``FuzzyParams.partial_view``); for the threshold baseline, the number of
objects with probability ≥ 0.5.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np

from crowdscan.geometry import wrap_angle
from crowdscan.params import check
from crowdscan.segmentation.fuzzy import ScanSegmentation, pedestrian_probability
from crowdscan.types import (
    BoolArray,
    Detections,
    ExtendedObject,
    FloatArray,
    IntArray,
    Scanner,
)


@dataclass(frozen=True)
class FusionParams:
    """Parameters of the scanner fusion.

    ``tolerance``, ``min_probability`` and ``occlusion_margin`` were chosen by
    a grid search of the fused count on ``lab`` simulations (docs/results.md).

    Parameters
    ----------
    tolerance : float
        Noise tolerance (metres) of the boundary-angle test, turned into an
        angle at each boundary return's distance.  Default 0.20 m (a boundary
        return lies on the outline of the body, up to a shoulder's width from
        the other scanner's boundary ray).
    min_probability : float
        Split-tree nodes with ``P(p) <`` this take no part (default 0.05).
    length_min, length_max : float
        Size model of the ellipse's full length (long axis), metres:
        inflections of eq. 18.  Defaults 0.20 and 0.90.
    width_min, width_max : float
        Size model of its full width (short axis).  Defaults 0.05 and 0.60.
    delta_size : float
        Half-width of the size-model sigmoids (default 0.08 m).
    max_center_shift : float
        Largest accepted distance (metres) of the bisector crossing from the
        mean of the returns (default 0.6 m).
    single_view : bool
        Keep unobservable, non-cross-validated segments as objects (see module
        docstring).  Default True; False is exactly [R].
    occlusion_margin : float
        A boundary return counts as hidden from another scanner when that
        scanner has a return at (or next to) its bearing nearer by at least
        this (metres).  Default 0.30 m: more than a torso's depth behind its
        own front surface is not self-occlusion.
    single_view_rule : {"consistent", "hidden"}
        When a non-cross-validated segment becomes a single-view object:
        ``"hidden"`` — both its boundary returns are hidden from every other
        scanner; ``"consistent"`` (default: the lower fused ``|Δn|`` on ``lab``)
        — no other scanner looked through either boundary
        return (a return there farther by ``occlusion_margin``, or none) and no
        segment of another scanner validates it (that scanner saw it, and the
        cross-validation's verdict stands).
    single_view_depth : float
        A single-view object's centre is the mean of its returns moved this far
        (metres) away from its scanner (the body centre lies behind the seen
        surface).  Default 0.10 m.
    """

    tolerance: float = 0.20
    min_probability: float = 0.05
    length_min: float = 0.20
    length_max: float = 0.90
    width_min: float = 0.05
    width_max: float = 0.60
    delta_size: float = 0.08
    max_center_shift: float = 0.6
    single_view: bool = True
    occlusion_margin: float = 0.30
    single_view_depth: float = 0.10
    single_view_rule: Literal["consistent", "hidden"] = "consistent"

    def __post_init__(self) -> None:
        for name in ("tolerance", "min_probability", "length_min", "length_max", "width_min",
                     "width_max", "delta_size", "max_center_shift", "occlusion_margin",
                     "single_view_depth"):
            value = getattr(self, name)
            check(isinstance(value, int | float) and math.isfinite(value),
                  f"{name} = {value!r} must be a finite number")
        check(self.tolerance >= 0.0, f"tolerance = {self.tolerance} must be >= 0")
        check(0.0 <= self.min_probability <= 1.0,
              f"min_probability = {self.min_probability} must be in [0, 1]")
        check(0.0 <= self.length_min < self.length_max,
              f"length_min = {self.length_min} must be in [0, length_max = {self.length_max})")
        check(0.0 <= self.width_min < self.width_max,
              f"width_min = {self.width_min} must be in [0, width_max = {self.width_max})")
        check(self.delta_size > 0.0, f"delta_size = {self.delta_size} must be > 0")
        check(self.max_center_shift > 0.0,
              f"max_center_shift = {self.max_center_shift} must be > 0")
        check(self.single_view_rule in ("consistent", "hidden"),
              f"single_view_rule = {self.single_view_rule!r}: expected consistent or hidden")
        check(self.occlusion_margin >= 0.0,
              f"occlusion_margin = {self.occlusion_margin} must be >= 0")


@dataclass(frozen=True, eq=False)
class FusionResult:
    """The fused objects of one frame, as arrays (pair objects first, then single-view).

    Parameters
    ----------
    centers : (M, 2) ndarray
        World-frame centres.
    axes : (M, 2) ndarray
        Semi-axes (long, short), metres.
    angles : (M,) ndarray
        Orientation of the long axis, radians.
    probability : (M,) ndarray
        ``P(a, b)`` ([R] eq. 23), or ``P(p)`` for single-view objects.
    members : tuple of tuples of (scanner, node) pairs
        The segments each object was built from.
    count : float
        Fused people count.
    pairs : (V, 4) ndarray of int64
        Every cross-validated pair: ``scanner_i, node_a, scanner_j, node_b``.
    single_view : int
        How many of the objects are single-view objects.
    """

    centers: FloatArray
    axes: FloatArray
    angles: FloatArray
    probability: FloatArray
    members: tuple[tuple[tuple[int, int], ...], ...]
    count: float
    pairs: IntArray
    single_view: int = 0

    def __len__(self) -> int:
        return int(self.probability.shape[0])

    @cached_property
    def objects(self) -> tuple[ExtendedObject, ...]:
        """The objects as :class:`~crowdscan.types.ExtendedObject` (built on first use)."""
        return tuple(ExtendedObject(self.centers[i], self.axes[i], float(self.angles[i]),
                                    float(self.probability[i]), self.members[i])
                     for i in range(len(self)))


@dataclass(frozen=True)
class _Candidates:
    """Per-scanner candidate nodes with what the fusion needs, as arrays."""

    scanner_index: int
    nodes: IntArray          # (n,) node index in the ScanSegmentation
    first: FloatArray        # (n, 2) world xy of the first return
    last: FloatArray         # (n, 2) world xy of the last return
    lo: FloatArray           # (n,) smaller boundary angle, scanner frame
    hi: FloatArray           # (n,) larger boundary angle
    bisector: FloatArray     # (n,) world angle of the bisector ray
    mean_range: FloatArray   # (n,)
    moments: FloatArray      # (n, 6): count, Σx, Σy, Σxx, Σxy, Σyy (world)
    p_cv: FloatArray         # (n,)
    beam_range: FloatArray   # (n_beams,) range of the scan's returns per beam, inf if none
    probability: FloatArray  # (n,)
    width: FloatArray        # (n,)
    counted: FloatArray      # (n,) share of the count (ScanSegmentation.counted)


def _candidates(seg: ScanSegmentation, scanner: Scanner, params: FusionParams) -> _Candidates:
    if seg.method == "threshold":
        nodes = np.arange(len(seg))
    else:
        nodes = np.flatnonzero(seg.probability >= max(params.min_probability, 1e-12))
    xy = seg.world_xy(scanner)
    start, stop = seg.start[nodes], seg.stop[nodes]
    a0, a1 = seg.angles[start], seg.angles[stop - 1]
    # prefix sums of [1, x, y, x², xy, y², r] give every node's moments at once
    cols = np.empty((xy.shape[0] + 1, 7))
    cols[0] = 0.0
    cols[1:, 0] = 1.0
    cols[1:, 1:3] = xy
    cols[1:, 3:6] = xy[:, [0, 0, 1]] * xy[:, [0, 1, 1]]
    cols[1:, 6] = seg.ranges
    csum = np.cumsum(cols, axis=0)
    moments = csum[stop] - csum[start]
    if seg.scan_ranges is not None and seg.scan_ranges.shape == (scanner.n_beams,):
        # every return occludes, static ones too; invalid beams hide nothing
        beam_range = np.where(np.isfinite(seg.scan_ranges), seg.scan_ranges, np.inf)
    else:
        beam_range = np.full(scanner.n_beams, np.inf)
        beam_range[seg.beams] = seg.ranges
    return _Candidates(
        seg.scanner_index, nodes, xy[start], xy[stop - 1], np.minimum(a0, a1),
        np.maximum(a0, a1), scanner.pose.yaw + 0.5 * (a0 + a1),
        moments[:, 6] / np.maximum(moments[:, 0], 1.0), moments[:, :6],
        seg.p_cv[nodes], beam_range, seg.probability[nodes], seg.width[nodes],
        seg.counted[nodes])


def _boundary_view(c: _Candidates, other: _Candidates, other_scanner: Scanner,
                   params: FusionParams) -> tuple[BoolArray, BoolArray, BoolArray]:
    """How scanner ``other`` sees the boundary returns of the segments of ``c``.

    Returns
    -------
    inside : (n, 2, m) ndarray of bool
        Boundary return ``e`` of segment ``a`` lies within the boundary angles
        of segment ``b`` of ``other`` (widened by the noise tolerance).
    hidden : (n, 2) ndarray of bool
        ``other`` could not see that boundary return: outside its field of
        view or range, or behind a return of ``other`` (at that beam or a
        neighbour) nearer by ``occlusion_margin``.
    through : (n, 2) ndarray of bool
        ``other`` looked through it: in view, and its nearest return at that
        beam and its neighbours is farther by ``occlusion_margin`` (or there
        is none).  With ``single_view_rule = "hidden"``: not hidden.
    """
    pose = other_scanner.pose
    cy, sy = math.cos(pose.yaw), math.sin(pose.yaw)
    ends = np.stack((c.first, c.last), axis=1) - np.array([pose.x, pose.y])  # (n, 2, 2)
    lx = ends[..., 0] * cy + ends[..., 1] * sy
    ly = -ends[..., 0] * sy + ends[..., 1] * cy
    theta, dist = np.arctan2(ly, lx), np.hypot(lx, ly)  # (n, 2)
    tol = np.arctan2(params.tolerance, np.maximum(dist, 1e-9))
    mid, half = 0.5 * (other.lo + other.hi), 0.5 * (other.hi - other.lo)
    off = np.abs(wrap_angle(theta[:, :, None] - mid[None, None, :]))  # (n, 2, m)
    inside = off <= half[None, None, :] + tol[:, :, None]
    inc = other_scanner.angle_increment
    turn = theta - other_scanner.angle_min if inc > 0 else other_scanner.angle_min - theta
    beam = np.rint((turn % (2 * np.pi)) / abs(inc))
    nb = other_scanner.n_beams
    in_fov = (beam >= 0) & (beam < nb)
    k = np.clip(beam, 0, nb - 1).astype(np.int64)
    padded = np.concatenate(([np.inf], other.beam_range, [np.inf]))
    nearest = np.minimum(np.minimum(padded[k], padded[k + 1]), padded[k + 2])
    blind = ~in_fov | (dist >= other_scanner.range_max)
    hidden = blind | (nearest < dist - params.occlusion_margin)
    if params.single_view_rule == "hidden":
        return inside, hidden, ~hidden
    # looked through: in view, and the beams there return nothing nearer than beyond it
    through = ~blind & (nearest > dist + params.occlusion_margin)
    return inside, hidden, through


def _validated(inside: BoolArray, hidden: BoolArray) -> BoolArray:
    """``V[a, b]``: segment ``a`` is validated by segment ``b`` of the other scanner.

    Both boundary returns of ``a`` lie within ``b``'s boundary angles, except
    that a boundary return the other scanner cannot see (occluded by a nearer
    object) is excused; at least one must lie within.  The excuse lets a
    partly occluded person still be cross-validated ([R] §6 leaves occlusion
    to the non-validated segments); requiring one boundary return that is
    both within ``b`` and visible keeps a person hidden behind ``b`` from
    being validated by ``b``.
    """
    ok = inside | hidden[:, :, None]
    seen_inside = inside & ~hidden[:, :, None]
    out: BoolArray = np.asarray(ok.all(axis=1) & seen_inside.any(axis=1))
    return out


def _ellipses(moments: FloatArray, center: FloatArray
              ) -> tuple[FloatArray, FloatArray]:
    """Semi-axes (M, 2) and orientation (M,) of the returns' PCA about ``center``."""
    n = moments[:, 0]
    mx, my = moments[:, 1] / n, moments[:, 2] / n
    cx, cy = center[:, 0], center[:, 1]
    sxx = moments[:, 3] / n - 2 * cx * mx + cx * cx
    sxy = moments[:, 4] / n - cx * my - cy * mx + cx * cy
    syy = moments[:, 5] / n - 2 * cy * my + cy * cy
    mean_ev = 0.5 * (sxx + syy)
    spread = np.sqrt(0.25 * (sxx - syy) ** 2 + sxy * sxy)
    lam = np.stack((mean_ev + spread, np.maximum(mean_ev - spread, 0.0)), axis=1)
    return np.sqrt(2.0 * lam), 0.5 * np.arctan2(2.0 * sxy, sxx - syy)


def _size_probability(axes: FloatArray, params: FusionParams) -> FloatArray:
    length, width = 2.0 * axes[:, 0], 2.0 * axes[:, 1]
    out: FloatArray = (
        pedestrian_probability(length, params.length_min, params.length_max, params.delta_size)
        * pedestrian_probability(width, params.width_min, params.width_max, params.delta_size))
    return out


def _pair_objects(ci: _Candidates, cj: _Candidates, si: Scanner, sj: Scanner, cv: BoolArray,
                  params: FusionParams
                  ) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """Pairs ``(ia, jb)``, centres (M, 2) and summed moments (M, 6) of the cross-validated pairs."""
    ia, jb = np.nonzero(cv)
    mom = ci.moments[ia] + cj.moments[jb]
    mean = mom[:, 1:3] / mom[:, :1]
    oa, ob = np.array([si.pose.x, si.pose.y]), np.array([sj.pose.x, sj.pose.y])
    ua = np.stack((np.cos(ci.bisector[ia]), np.sin(ci.bisector[ia])), axis=1)
    ub = np.stack((np.cos(cj.bisector[jb]), np.sin(cj.bisector[jb])), axis=1)
    d = ob - oa
    den = ua[:, 0] * ub[:, 1] - ua[:, 1] * ub[:, 0]
    safe = np.where(np.abs(den) > 1e-3, den, 1.0)
    ta = (d[0] * ub[:, 1] - d[1] * ub[:, 0]) / safe
    tb = (d[0] * ua[:, 1] - d[1] * ua[:, 0]) / safe
    cross = oa + ta[:, None] * ua
    # the crossing must lie ahead of both scanners and near the returns
    ok = ((np.abs(den) > 1e-3) & (ta > 0.0) & (tb > 0.0)
          & (np.hypot(cross[:, 0] - mean[:, 0], cross[:, 1] - mean[:, 1])
             <= params.max_center_shift))
    center = 0.5 * (np.where(ok[:, None], cross, mean) + mean)
    return ia, jb, center, mom


def fuse(segmentations: Sequence[ScanSegmentation], scanners: Sequence[Scanner],
         params: FusionParams) -> FusionResult:
    """Fuse the segmentations of one frame (one per scanner) into extended objects.

    Parameters
    ----------
    segmentations : sequence of ScanSegmentation
        At most one per scanner (``scanner_index`` indexes ``scanners``), one method.
    scanners : sequence of Scanner
        The recording's scanners (for their poses).
    params : FusionParams

    Returns
    -------
    FusionResult

    Notes
    -----
    [R] §6, eq. 21–23 (SPEC §3.7); the combination of pairs for N > 2, the
    single-view objects and their shares of the count: module docstring.
    """
    segs = list(segmentations)  # empty ones too: seeing nothing is evidence
    hard = any(s.method == "threshold" for s in segs)
    cands = [_candidates(s, scanners[s.scanner_index], params) for s in segs]
    centers: list[FloatArray] = []
    axes_l: list[FloatArray] = []
    angles_l: list[FloatArray] = []
    probs: list[FloatArray] = []
    counted: list[FloatArray] = []
    members: list[list[tuple[int, int]]] = []
    pair_id: list[IntArray] = []
    pair_rows: list[IntArray] = []
    crossed = [np.zeros(c.nodes.shape[0], dtype=bool) for c in cands]
    uncontradicted = [np.ones(c.nodes.shape[0], dtype=bool) for c in cands]
    for x in range(len(cands)):
        for y in range(x + 1, len(cands)):
            found = _cross_validate(cands[x], cands[y], scanners, params, crossed, uncontradicted,
                                    x, y)
            if found is None:
                continue
            center, ax, ang, p, rows, pair_members = found
            centers.append(center)
            axes_l.append(ax)
            angles_l.append(ang)
            probs.append(p)
            pair_id.append(np.full(rows.shape[0], len(pair_rows)))
            pair_rows.append(rows)
            members.extend(pair_members)
    pairs = (np.concatenate(pair_rows).astype(np.int64) if pair_rows
             else np.zeros((0, 4), dtype=np.int64))
    if len(pair_rows) > 1:
        seg_moments = {(c.scanner_index, int(node)): c.moments[k]
                       for c in cands for k, node in enumerate(c.nodes)}
        C, A, G, P, M = _merge(np.concatenate(centers), np.concatenate(axes_l),
                               np.concatenate(angles_l), np.concatenate(probs),
                               np.concatenate(pair_id), members, seg_moments)
        centers, axes_l, angles_l, probs, members = [C], [A], [G], [P], M
    n_single = 0
    if params.single_view:
        for x, c in enumerate(cands):
            k = np.flatnonzero(uncontradicted[x] & ~crossed[x])
            if not k.size:
                continue
            center, ax, ang = _single_view_ellipses(c, k, scanners[c.scanner_index], params)
            centers.append(center)
            axes_l.append(ax)
            angles_l.append(ang)
            probs.append(c.probability[k])
            counted.append(c.counted[k])
            members.extend([[(c.scanner_index, i)] for i in c.nodes[k].tolist()])
            n_single += k.shape[0]
    if not centers:
        return FusionResult(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0), (),
                            0.0, pairs, 0)
    P = np.clip(np.concatenate(probs), 0.0, 1.0)
    shares = np.clip(np.concatenate([P[:P.shape[0] - n_single], *counted]), 0.0, 1.0)
    count = float((P >= 0.5).sum()) if hard else float(shares.sum())
    return FusionResult(np.concatenate(centers), np.concatenate(axes_l),
                        np.concatenate(angles_l), P, tuple(tuple(m) for m in members), count,
                        pairs, n_single)


def _cross_validate(ci: _Candidates, cj: _Candidates, scanners: Sequence[Scanner],
                    params: FusionParams, crossed: list[BoolArray],
                    uncontradicted: list[BoolArray], x: int, y: int
                    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, IntArray,
                               list[list[tuple[int, int]]]] | None:
    """The objects of one scanner pair ``(x, y)``; None when no segments cross-validate.

    Marks (in place) the candidates of either scanner that cross-validated
    (``crossed``) and those the other scanner contradicts (``uncontradicted``
    cleared).  Returns the objects' centres, semi-axes, angles and
    probabilities (eq. 21–23), their ``scanner_i, node_a, scanner_j, node_b``
    rows and their members.
    """
    si, sj = scanners[ci.scanner_index], scanners[cj.scanner_index]
    ins_a, hid_a, thr_a = _boundary_view(ci, cj, sj, params)
    ins_b, hid_b, thr_b = _boundary_view(cj, ci, si, params)
    val_a, val_b = _validated(ins_a, hid_a), _validated(ins_b, hid_b)
    uncontradicted[x] &= ~thr_a.any(axis=1) & ~val_a.any(axis=1)
    uncontradicted[y] &= ~thr_b.any(axis=1) & ~val_b.any(axis=1)
    cv = val_a & val_b.T
    if not cv.any():
        return None
    crossed[x] |= cv.any(axis=1)
    crossed[y] |= cv.any(axis=0)
    ia, jb, center, mom = _pair_objects(ci, cj, si, sj, cv, params)
    ax, ang = _ellipses(mom, center)
    va_n, vb_n = cv.sum(axis=1)[ia], cv.sum(axis=0)[jb]
    p = 0.5 * (ci.p_cv[ia] / va_n + cj.p_cv[jb] / vb_n) * _size_probability(ax, params)
    rows = np.stack((np.full(ia.shape[0], ci.scanner_index), ci.nodes[ia],
                     np.full(ia.shape[0], cj.scanner_index), cj.nodes[jb]), axis=1)
    pair_members = [[(ci.scanner_index, a), (cj.scanner_index, b)]
                    for a, b in zip(ci.nodes[ia].tolist(), cj.nodes[jb].tolist(), strict=True)]
    return center, ax, ang, p, rows, pair_members


def _single_view_ellipses(c: _Candidates, k: IntArray, scanner: Scanner,
                          params: FusionParams) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Centres, semi-axes and angles of the single-view objects of candidates ``k``.

    The centre is the mean of the returns moved ``single_view_depth`` away
    from the scanner; the ellipse is half the segment wide (at least 5 cm),
    half that deep, across the ray.
    """
    mean = c.moments[k, 1:3] / c.moments[k, :1]
    ray = mean - np.array([scanner.pose.x, scanner.pose.y])
    ray /= np.maximum(np.hypot(ray[:, 0], ray[:, 1]), 1e-9)[:, None]
    half = np.maximum(0.5 * c.width[k], 0.05)
    return (mean + params.single_view_depth * ray, np.stack((half, 0.5 * half), axis=1),
            np.arctan2(ray[:, 1], ray[:, 0]) + 0.5 * np.pi)


def _inside(points: FloatArray, center: FloatArray, axes: FloatArray, angle: FloatArray
            ) -> BoolArray:
    """``out[p, o]``: point ``p`` lies inside ellipse ``o``."""
    d = points[:, None, :] - center[None, :, :]
    c, s = np.cos(angle)[None, :], np.sin(angle)[None, :]
    u = (d[..., 0] * c + d[..., 1] * s) / np.maximum(axes[None, :, 0], 1e-6)
    v = (-d[..., 0] * s + d[..., 1] * c) / np.maximum(axes[None, :, 1], 1e-6)
    out: BoolArray = u * u + v * v <= 1.0
    return out


def _merge(C: FloatArray, A: FloatArray, G: FloatArray, P: FloatArray, pair: IntArray,
           members: list[list[tuple[int, int]]], seg_moments: dict[tuple[int, int], FloatArray]
           ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, list[list[tuple[int, int]]]]:
    """Merge objects of different scanner pairs that contain each other's centres."""
    n = C.shape[0]
    inside = _inside(C, C, A, G)
    link = inside & inside.T & (pair[:, None] != pair[None, :])
    root = np.arange(n)
    for a, b in zip(*np.nonzero(np.triu(link, 1)), strict=True):  # few objects per frame
        ra, rb = a, b
        while root[ra] != ra:
            ra = root[ra]
        while root[rb] != rb:
            rb = root[rb]
        root[max(ra, rb)] = min(ra, rb)
    for i in range(n):
        while root[root[i]] != root[i]:
            root[i] = root[root[i]]
    groups = np.unique(root)
    out_c = np.zeros((groups.shape[0], 2))
    out_p = np.zeros(groups.shape[0])
    out_m = np.zeros((groups.shape[0], 6))
    out_members: list[list[tuple[int, int]]] = []
    for g, r in enumerate(groups):
        idx = np.flatnonzero(root == r)
        w = np.maximum(P[idx], 1e-12)
        out_c[g] = (C[idx] * w[:, None]).sum(axis=0) / w.sum()
        # per scanner pair, the group's mass; then the mean over the pairs that saw it
        per_pair = np.bincount(pair[idx], weights=P[idx])
        out_p[g] = per_pair[np.unique(pair[idx])].mean()
        seen: dict[tuple[int, int], None] = {}
        for obj in idx.tolist():
            for mem in members[obj]:
                seen[mem] = None
        out_members.append(list(seen))
        out_m[g] = np.sum([seg_moments[mem] for mem in seen], axis=0)  # each segment once
    ax, ang = _ellipses(out_m, out_c)
    return out_c, ax, ang, out_p, out_members


def segments_to_detections(segmentations: Sequence[ScanSegmentation],
                           scanners: Sequence[Scanner], stamp_ns: int, *,
                           min_probability: float = 0.05, sigma: float = 0.15,
                           depth: float = 0.10) -> Detections:
    """Every segment with ``P(p_i) ≥ min_probability`` as a ``"body"`` detection.

    Parameters
    ----------
    segmentations : sequence of ScanSegmentation
    scanners : sequence of Scanner
        Indexed by each segmentation's ``scanner_index``.
    stamp_ns : int
        Stamp of the detections (the frame's).
    min_probability : float
    sigma : float
        Isotropic position standard deviation (metres).
    depth : float
        The body centre is taken this far (metres) behind the mean of the
        returns, away from the scanner.

    Returns
    -------
    Detections
        ``kind="body"``, ``existence = P(p_i)`` ([R] §5.5: the segment
        probability is the sensor's existence probability).
    """
    xys: list[FloatArray] = []
    ex: list[FloatArray] = []
    for seg in segmentations:
        if not len(seg):
            continue
        sc = scanners[seg.scanner_index]
        keep = np.flatnonzero(seg.probability >= min_probability)
        xy = seg.world_xy(sc)
        csum = np.concatenate((np.zeros((1, 2)), np.cumsum(xy, axis=0)))
        a, b = seg.start[keep], seg.stop[keep]
        mean = (csum[b] - csum[a]) / (b - a)[:, None]
        ray = mean - np.array([sc.pose.x, sc.pose.y])
        ray /= np.maximum(np.hypot(ray[:, 0], ray[:, 1]), 1e-9)[:, None]
        xys.append(mean + depth * ray)
        ex.append(np.clip(seg.probability[keep], 0.0, 1.0))
    if not xys:
        return Detections.empty(stamp_ns, kind="body")
    return Detections.build(stamp_ns, np.concatenate(xys), sigma,
                            existence=np.concatenate(ex), kind="body")


def objects_to_detections(result: FusionResult, stamp_ns: int, *, min_probability: float = 0.05,
                          min_sigma: float = 0.05) -> Detections:
    """Fused objects with ``probability ≥ min_probability`` as ``"object"`` detections.

    Parameters
    ----------
    result : FusionResult
    stamp_ns : int
    min_probability : float
    min_sigma : float
        Floor (metres) added to the ellipse-shaped covariance.

    Returns
    -------
    Detections
        ``kind="object"``, covariance ``R diag((a/2)², (b/2)²) Rᵀ + min_sigma² I``
        from the semi-axes ``a ≥ b`` and orientation, ``existence`` = ``P(a, b)``.
    """
    keep = np.flatnonzero(result.probability >= min_probability)
    if not keep.size:
        return Detections.empty(stamp_ns, kind="object")
    xy = result.centers[keep]
    ax = result.axes[keep] / 2.0
    ang = result.angles[keep]
    c, s = np.cos(ang), np.sin(ang)
    R = np.stack((np.stack((c, -s), axis=1), np.stack((s, c), axis=1)), axis=1)  # (M, 2, 2)
    cov = np.einsum("mij,mj,mkj->mik", R, ax**2, R) + min_sigma**2 * np.eye(2)
    m = keep.shape[0]
    return Detections(stamp_ns, xy, cov, result.probability[keep],
                      np.ones(m, dtype=bool), np.ones(m), "object")
