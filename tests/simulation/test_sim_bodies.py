"""Bodies mode (torso ellipse + arms), mixed pixels at depth edges."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.simulation.bodies import Torsos, arms
from crowdscan.simulation.core import run_scene
from crowdscan.simulation.scene import (
    FloorParams,
    PeopleParams,
    Scene,
    SensorParams,
    WallParams,
)
from crowdscan.simulation.sensor import MIXED, STATIC, mixed_pixels


def test_arms_swing_in_opposition_and_hang_still_when_standing() -> None:
    t = np.arange(0, 4, 0.01)
    n_t = t.shape[0]
    pos = np.zeros((n_t, 2, 2))
    vel = np.zeros((n_t, 2, 2))
    vel[:, 0, 0] = 1.3             # person 0 walks along +x, person 1 stands
    heading = np.zeros((n_t, 2))
    phase = np.repeat((1.8 * t)[:, None], 2, axis=1)
    body = Torsos(np.array([[0.22, 0.13], [0.2, 0.12]]))
    left, right = arms(pos, vel, heading, phase, body, PeopleParams())
    # walking: fore-aft swing of ±0.17·1.3 m, left and right opposite
    assert left[:, 0, 0].max() == pytest.approx(0.221, abs=0.002)
    np.testing.assert_allclose(left[:, 0, 0], -right[:, 0, 0], atol=1e-12)
    # outside the shoulders on their own side
    assert (left[:, 0, 1] > 0.22).all() and (right[:, 0, 1] < -0.22).all()
    # standing: still
    assert np.ptp(left[:, 1], axis=0).max() == 0.0


def test_standing_body_is_an_arc_with_arms_beside() -> None:
    sensor = SensorParams(x=0, y=0, fov_deg=60.0, n_beams=601, rate=10.0, noise_sigma=0.0,
                          quantum=0.0, dropout=0.0)
    scene = Scene("t", "bodies", FloorParams(2.0, 4.0, -1.0, 1.0), (sensor,),
                  people=PeopleParams(count=1, group_fraction=0.0, stand_probability=1.0,
                                      stand_min=100.0, stand_max=100.0, speed_mean=0.1,
                                      speed_sd=0.0))
    sim = run_scene(scene, 0.2, seed=1)
    hit = sim.hit_id[0]
    on = np.flatnonzero(hit == 1)
    assert on.size > 10
    # the returns span the torso plus the arms: wider than the torso's long axis
    from crowdscan.geometry import polar_to_xy
    xy = polar_to_xy(sim.scans[0].ranges[on], sim.scanners[0].angles[on])
    extent = np.hypot(*(xy.max(axis=0) - xy.min(axis=0)))
    assert extent > 0.2


def test_mixed_pixels_lie_between_near_and_far() -> None:
    sensor = SensorParams(mixed_pixel=1.0, mixed_jump=0.3)
    r = np.array([5.0, 5.0, 2.0, 2.0, 2.0, 5.0, 5.0, np.inf, np.inf])
    hit = np.array([STATIC, STATIC, 3, 3, 3, STATIC, STATIC, -2, -2])
    out, h = mixed_pixels(r, hit, sensor, np.random.default_rng(0))
    assert h.tolist() == [STATIC, MIXED, 3, 3, 3, MIXED, STATIC, -2, -2]
    assert 2.0 < out[1] < 5.0 and 2.0 < out[5] < 5.0
    assert (out[[0, 2, 3, 4, 6]] == r[[0, 2, 3, 4, 6]]).all()
    # never with an infinite far side, never without an edge
    none, h0 = mixed_pixels(r, hit, SensorParams(mixed_pixel=0.0), np.random.default_rng(0))
    assert (h0 == hit).all() and np.array_equal(none, r)


def test_mixed_pixel_rate_in_a_scene() -> None:
    sensor = SensorParams(x=0, y=0, fov_deg=90.0, n_beams=901, rate=20.0, noise_sigma=0.0,
                          quantum=0.0, dropout=0.0, mixed_pixel=0.5)
    wall = WallParams(((6.0, -6.0), (6.0, 6.0)))
    scene = Scene("t", "legs", FloorParams(1.0, 5.0, -2.0, 2.0), (sensor,), (wall,),
                  people=PeopleParams(count=5, group_fraction=0.0))
    sim = run_scene(scene, 2.0, seed=2)
    hits = np.concatenate(sim.hit_id)
    n_mixed = int((hits == MIXED).sum())
    # 5 people × 2 legs × ≤ 2 edges per scan, half of them mixed
    assert 0 < n_mixed < 0.5 * 20 * len(sim.scans)


def test_lab_people_leave_and_come_back_through_the_door() -> None:
    from crowdscan.simulation import simulate

    sim = simulate("lab", duration=120.0, seed=5)
    m = sim.motion
    assert m is not None
    counts = m.present.sum(axis=1)
    assert counts.max() <= 6 and counts.min() >= 2 and np.ptp(counts) >= 2
    # presence changes only near the door, and present people are on the floor
    assert sim.scene.floor.contains(m.pos[m.present]).all()
    change = np.argwhere(m.present[1:] != m.present[:-1])
    assert change.shape[0] >= 2
    at = m.pos[change[:, 0] + 1, change[:, 1]]
    assert (np.hypot(at[:, 0] - 4.0, at[:, 1] - 6.0) < 1.0).all()
    # ground truth rows only for people in the room
    per_frame = [s.stop - s.start for _, s in sim.gt.frames()]
    assert min(per_frame) >= 2 and max(per_frame) <= 6
