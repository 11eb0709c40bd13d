"""SE(2) and polar geometry: hypothesis round trips and exact oracles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from crowdscan.geometry import (
    BRUTE_PAIRS,
    close_pairs,
    compose,
    inverse_transform_points,
    invert,
    polar_to_xy,
    relative,
    rotation,
    squared_distances,
    transform_points,
    wrap_angle,
    xy_to_polar,
)
from crowdscan.types import ScannerPose

coords = st.floats(-100, 100)
angles = st.floats(-10, 10)
poses = st.builds(ScannerPose, coords, coords, angles)
points = st.lists(st.tuples(coords, coords), min_size=1, max_size=10)


def close_pose(a: ScannerPose, b: ScannerPose) -> None:
    assert a.x == pytest.approx(b.x, abs=1e-9)
    assert a.y == pytest.approx(b.y, abs=1e-9)
    assert math.cos(a.yaw - b.yaw) == pytest.approx(1.0, abs=1e-12)


@given(poses)
def test_invert_is_inverse(p: ScannerPose) -> None:
    close_pose(compose(invert(p), p), ScannerPose())
    close_pose(compose(p, invert(p)), ScannerPose())


@given(poses, poses, poses)
def test_compose_is_associative(a: ScannerPose, b: ScannerPose, c: ScannerPose) -> None:
    close_pose(compose(compose(a, b), c), compose(a, compose(b, c)))


@given(poses, poses, points)
def test_compose_matches_matrices_and_point_maps(a: ScannerPose, b: ScannerPose,
                                                 pts: list[tuple[float, float]]) -> None:
    m = a.matrix() @ b.matrix()
    ab = compose(a, b)
    assert np.allclose(ab.matrix(), m, atol=1e-9)
    p = np.array(pts)
    assert np.allclose(transform_points(ab, p), transform_points(a, transform_points(b, p)),
                       atol=1e-8)


@given(poses, points)
def test_transform_round_trip(p: ScannerPose, pts: list[tuple[float, float]]) -> None:
    xy = np.array(pts)
    before = xy.copy()
    back = inverse_transform_points(p, transform_points(p, xy))
    assert np.allclose(back, xy, atol=1e-9)
    assert np.array_equal(xy, before)  # inputs untouched


@given(poses, poses)
def test_relative(a: ScannerPose, b: ScannerPose) -> None:
    close_pose(compose(a, relative(a, b)), b)


@given(st.floats(-1e3, 1e3))
def test_wrap_angle_range_and_equivalence(a: float) -> None:
    w = float(wrap_angle(a))
    assert -math.pi <= w < math.pi
    assert math.cos(w - a) == pytest.approx(1.0, abs=1e-9)


@settings(max_examples=50)
@given(st.lists(st.tuples(st.floats(0.01, 50), st.floats(-3.1, 3.1)), min_size=1, max_size=20))
def test_polar_round_trip(pairs: list[tuple[float, float]]) -> None:
    r, a = np.array(pairs).T
    back_r, back_a = xy_to_polar(polar_to_xy(r, a))
    assert np.allclose(back_r, r, rtol=1e-12)
    assert np.allclose(back_a, a, atol=1e-12)


def test_exact_oracles() -> None:
    assert np.allclose(rotation(math.pi / 2), [[0, -1], [1, 0]], atol=1e-15)
    p = ScannerPose(1.0, 2.0, math.pi / 2)
    assert np.allclose(transform_points(p, [[1.0, 0.0]]), [[1.0, 3.0]])
    assert np.allclose(polar_to_xy([2.0], [math.pi]), [[-2.0, 0.0]])
    inv = invert(p)
    assert (inv.x, inv.y) == pytest.approx((-2.0, 1.0))
    assert inv.yaw == pytest.approx(-math.pi / 2)


@pytest.mark.parametrize("n", [2, 60, 150])
def test_close_pairs_are_the_trees_and_the_matrix_floats(n: int) -> None:
    # 60 points: the distance matrix; 150: the k-d tree (n² > BRUTE_PAIRS)
    assert 60 * 60 <= BRUTE_PAIRS < 150 * 150
    rng = np.random.default_rng(n)
    xy = rng.uniform(0.0, 5.0, (n, 2))
    xy[1] = xy[0] + [0.3, 0.4]            # a pair at 0.5 m, up to rounding
    every = squared_distances(xy, xy)
    for r in (0.0, 0.5, float(np.hypot(0.3, 0.4)), 0.9):
        pairs, d2 = close_pairs(xy, r)
        want = cKDTree(xy).query_pairs(r, output_type="ndarray")
        assert pairs.tolist() == sorted(map(list, want.tolist()))     # (i, j) order
        # the squared distances are the matrix's, bit for bit, on either path
        assert d2.tobytes() == every[pairs[:, 0], pairs[:, 1]].tobytes()
