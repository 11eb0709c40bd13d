"""Occupancy grid: times not scans; standing people stay dynamic; boxes static; walls released."""

from __future__ import annotations

import numpy as np
import pytest
from bgsynth import cast, make_scanner, scan_at

from crowdscan.background import OccupancyBackground, OccupancyParams, make_background
from crowdscan.errors import ConfigError, InputError
from crowdscan.types import NS_PER_S, Scan, Scanner

FAST = OccupancyParams(time_to_static=2.0, time_to_release=0.5, learn_time=2.0)


def _learn(model: OccupancyBackground, sc: Scanner, rng: np.random.Generator, n: int) -> int:
    for k in range(n):
        model.foreground(scan_at(sc, k, cast(sc, 5.0, [], rng)[0]))
    return n


@pytest.mark.parametrize("rate", [10.0, 30.0])
def test_box_becomes_static_after_configured_time(rate: float) -> None:
    rng = np.random.default_rng(4)
    sc = make_scanner(rate=rate)
    model = OccupancyBackground([sc], FAST)
    k = _learn(model, sc, rng, round(2.2 * rate))
    assert model.ready(sc.name)
    box = [(2.0, 0.0, 0.3)]
    n_static = round(FAST.time_to_static * rate)
    became = None
    for i in range(1, 2 * n_static):
        r, hit = cast(sc, 5.0, box, rng)
        fg = model.foreground(scan_at(sc, k, r))
        k += 1
        on_box = hit == 0
        assert on_box.sum() > 5
        assert not fg[hit == -1].any()          # the room stays static meanwhile
        if became is None and not fg[on_box].any():
            became = i
        if became is not None:
            assert not fg[on_box].any()          # and the box stays static
    assert became is not None and abs(became - n_static) <= 1


@pytest.mark.parametrize("rate", [10.0, 30.0])
def test_standing_person_shorter_than_static_time_stays_dynamic(rate: float) -> None:
    rng = np.random.default_rng(5)
    sc = make_scanner(rate=rate)
    model = OccupancyBackground([sc], FAST)
    k = _learn(model, sc, rng, round(2.2 * rate))
    person = [(1.5, 1.0, 0.15)]
    # stand 0.8 × time_to_static, step away for 0.2 s, stand again: memory must not add up
    for stand in (0.8, 0.8):
        for _ in range(round(stand * FAST.time_to_static * rate)):
            r, hit = cast(sc, 5.0, person, rng)
            fg = model.foreground(scan_at(sc, k, r))
            k += 1
            assert fg[hit == 0].all() and (hit == 0).sum() > 3
            assert not fg[hit == -1].any()
        for _ in range(round(0.2 * rate)):
            r, hit = cast(sc, 5.0, [], rng)
            assert not model.foreground(scan_at(sc, k, r)).any()
            k += 1


def test_removed_wall_is_released() -> None:
    rng = np.random.default_rng(6)
    sc = make_scanner()
    model = OccupancyBackground([sc], FAST)
    k = _learn(model, sc, rng, 25)
    wall = cast(sc, 5.0, [], rng)[0]
    assert model.static(scan_at(sc, k, wall)).all()
    # the wall goes: beams 100..199 now see 7 m (or nothing) for time_to_release
    for _ in range(round(FAST.time_to_release * 10)):
        r = cast(sc, 5.0, [], rng)[0]
        r[100:150] = 7.0 + rng.normal(0, 0.01, 50)
        r[150:200] = np.inf
        model.foreground(scan_at(sc, k, r))
        k += 1
    # something at the old wall position is dynamic again
    back = cast(sc, 5.0, [], rng)[0]
    static = model.static(scan_at(sc, k, back))
    assert not static[100:200].any()
    assert static[:100].all() and static[200:].all()
    p = model.probability(sc.name)
    assert p.shape == (361, 160)
    assert p[100:200, 98:102].max() <= 0.5 + 1e-12


def test_nan_updates_nothing_and_range_limits() -> None:
    rng = np.random.default_rng(7)
    sc = make_scanner()
    model = OccupancyBackground([sc], FAST)
    k = _learn(model, sc, rng, 25)
    before = model.probability(sc.name).copy()
    r = np.full(sc.n_beams, np.nan)
    assert not model.foreground(scan_at(sc, k, r)).any()
    assert np.array_equal(model.probability(sc.name), before)


def test_rate_estimated_from_stamps_when_scan_time_unknown() -> None:
    rng = np.random.default_rng(8)
    known = make_scanner(rate=10.0)
    unknown = Scanner("/u", "u", known.angle_min, known.angle_increment, known.n_beams,
                      known.range_min, known.range_max, known.pose, 0.0)
    a = OccupancyBackground([known], FAST)
    b = OccupancyBackground([unknown], FAST)
    for k in range(60):
        r = cast(known, 5.0, [(2.0, 0.0, 0.2)] if k > 30 else [], rng)[0]
        stamp = round(k * 0.1 * NS_PER_S)
        fa = a.foreground(Scan(known, stamp, r, k))
        fb = b.foreground(Scan(unknown, stamp, r, k))
        assert np.array_equal(fa, fb)
    assert np.array_equal(a.probability("/scan"), b.probability("/u"))


def test_bad_input_and_params() -> None:
    sc = make_scanner()
    frozen = Scanner("/z", "z", sc.angle_min, sc.angle_increment, sc.n_beams, sc.range_min,
                     sc.range_max, sc.pose, 0.0)
    model = make_background("occupancy", [frozen], OccupancyParams(rate_scans=3))
    with pytest.raises(InputError, match="topic /z: scan 2: cannot estimate the scan rate"):
        for k in range(3):
            model.foreground(Scan(frozen, 0, np.ones(361), k))
    with pytest.raises(ConfigError, match=r"learn_time = 1\.0 must be >= time_to_static"):
        OccupancyParams(learn_time=1.0)
    with pytest.raises(ConfigError, match=r"p_static = 0\.4"):
        OccupancyParams(p_static=0.4)
    with pytest.raises(ConfigError, match="at most 8000 scans"):
        OccupancyBackground([make_scanner(rate=1000.0)],
                            OccupancyParams(time_to_static=10.0, learn_time=10.0))
    with pytest.raises(ConfigError, match="needs OccupancyParams"):
        make_background("occupancy", [sc], object())  # type: ignore[arg-type]
    with pytest.raises(InputError, match="no occupancy grid yet"):
        OccupancyBackground([frozen]).probability("/z")
