"""Reference background: learned ranges, foreground oracle, streaming, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bgsynth import cast, make_scanner, scan_at

from crowdscan.background import (
    BackgroundModel,
    ReferenceBackground,
    ReferenceParams,
    make_background,
)
from crowdscan.background.reference import background_ranges
from crowdscan.errors import ConfigError, InputError
from crowdscan.types import Scan


def _walker(k: int) -> list[tuple[float, float, float]]:
    return [(3.0 * np.cos(0.05 * k), 1.0 + np.sin(0.05 * k), 0.1)]


def test_background_percentile_ignores_people_passing() -> None:
    rng = np.random.default_rng(1)
    sc = make_scanner()
    stack = np.stack([cast(sc, 5.0, _walker(k), rng)[0] for k in range(100)])
    bg = background_ranges(stack, ReferenceParams())
    assert np.all(np.abs(bg - 5.0) < 0.05)


def test_background_is_farthest_supported_range() -> None:
    # beam 0: wall at 5 seen 3 times of 10 behind a person at 2 → 5
    # beam 1: +inf mostly, a wall at 5.5 seen 3 times → 5.5 (range-limit flicker)
    # beam 2: never valid → +inf;  beam 3: people passing at ever different ranges → +inf
    # beam 4: one stray far return does not count → 3
    stack = np.full((10, 5), np.inf)
    stack[:, 0] = [2.0] * 7 + [5.0, 5.01, 4.99]
    stack[[0, 4, 8], 1] = [5.5, 5.51, 5.49]
    stack[:, 2] = np.nan
    stack[:, 3] = np.linspace(1.0, 4.0, 10)
    stack[:, 4] = [3.0] * 9 + [9.0]
    bg = background_ranges(stack, ReferenceParams(support_fraction=0.3, min_support=3))
    np.testing.assert_allclose(bg, [5.0, 5.5, np.inf, np.inf, 3.0])
    # a dense crowd hiding the wall 94 % of the time: still the wall
    crowd = np.where(np.arange(100)[:, None] % 17 == 0, 8.0, 3.0 + 0.01 * np.arange(100)[:, None])
    assert background_ranges(crowd, ReferenceParams())[0] == 8.0
    assert np.all(background_ranges(np.full((5, 3), np.nan), ReferenceParams()) == np.inf)


def test_foreground_exact_on_synthetic_room() -> None:
    rng = np.random.default_rng(2)
    sc = make_scanner()
    model = make_background("reference", [sc], ReferenceParams(learn_time=2.0))
    assert isinstance(model, BackgroundModel)
    tp = fp = fn = 0
    for k in range(120):
        r, hit = cast(sc, 5.0, _walker(k), rng)
        fg = model.foreground(scan_at(sc, k, r))
        if k < 10:          # bootstrap_time = 1 s at 10 Hz; then fitted every second
            assert not fg.any() and not model.ready(sc.name)
            continue
        assert model.ready(sc.name)
        tp += int((fg & (hit >= 0)).sum())
        fp += int((fg & (hit == -1)).sum())
        fn += int((~fg & (hit >= 0)).sum())
        static = model.static(scan_at(sc, k, r))
        assert not (static & fg).any()
        assert np.array_equal(static | fg, np.isfinite(r))
    assert tp > 500 and fp == 0 and fn == 0


def test_learn_from_separate_recording_and_margin() -> None:
    rng = np.random.default_rng(3)
    sc = make_scanner()
    model = ReferenceBackground([sc], ReferenceParams(margin=0.1, range_factor=0.0))
    model.learn(scan_at(sc, k, cast(sc, 5.0, [], rng, sigma=0.0)[0]) for k in range(10))
    assert model.ready(sc.name)
    ranges = np.full(sc.n_beams, 5.0)
    ranges[10], ranges[11], ranges[12], ranges[13] = 4.89, 4.91, np.nan, np.inf
    fg = model.foreground(Scan(sc, 0, ranges))
    assert np.flatnonzero(fg).tolist() == [10]
    # a beam that saw no return while learning: any finite return on it is foreground
    open_beam = ReferenceBackground([sc], ReferenceParams(min_scans=2, min_support=2))
    empty = np.full(sc.n_beams, 5.0)
    empty[7] = np.inf
    open_beam.learn([Scan(sc, 0, empty), Scan(sc, 1, empty)])
    assert open_beam.background(sc.name)[7] == np.inf
    probe = empty.copy()
    probe[7] = 29.0
    assert np.flatnonzero(open_beam.foreground(Scan(sc, 2, probe))).tolist() == [7]


def test_too_few_scans_and_all_invalid() -> None:
    sc = make_scanner()
    model = ReferenceBackground([sc], ReferenceParams(min_scans=10))
    with pytest.raises(InputError, match="too few scans to learn a background: 3 < min_scans"):
        model.learn(scan_at(sc, k, np.full(sc.n_beams, 5.0)) for k in range(3))
    with pytest.raises(InputError, match="no scans given"):
        model.learn([])
    with pytest.raises(InputError, match="returns of the learning window are invalid"):
        model.learn(scan_at(sc, k, np.full(sc.n_beams, np.nan)) for k in range(10))
    stream = ReferenceBackground([sc], ReferenceParams(learn_time=0.5, min_scans=3))
    with pytest.raises(InputError, match=r"topic /scan: scan 5: all .* invalid"):
        for k in range(10):
            stream.foreground(scan_at(sc, k, np.full(sc.n_beams, np.nan)))


def test_unknown_scanner_and_bad_params() -> None:
    model = ReferenceBackground([make_scanner("/a")])
    with pytest.raises(InputError, match="topic /b: scan 0: scanner not known"):
        model.foreground(scan_at(make_scanner("/b"), 0, np.ones(361)))
    with pytest.raises(InputError, match="no background learned yet"):
        model.background("/a")
    with pytest.raises(ConfigError, match=r"support_fraction = 2\.0"):
        ReferenceParams(support_fraction=2.0)
    with pytest.raises(ConfigError, match="needs ReferenceParams"):
        make_background("reference", [], params=object())  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="expected 'reference', 'occupancy', 'none' or 'world'"):
        make_background("magic", [])  # type: ignore[arg-type]


def test_learn_from_a_separate_empty_recording(tmp_path: Path) -> None:
    from crowdscan.background import learn_from_recording, make_background
    from crowdscan.errors import InputError
    from crowdscan.simulation import simulate, write_simulation

    sim = simulate("corridor", duration=1.0, seed=4, people=4)
    write_simulation(sim, tmp_path / "c")
    model = make_background("reference", sim.scanners)
    assert not any(model.ready(s.name) for s in sim.scanners)
    learn_from_recording(model, tmp_path / "c" / "background.mcap", sim.scanners)
    assert all(model.ready(s.name) for s in sim.scanners)
    # learned from the empty scene: every return on a person is foreground from the first scan
    judged = []
    for scan, hit in zip(sim.scans[:40], sim.hit_id[:40], strict=True):
        fg = model.foreground(scan)
        on_person = (hit >= 0) & np.isfinite(scan.ranges)
        assert on_person.any()          # every scan sees someone (2,060 returns in all)
        assert fg[on_person].mean() > 0.95
        assert not fg[hit == -1].any()
        judged.append(fg[on_person])
    assert np.concatenate(judged).size > 2000
    with pytest.raises(InputError, match=r"scanners .* differ"):
        learn_from_recording(model, tmp_path / "c" / "background.mcap", sim.scanners[:1])
    with pytest.raises(InputError, match="occupancy grid"):
        learn_from_recording(make_background("occupancy", sim.scanners),
                             tmp_path / "c" / "background.mcap", sim.scanners)
