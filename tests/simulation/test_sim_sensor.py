"""Sensor model: noise statistics, quantisation, float32, dropouts, max range."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.simulation.core import run_scene
from crowdscan.simulation.scene import (
    FloorParams,
    PeopleParams,
    Scene,
    SensorParams,
    WallParams,
)
from crowdscan.simulation.sensor import NO_RETURN, STATIC, measure, scan_stamps


def test_noise_mean_and_sigma_over_many_beams() -> None:
    sensor = SensorParams(noise_sigma=0.015, quantum=0.001, dropout=0.0, range_max=30.0)
    true = np.full(200_000, 7.3)
    r, hit = measure(true, np.zeros(true.shape[0], np.int64), sensor, np.random.default_rng(1))
    err = r - true
    # mean within 4 standard errors, σ within 1 % (+ the mm quantisation's q²/12)
    assert abs(err.mean()) < 4 * 0.015 / np.sqrt(true.size)
    assert np.sqrt(0.015**2 + 0.001**2 / 12) == pytest.approx(err.std(), rel=0.01)
    # quantised to mm and float32-representable
    assert np.allclose(np.round(r * 1000), r * 1000, atol=1e-3)
    assert (r.astype(np.float32).astype(np.float64) == r).all()
    assert (hit == 0).all()


def test_dropout_rate_and_range_limits() -> None:
    sensor = SensorParams(noise_sigma=0.0, dropout=0.05, range_min=0.5, range_max=10.0)
    n = 100_000
    true = np.concatenate((np.full(n, 5.0), np.full(n, 12.0), np.full(n, np.inf),
                           np.full(n, 0.2)))
    hit = np.concatenate((np.full(n, 3), np.full(n, STATIC), np.full(n, NO_RETURN),
                          np.full(n, 4)))
    r, h = measure(true, hit, sensor, np.random.default_rng(2))
    near = r[:n]
    assert np.isnan(near).mean() == pytest.approx(0.05, abs=0.004)
    assert (near[~np.isnan(near)] == 5.0).all()
    assert (h[:n][~np.isnan(near)] == 3).all() and (h[:n][np.isnan(near)] == NO_RETURN).all()
    # beyond max range and no hit → +Inf (unless dropped out → NaN); never a hit
    far = r[n:3 * n]
    assert np.isposinf(far[~np.isnan(far)]).all()
    assert (h[n:] == NO_RETURN).all()
    # below range_min → NaN
    assert np.isnan(r[3 * n:]).all()


def test_scanner_stamps_have_phase_and_rate() -> None:
    s = SensorParams(rate=12.5, phase=0.031)
    st = scan_stamps(s, 2.0)
    assert st[0] == 31_000_000
    assert (np.diff(st) == 80_000_000).all()
    assert st[-1] < 2_000_000_000 and st.shape[0] == 25


def test_unsynchronised_scanners_and_sorted_scans() -> None:
    sensors = tuple(SensorParams(name=f"/scan_{k}", x=0.0, y=-3.0 + 6.0 * k,
                                 yaw_deg=90.0 - 180.0 * k, rate=20.0, phase=0.013 * (k + 1))
                    for k in range(2))
    scene = Scene("t", "legs", FloorParams(-2, 2, -2, 2), sensors, (),
                  people=PeopleParams(count=2, group_fraction=0.0))
    sim = run_scene(scene, 1.0, seed=0)
    stamps = [s.stamp_ns for s in sim.scans]
    assert stamps == sorted(stamps)
    first = {s.scanner.name: s.stamp_ns for s in reversed(sim.scans)}
    assert first == {"/scan_0": 13_000_000, "/scan_1": 26_000_000}
    # scan_1 faces the other way: poses are the true ones, source "simulation"
    assert sim.scanners[1].pose.y == 3.0
    assert sim.scanners[1].pose.yaw == pytest.approx(-np.pi / 2)
    assert {s.pose_source for s in sim.scanners} == {"simulation"}


def test_walls_give_exact_static_ranges_without_noise() -> None:
    sensor = SensorParams(x=0.0, y=0.0, fov_deg=90.0, n_beams=91, noise_sigma=0.0, quantum=0.0,
                          dropout=0.0, range_max=40.0)
    wall = WallParams(((10.0, -20.0), (10.0, 20.0)))
    scene = Scene("t", "legs", FloorParams(-3, -1, -1, 1), (sensor,), (wall,),
                  people=PeopleParams(count=0))
    sim = run_scene(scene, 0.05, seed=0)
    ang = sim.scanners[0].angles
    np.testing.assert_allclose(sim.scans[0].ranges, (10.0 / np.cos(ang)).astype(np.float32),
                               rtol=1e-7)
    assert (sim.hit_id[0] == STATIC).all()


def test_scanners_see_each_others_housing_but_not_their_own() -> None:
    sensors = (SensorParams(name="/scan_0", x=0.0, y=0.0, yaw_deg=0.0, fov_deg=10.0,
                            n_beams=11, noise_sigma=0.0, quantum=0.0, dropout=0.0),
               SensorParams(name="/scan_1", x=5.0, y=0.0, yaw_deg=180.0, fov_deg=10.0,
                            n_beams=11, noise_sigma=0.0, quantum=0.0, dropout=0.0,
                            housing_radius=0.1))
    scene = Scene("t", "legs", FloorParams(1, 2, 3, 4), sensors, (),
                  people=PeopleParams(count=0))
    sim = run_scene(scene, 0.05, seed=0)
    by = {s.scanner.name: (s, h) for s, h in zip(sim.scans, sim.hit_id, strict=True)}
    s0, h0 = by["/scan_0"]
    assert s0.ranges[5] == pytest.approx(4.9, abs=1e-6) and h0[5] == STATIC
    s1, _ = by["/scan_1"]
    assert s1.ranges[5] == pytest.approx(5.0 - 0.08, abs=1e-6)
    assert np.isposinf(s1.ranges[0])
