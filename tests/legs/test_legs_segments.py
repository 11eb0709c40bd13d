"""The no-background people detector: leg segments of a raw scan paired into people."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.errors import ConfigError
from crowdscan.legs.features import N_FEATURES, segment_features
from crowdscan.legs.segments import SegmentsParams, detect_people, pair_legs, segment_points
from crowdscan.types import Points

ANGLES = np.arange(-0.6, 0.6, 0.004)


def _scan(legs: list[tuple[float, float]], radius: float = 0.06, wall: float = 4.0
          ) -> Points:
    """A scanner at the origin: a wall at ``wall`` m and circular legs in front."""
    d = np.stack([np.cos(ANGLES), np.sin(ANGLES)], axis=1)
    r = np.full(ANGLES.size, wall / np.cos(ANGLES).clip(0.5))
    for cx, cy in legs:
        b = d @ np.array([cx, cy])
        disc = b**2 - (cx * cx + cy * cy - radius * radius)
        hit = disc >= 0
        r[hit] = np.minimum(r[hit], b[hit] - np.sqrt(disc[hit]))
    xy = d * r[:, None]
    n = ANGLES.size
    return Points(xy, np.zeros(n, np.int64), np.arange(n, dtype=np.int64))


ORIGIN = np.zeros((1, 2))


def test_two_legs_make_one_person_at_their_midpoint() -> None:
    det = detect_people(_scan([(2.0, -0.15), (2.0, 0.15)]), ORIGIN, 7)
    assert det.kind == "cluster" and det.stamp_ns == 7
    assert len(det) == 1
    # the seen surfaces moved back to the legs' axes
    assert det.xy[0] == pytest.approx([2.0, 0.0], abs=0.015)
    assert det.existence.tolist() == [1.0]


def test_lone_leg_and_two_people() -> None:
    det = detect_people(_scan([(2.0, -0.15), (2.0, 0.15), (3.0, 1.0)]), ORIGIN, 0)
    order = np.argsort(det.xy[:, 0])
    assert det.xy[order][:, 1] == pytest.approx([0.0, 1.0], abs=0.03)
    assert det.existence[order].tolist() == [1.0, 0.5]


def test_wall_alone_and_thin_posts_are_not_people() -> None:
    assert len(detect_people(_scan([]), ORIGIN, 0)) == 0
    # a thin post (1 cm): fewer than min_points returns / narrower than leg_min
    assert len(detect_people(_scan([(2.0, 0.0)], radius=0.005), ORIGIN, 0)) == 0
    # a 0.6 m wide column is no leg and no pair of legs
    assert len(detect_people(_scan([(2.0, 0.0)], radius=0.3), ORIGIN, 0)) == 0


def test_segments_of_a_wall_corner_are_not_in_front() -> None:
    # a leg-wide step of the wall (not nearer than both neighbours) is no leg
    seg = segment_points(_scan([(2.0, 0.0)]), ORIGIN, SegmentsParams())
    leg = np.flatnonzero(seg.size < 60)
    assert leg.size == 1 and seg.in_front[leg[0]]
    assert not seg.in_front[seg.size >= 60].any()   # the wall pieces either side


def test_pairing_is_closest_first_each_leg_once() -> None:
    legs = np.array([[0.0, 0.0], [0.3, 0.0], [0.5, 0.0], [2.0, 0.0]])
    i, j = pair_legs(legs, 0.6)
    assert sorted(zip(i.tolist(), j.tolist(), strict=True)) == [(1, 2)]
    assert pair_legs(np.zeros((0, 2)), 0.6)[0].size == 0


def test_empty_frame_and_bad_params() -> None:
    empty = Points.empty()
    assert len(detect_people(empty, ORIGIN, 0)) == 0
    with pytest.raises(ConfigError):
        SegmentsParams(leg_min=0.3, leg_max=0.25)
    with pytest.raises(ConfigError):
        SegmentsParams(lone_existence=0.0)


def test_segment_features_of_a_leg_and_a_wall() -> None:
    pts = _scan([(2.0, 0.0)], radius=0.1)
    seg = segment_points(pts, ORIGIN, SegmentsParams())
    f = segment_features(seg, pts, ORIGIN)
    assert f.shape == (seg.start.size, N_FEATURES)
    leg = int(np.flatnonzero(seg.size < 60)[0])
    assert f[leg, 0] == seg.size[leg] and f[leg, 8] == 1.0
    assert f[leg, 4] == pytest.approx(0.1, abs=0.01)        # the circle fit's radius
    assert f[leg, 5] < 0.005 and f[leg, 7] == pytest.approx(1.9, abs=0.01)
    wall = int(np.argmax(seg.size))
    assert f[wall, 3] < 1e-6 < f[leg, 3]                    # a wall is a line, a leg is not
    assert segment_features(segment_points(Points.empty(), ORIGIN, SegmentsParams()),
                            Points.empty(), ORIGIN).shape == (0, N_FEATURES)


def test_a_leg_partly_hidden_on_one_side_is_kept() -> None:
    # the far leg at 3 m peeks out beside a nearer leg at 2 m: its near-side neighbour
    # is the occluder (nearer), its other side is the wall (farther)
    points = _scan([(2.0, 0.0), (3.0, 0.13)])
    seg = segment_points(points, ORIGIN, SegmentsParams())
    far = np.flatnonzero((seg.size < 60) & (np.hypot(*seg.centre.T) > 2.5))
    assert far.size == 1
    assert seg.front_sides[far[0]] == 1 and not seg.flush[far[0]] and not seg.in_front[far[0]]
    det = detect_people(points, ORIGIN, 0)
    assert np.hypot(det.xy[:, 0] - 3.0, det.xy[:, 1] - 0.13).min() < 0.1


def test_a_surface_between_two_nearer_things_is_no_leg() -> None:
    # the wall seen in the 0.2 m gap between two posts: nearer returns on both sides
    points = _scan([(2.0, -0.2), (2.0, 0.2)], radius=0.08, wall=2.3)
    seg = segment_points(points, ORIGIN, SegmentsParams())
    gap = np.flatnonzero(np.abs(np.hypot(*seg.centre.T) - 2.3) < 0.05)
    assert gap.size and (seg.front_sides[gap] == 0).all()
    det = detect_people(points, ORIGIN, 0)
    assert np.hypot(det.xy[:, 0] - 2.3, det.xy[:, 1]).min() > 0.2
