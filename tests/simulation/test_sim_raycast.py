"""Analytic ray casts: circles, ellipses, segments, occlusion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdscan.simulation.core import run_scene
from crowdscan.simulation.raycast import (
    beam_directions,
    cast_circles,
    cast_ellipses,
    cast_segments,
)
from crowdscan.simulation.scene import (
    FloorParams,
    PeopleParams,
    Scene,
    SensorParams,
    WallParams,
)
from crowdscan.simulation.sensor import NO_RETURN, STATIC

O = np.zeros(2)


@pytest.mark.parametrize(("d", "a"), [(1.0, 0.05), (3.7, 0.2), (12.0, 0.06)])
def test_circle_straight_ahead_is_d_minus_a(d: float, a: float) -> None:
    dirs = beam_directions(0.0, np.array([0.0]))
    t, idx = cast_circles(O, dirs, np.array([[d, 0.0]]), np.array([a]))
    assert t[0] == pytest.approx(d - a, abs=1e-12)
    assert idx[0] == 0


def test_circle_tangent_and_missing_beams() -> None:
    d, a = 2.0, 0.5
    tangent = math.asin(a / d)
    dirs = beam_directions(0.0, np.array([tangent - 1e-9, tangent + 1e-6, -tangent - 1e-6]))
    t, idx = cast_circles(O, dirs, np.array([[d, 0.0]]), np.array([a]))
    # just inside the tangent: hits near the tangent point at distance √(d² − a²)
    assert t[0] == pytest.approx(math.sqrt(d * d - a * a), abs=1e-3)
    assert idx.tolist()[1:] == [-1, -1]
    assert np.isinf(t[1:]).all()


def test_circle_behind_origin_is_not_hit() -> None:
    dirs = beam_directions(0.0, np.array([0.0]))
    t, idx = cast_circles(O, dirs, np.array([[-2.0, 0.0]]), np.array([0.3]))
    assert np.isinf(t[0]) and idx[0] == -1


def test_nearest_circle_wins() -> None:
    dirs = beam_directions(0.0, np.array([0.0, 0.5]))
    centers = np.array([[5.0, 0.0], [2.0, 0.0]])
    t, idx = cast_circles(O, dirs, centers, np.array([0.1, 0.1]))
    assert idx[0] == 1 and t[0] == pytest.approx(1.9)
    assert idx[1] == -1


def test_ellipse_axes_and_rotation() -> None:
    dirs = beam_directions(0.0, np.array([0.0]))
    c = np.array([[4.0, 0.0]])
    # long axis across the beam: the beam meets the short semi-axis
    t, _ = cast_ellipses(O, dirs, c, np.array([[0.3, 0.1]]), np.array([math.pi / 2]))
    assert t[0] == pytest.approx(4.0 - 0.1, abs=1e-12)
    t, _ = cast_ellipses(O, dirs, c, np.array([[0.3, 0.1]]), np.array([0.0]))
    assert t[0] == pytest.approx(4.0 - 0.3, abs=1e-12)
    # a beam at height y hits the ellipse x²/a² + y²/b² = 1 (axis-aligned) at
    # x = c − a√(1 − y²/b²): use beams through points of known height
    a, b = 0.3, 0.2
    ys = np.array([0.0, 0.05, 0.1, 0.15])
    xs = 4.0 - a * np.sqrt(1 - ys**2 / b**2)
    ang = np.arctan2(ys, xs)
    t, idx = cast_ellipses(O, beam_directions(0.0, ang), c, np.array([[a, b]]), np.array([0.0]))
    np.testing.assert_allclose(t, np.hypot(xs, ys), atol=1e-9)
    assert (idx == 0).all()


def test_ellipse_equals_circle_when_round() -> None:
    rng = np.random.default_rng(0)
    ang = rng.uniform(-0.3, 0.3, 200)
    dirs = beam_directions(0.0, ang)
    c = np.array([[3.0, 0.2], [5.0, -0.4]])
    tc, ic = cast_circles(O, dirs, c, np.array([0.25, 0.4]))
    te, ie = cast_ellipses(O, dirs, c, np.array([[0.25, 0.25], [0.4, 0.4]]), rng.uniform(0, 3, 2))
    np.testing.assert_allclose(te, tc, atol=1e-9)
    assert (ie == ic).all()


def test_segment_hits_and_misses() -> None:
    seg = np.array([[3.0, -1.0, 3.0, 1.0]])
    ang = np.array([0.0, math.atan2(1.0, 3.0) - 1e-9, math.atan2(1.0, 3.0) + 1e-6, math.pi])
    t, idx = cast_segments(O, beam_directions(0.0, ang), seg)
    assert t[0] == pytest.approx(3.0)
    assert t[1] == pytest.approx(math.hypot(3.0, 1.0), abs=1e-6)
    assert idx.tolist()[2:] == [-1, -1]
    # a beam parallel to a segment never hits it
    t, idx = cast_segments(O, beam_directions(0.0, np.array([0.0])), np.array([[1, 0, 2, 0.0]]))
    assert idx[0] == -1


def _one_person_scene(mode: str) -> Scene:
    sensor = SensorParams(name="/scan_0", x=0.0, y=0.0, yaw_deg=0.0, fov_deg=90.0, n_beams=901,
                          rate=10.0, range_max=20.0, noise_sigma=0.0, quantum=0.0, dropout=0.0)
    wall = WallParams(((6.0, -5.0), (6.0, 5.0)))
    return Scene("test", mode, FloorParams(1.0, 5.0, -2.0, 2.0), (sensor,), (wall,),
                 people=PeopleParams(count=1, group_fraction=0.0, stand_probability=1.0))


@pytest.mark.parametrize("mode", ["legs", "bodies"])
def test_wall_behind_person_is_occluded(mode: str) -> None:
    sim = run_scene(_one_person_scene(mode), 0.35, seed=4)
    for scan, hit in zip(sim.scans, sim.hit_id, strict=True):
        r = scan.ranges
        person = hit > 0
        assert person.any()
        # beams on the person stop short of the wall; every other finite beam hits the wall
        assert (r[person] < 5.9).all()
        ang = scan.scanner.angles
        wall_range = 6.0 / np.cos(ang)
        static = hit == STATIC
        np.testing.assert_allclose(r[static], wall_range[static], atol=1e-4)
        # the wall is occluded exactly where the person is
        assert not (static & person).any()
        assert ((hit == NO_RETURN) == ~np.isfinite(r)).all()


@pytest.mark.parametrize(("fov", "n", "sign"),
                         [(180.0, 361, 1), (270.0, 1081, 1), (110.0, 441, -1)])
def test_fan_candidates_give_the_dense_result(fov: float, n: int, sign: int) -> None:
    from crowdscan.simulation.raycast import cast_circles_fan, cast_ellipses_fan, fan_candidates

    rng = np.random.default_rng(7)
    origin = np.array([0.5, -1.0])
    yaw = 0.7
    inc = sign * np.radians(fov) / (n - 1)
    a0 = -sign * np.radians(fov) / 2
    angles = a0 + inc * np.arange(n)
    dirs = beam_directions(yaw, angles)
    centers = origin + rng.uniform(-8, 8, (300, 2))
    radii = rng.uniform(0.04, 0.3, 300)
    shape, beam = fan_candidates(origin, yaw, a0, inc, n, centers, radii)
    assert shape.size < 0.2 * n * 300
    t_dense, i_dense = cast_circles(origin, dirs, centers, radii)
    t_fan, i_fan = cast_circles_fan(origin, dirs, shape, beam, centers, radii)
    np.testing.assert_allclose(t_fan, t_dense, rtol=1e-12)
    np.testing.assert_array_equal(i_fan, i_dense)
    assert (i_dense >= 0).sum() > 50
    axes = np.column_stack((radii, radii * rng.uniform(0.4, 1.0, 300)))
    rot = rng.uniform(-np.pi, np.pi, 300)
    t_dense, i_dense = cast_ellipses(origin, dirs, centers, axes, rot)
    t_fan, i_fan = cast_ellipses_fan(origin, dirs, shape, beam, centers, axes, rot)
    np.testing.assert_allclose(t_fan, t_dense, rtol=1e-12)
    np.testing.assert_array_equal(i_fan, i_dense)
