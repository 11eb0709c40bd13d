"""People from one raw scan, without a background: leg-sized segments paired into people.

A moving platform has no static background to subtract (the world moves in
the scanner's frame), so every return is a candidate and the shape has to
decide.  Per scan, the returns are cut into *segments* where consecutive
returns (in beam order) are farther apart than ``jump`` or more than
``max_beam_gap`` beams apart (leg_tracker's ``cluster_dist_euclid`` idea).  A
segment of at least ``min_points`` returns whose end-to-end width is in
``[leg_min, leg_max]`` is a *leg*; one in ``(leg_max, pair_max]`` with at
least ``2 · min_points`` returns is two legs seen as one (a person close to
the scanner, legs together).  Legs closer than ``pair_dist`` are paired,
closest pairs first (each leg once); a person is the midpoint of a pair, a
two-leg segment's centre, or a lone leg (the other one hidden) at
``lone_existence``; each centre is moved from the seen surface to the leg's
axis (``π r / 4`` away from the scanner, ``r`` from the segment's width).  A
leg stands free: a segment with a return beside it (within ``max_beam_gap``
beams) at about its own range (within ``occlusion_margin``: *flush* with
it) is a piece of a wall or a bush, and one with nearer returns on both
sides is a surface seen between two nearer things (a wall between a
person's legs); both are dropped.  A nearer return on one side only is an
occluder — a leg partly hidden behind another person's, common in a crowd —
and kept (on the simulated robot, keeping them took the detections near a
labelled person from 89 % to 97 % of the labels, seed 1).

Output: ``kind = "cluster"`` detections of person centres (the tracker's
non-foot path), all ``new``.  Vectorised over points and segments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdscan.geometry import close_pairs
from crowdscan.params import check, non_negative, positive
from crowdscan.types import BoolArray, Detections, FloatArray, IntArray, Points


@dataclass(frozen=True)
class SegmentsParams:
    """Parameters of the no-background people detector (module docstring).

    Parameters
    ----------
    jump : float
        Consecutive returns farther apart start a new segment, metres (default 0.13,
        leg_tracker's).
    max_beam_gap : int
        Consecutive returns more beams apart start a new segment (default 3).
    min_points : int
        Fewest returns of a leg (default 3).
    leg_min, leg_max : float
        End-to-end width of a leg segment, metres (defaults 0.05, 0.25).
    pair_max : float
        Widest segment taken as two legs together, metres (default 0.45).
    pair_dist : float
        Largest distance of two paired legs' centres, metres (default 0.75: a
        walker's feet are up to a stride apart; at 0.6 the simulated robot's
        crowd was split into two lone legs per person — switches 70 → 32 and
        MOTP 0.105 → 0.089 m on seed 1, the same on seeds 2–3).
    lone_existence : float
        Existence of a person seen as one lone leg (default 0.5).
    occlusion_margin : float
        A segment is in front of a neighbour return when nearer to the scanner by
        at least this, metres (default 0.1); with no neighbour return it is.
    sigma : float
        Standard deviation of a person measurement, metres (default 0.08).
    """

    jump: float = 0.13
    max_beam_gap: int = 3
    min_points: int = 3
    leg_min: float = 0.05
    leg_max: float = 0.25
    pair_max: float = 0.45
    pair_dist: float = 0.75
    lone_existence: float = 0.5
    occlusion_margin: float = 0.1
    sigma: float = 0.08

    def __post_init__(self) -> None:
        positive(self, "jump", "leg_max", "pair_max", "pair_dist", "sigma")
        check(self.max_beam_gap >= 1, f"max_beam_gap = {self.max_beam_gap} must be >= 1")
        check(self.min_points >= 1, f"min_points = {self.min_points} must be >= 1")
        check(0 <= self.leg_min < self.leg_max < self.pair_max,
              f"need 0 <= leg_min < leg_max < pair_max, got {self.leg_min}, "
              f"{self.leg_max}, {self.pair_max}")
        check(0 < self.lone_existence <= 1,
              f"lone_existence = {self.lone_existence} must be in (0, 1]")
        non_negative(self, "occlusion_margin")


@dataclass(frozen=True, eq=False)
class ScanSegments:
    """The segments of one frame's returns (points in beam order per scanner).

    Attributes
    ----------
    start, end : (S,) ndarray of int64
        Each segment's first point and one past its last.
    size : (S,) ndarray of int64
    centre : (S, 2) ndarray
        Mean of the segment's points.
    width : (S,) ndarray
        Distance of its first and last point.
    front_sides : (S,) ndarray of int64
        On how many of its two sides it is in front (0, 1, 2).
    flush : (S,) ndarray of bool
        A return beside it is at about its range (module docstring).
    """

    start: IntArray
    end: IntArray
    size: IntArray
    centre: FloatArray
    width: FloatArray
    front_sides: IntArray
    flush: BoolArray

    @property
    def in_front(self) -> BoolArray:
        """(S,) nearer to its scanner than the returns on both sides (or no return there)."""
        out: BoolArray = self.front_sides == 2
        return out


def segment_points(points: Points, origins: FloatArray, params: SegmentsParams) -> ScanSegments:
    """Cut ``points`` into segments (module docstring).

    Parameters
    ----------
    points : Points
        One frame's returns, each scanner's in increasing beam order.
    origins : (n_scanners, 2) ndarray
        Each scanner's position (same frame as the points), for the occlusion test.
    params : SegmentsParams
    """
    xy, sc, beam = points.xy, points.scanner_index, points.beam
    n = xy.shape[0]
    if n == 0:
        z = np.zeros(0, np.int64)
        return ScanSegments(z, z, z, np.zeros((0, 2)), np.zeros(0), z, np.zeros(0, bool))
    step = np.hypot(*np.diff(xy, axis=0).T)
    cut = (step > params.jump) | (np.diff(beam) > params.max_beam_gap) | (np.diff(sc) != 0)
    start = np.concatenate([[0], np.flatnonzero(cut) + 1]).astype(np.int64)
    end = np.concatenate([start[1:], [n]]).astype(np.int64)
    size = end - start
    sums = np.add.reduceat(xy, start, axis=0)
    centre = sums / size[:, None]
    width = np.hypot(*(xy[end - 1] - xy[start]).T)
    dist = np.hypot(*(xy - origins[sc]).T)
    seg_range = np.minimum.reduceat(dist, start)
    # the neighbouring returns: the point before the first and after the last, when
    # they are of the same scanner and within the beam gap (else: nothing hides it)
    m = params.occlusion_margin
    prev_i, next_i = start - 1, end
    prev_ok = (prev_i >= 0)
    prev_ok[prev_ok] &= (sc[prev_i[prev_ok]] == sc[start[prev_ok]]) & \
        (beam[start[prev_ok]] - beam[prev_i[prev_ok]] <= params.max_beam_gap)
    next_ok = next_i < n
    next_ok[next_ok] &= (sc[next_i[next_ok]] == sc[end[next_ok] - 1]) & \
        (beam[next_i[next_ok]] - beam[end[next_ok] - 1] <= params.max_beam_gap)
    # each side's neighbour minus the segment's range (+inf: no neighbour)
    ahead = np.full((2, start.size), np.inf)
    ahead[0, prev_ok] = dist[prev_i[prev_ok]] - seg_range[prev_ok]
    ahead[1, next_ok] = dist[next_i[next_ok]] - seg_range[next_ok]
    front = ahead > m
    flush = np.abs(ahead) <= m
    return ScanSegments(start, end, size, centre, width, front.sum(axis=0).astype(np.int64),
                        flush[0] | flush[1])


def _behind_surface(seg: ScanSegments, points: Points, origins: FloatArray,
                    leg_max: float) -> FloatArray:
    """Each segment's centre moved from its seen surface to the leg's axis.

    A scanner sees the near half of a leg; the mean of returns spread evenly
    across a circle of radius ``r`` seen from afar lies ``π r / 4`` in front of
    its centre.  ``r`` is half the segment's width (a two-leg segment, wider
    than ``leg_max``: a quarter of it, one leg's), so the centre moves ``π w / 8`` (``π w / 16``)
    away from the scanner.
    """
    if not seg.start.size:
        return seg.centre
    origin = origins[points.scanner_index[seg.start]]
    ray = seg.centre - origin
    norm = np.hypot(ray[:, 0], ray[:, 1])
    norm[norm == 0] = 1.0
    radius = np.where(seg.width > leg_max, seg.width / 4, seg.width / 2)
    return seg.centre + ray * (np.pi / 4 * radius / norm)[:, None]


def pair_legs(legs: FloatArray, pair_dist: float) -> tuple[IntArray, IntArray]:
    """Pairs of leg centres closer than ``pair_dist``, closest first, each leg at most once.

    Returns
    -------
    i, j : (P,) ndarray of int64
        The paired legs.
    """
    pairs, d = close_pairs(legs, pair_dist)
    if not pairs.size:
        z = np.zeros(0, np.int64)
        return z, z
    used = np.zeros(legs.shape[0], bool)
    out_i: list[int] = []
    out_j: list[int] = []
    # a greedy pass over the few candidate pairs (a handful per frame)
    for k in np.argsort(d, kind="stable").tolist():
        a, b = int(pairs[k, 0]), int(pairs[k, 1])
        if not used[a] and not used[b]:
            used[a] = used[b] = True
            out_i.append(a)
            out_j.append(b)
    return np.array(out_i, np.int64), np.array(out_j, np.int64)


def detect_people(points: Points, origins: FloatArray, stamp_ns: int,
                  params: SegmentsParams | None = None, static: BoolArray | None = None
                  ) -> Detections:
    """The people of one frame's raw returns (module docstring).

    Parameters
    ----------
    points : Points
        Every return of the frame (no background removed), beam order per scanner.
    origins : (n_scanners, 2) ndarray
        The scanners' positions.
    stamp_ns : int
    params : SegmentsParams, optional
    static : (N,) ndarray of bool, optional
        Which of ``points`` a background holds static (a moving platform's
        world grid): segments are cut and judged among all the returns, then
        one with half or more of its returns static is background, no leg.

    Returns
    -------
    Detections
        ``kind="cluster"``: person centres; existence 1 (pairs, two-leg
        segments) or ``lone_existence`` (a lone leg).
    """
    p = params or SegmentsParams()
    seg = segment_points(points, origins, p)
    ok = (seg.front_sides >= 1) & ~seg.flush & (seg.size >= p.min_points)
    if static is not None and seg.start.size:
        ok &= 2 * np.add.reduceat(static.astype(np.int64), seg.start) < seg.size
    leg = ok & (seg.width >= p.leg_min) & (seg.width <= p.leg_max)
    both = ok & (seg.width > p.leg_max) & (seg.width <= p.pair_max) & \
        (seg.size >= 2 * p.min_points)
    centre = _behind_surface(seg, points, origins, p.leg_max)
    legs = centre[leg]
    i, j = pair_legs(legs, p.pair_dist)
    lone = np.ones(legs.shape[0], bool)
    lone[i] = lone[j] = False
    xy = np.concatenate([(legs[i] + legs[j]) / 2, centre[both], legs[lone]])
    existence = np.concatenate([np.ones(i.size + int(both.sum())),
                                np.full(int(lone.sum()), p.lone_existence)])
    return Detections.build(stamp_ns, xy, p.sigma, existence=existence, kind="cluster")
