"""How the reference background starts and adapts: the first pass, the stream, absorbing.

Synthetic scans of a round room (``bgsynth``) with hand-placed people and
boxes, so that every expected outcome is exact.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from bgsynth import cast, make_scanner, scan_at
from test_background_recede import NO_CANDIDATE, Oracle

from crowdscan.background import (
    OccupancyBackground,
    ReferenceBackground,
    ReferenceParams,
    learn_whole,
)
from crowdscan.background.sample import EvenSample
from crowdscan.types import FloatArray, Scan, Scanner

RATE = 10.0
BOX = (2.0, 0.0, 0.3)          # a disc 2 m ahead of the scanner (beam 180 of 361)
STANDER = (0.5, 2.5, 0.15)     # someone standing 2.5 m to the left (beam ≈ 337)


def _walker(t: float) -> tuple[float, float, float]:
    """Someone walking a circle to the right, clear of BOX and STANDER."""
    return (2.5 + 0.8 * np.cos(0.5 * t), -2.5 + 0.8 * np.sin(0.5 * t), 0.1)


def _scans(sc: Scanner, seconds: float, people: list, room: float = 5.0,
           seed: int = 1) -> list[Scan]:
    """Scans at RATE; ``people(t)`` → the discs at time t."""
    rng = np.random.default_rng(seed)
    return [scan_at(sc, k, cast(sc, room, people(k / RATE), rng)[0])
            for k in range(round(seconds * RATE))]


def _beams(sc: Scanner, disc: tuple[float, float, float]) -> np.ndarray:
    """The beams that hit ``disc`` in an otherwise empty room (some)."""
    beams = np.flatnonzero(cast(sc, 5.0, [disc], np.random.default_rng(0))[1] == 0)
    assert beams.size >= 5
    return beams


def test_even_sample_is_evenly_spread_and_bounded() -> None:
    for capacity in (2, 5, 8):
        for n in (1, 7, 8, 9, 100, 257):
            sample = EvenSample(capacity)
            for k in range(n):
                sample.push(np.array([float(k)]), k)
            rows, stamps = sample.rows()
            assert len(sample) <= capacity and stamps[0] == 0
            assert np.all(np.diff(stamps) == sample.stride)
            assert rows[:, 0].tolist() == stamps.tolist()
            assert (n - 1) // sample.stride == stamps[-1] // sample.stride   # reaches the end
            if n > capacity:
                assert len(sample) >= capacity / 2


def test_first_pass_a_person_standing_a_third_of_the_time_is_not_background() -> None:
    sc = make_scanner(rate=RATE)
    # standing 20 s of 60 (from t = 20), in front of the wall and on a beam into open space
    scans = _scans(sc, 60.0, lambda t: [STANDER] if 20 <= t < 40 else [])
    open_room = _scans(sc, 60.0, lambda t: [STANDER] if 20 <= t < 40 else [], room=50.0)
    for stream in (scans, open_room):
        model = ReferenceBackground([sc])
        model.learn_whole(stream)
        bg = model.background(sc.name)
        on = _beams(sc, STANDER)
        np.testing.assert_allclose(bg[on], 5.0 if stream is scans else np.inf, atol=0.05)
        # so they are foreground from the first moment they stand there
        stand = [s for s in stream if 20.0 <= s.time < 40.0]
        assert all(model.foreground(s)[on].all() for s in stand[:5])


def test_first_pass_keeps_a_wall_seen_five_percent_of_the_time() -> None:
    # a crowd (a moving disc at ever other ranges) hides the wall 95 % of the time
    sc = make_scanner(rate=RATE, n_beams=41)
    rng = np.random.default_rng(4)
    rows = []
    for k in range(600):
        r, _ = cast(sc, 6.0, [], rng)
        hidden = rng.random(41) >= 0.05
        r[hidden] = rng.uniform(0.5, 5.5, int(hidden.sum()))
        rows.append(scan_at(sc, k, r))
    model = ReferenceBackground([sc])
    model.learn_whole(rows)
    assert np.all(np.abs(model.background(sc.name) - 6.0) < 0.05)


def test_first_pass_someone_standing_throughout_is_background_unless_learned_empty() -> None:
    sc = make_scanner(rate=RATE)
    scans = _scans(sc, 30.0, lambda t: [STANDER, _walker(t)])
    on = _beams(sc, STANDER)
    whole = ReferenceBackground([sc])
    whole.learn_whole(scans)
    assert not any(whole.foreground(s)[on].any() for s in scans)      # furniture, for all we know
    empty = ReferenceBackground([sc])
    empty.learn(_scans(sc, 1.0, lambda t: []))
    assert all(empty.foreground(s)[on].all() for s in scans)


def test_first_pass_memory_is_bounded_and_period_is_the_scanners() -> None:
    sc = make_scanner(rate=RATE)
    unstamped = dataclasses.replace(sc, scan_time=0.0)
    scans = [Scan(unstamped, s.stamp_ns, s.ranges, s.index)
             for s in _scans(sc, 100.0, lambda t: [_walker(t)])]
    model = ReferenceBackground([unstamped], ReferenceParams(whole_scans=64))
    model.learn_whole(iter(scans))
    assert model.period(sc.name) == pytest.approx(0.1)    # not the sample's 1.6 s
    assert np.all(np.abs(model.background(sc.name) - 5.0) < 0.05)


def test_stream_reports_foreground_after_one_second() -> None:
    sc = make_scanner(rate=RATE)
    model = ReferenceBackground([sc])
    fg = [model.foreground(s) for s in _scans(sc, 3.0, lambda t: [STANDER if t > 1.5 else
                                                                   _walker(t)])]
    first = next(k for k, f in enumerate(fg) if f.any())
    assert first == 10                                           # bootstrap_time = 1 s
    on = _beams(sc, STANDER)
    assert all(f[on].all() for f in fg[16:])


def test_stream_absorbs_a_box_that_appears_after_absorb_time() -> None:
    # a box appears at t = 20 s of 60 and stays; someone stands still 10 s from t = 5
    sc = make_scanner(rate=RATE)
    params = ReferenceParams(absorb_time=30.0)
    model = ReferenceBackground([sc], params)
    scans = _scans(sc, 60.0, lambda t: ([BOX] if t >= 20 else [])
                   + ([STANDER] if 5 <= t < 15 else []) + [_walker(t)])
    box, stander = _beams(sc, BOX), _beams(sc, STANDER)
    for s in scans:
        f = model.foreground(s)
        if 5.5 <= s.time < 15:
            assert f[stander].all(), s.time           # standing less than absorb_time
        if 20 <= s.time < 49.9:
            assert f[box].all(), s.time               # the box: foreground for 30 s of hits ...
        if s.time >= 50.0:
            assert not f[box].any(), s.time           # ... then background
    bg = model.background(sc.name)[box]
    assert np.all((bg > 1.65) & (bg < 2.05)), bg


def test_absorbed_person_recedes_when_they_leave_and_empty_scene_never_absorbs() -> None:
    sc = make_scanner(rate=RATE)
    scans = _scans(sc, 30.0, lambda t: [STANDER] if 2 <= t < 20 else [])
    stander = _beams(sc, STANDER)
    model = ReferenceBackground([sc], ReferenceParams(absorb_time=10.0))
    fg = {round(s.time, 1): model.foreground(s)[stander] for s in scans}
    # the 100th scan (10 s) of standing is the last foreground one; refits keep the count
    assert fg[11.8].all() and not fg[11.9].any()
    assert np.all(np.abs(model.background(sc.name)[stander] - 5.0) < 0.05)   # receded after
    empty = ReferenceBackground([sc], ReferenceParams(absorb_time=10.0))
    empty.learn(_scans(sc, 1.0, lambda t: []))
    assert all(empty.foreground(s)[stander].all() for s in scans if 2.1 <= s.time < 20)


class AbsorbOracle(Oracle):
    """:class:`Oracle` (recede) plus the absorb rule, beam by beam in plain Python."""

    def __init__(self, bg: FloatArray, params: ReferenceParams, range_max: float,
                 n: int, n_inf: int, n_absorb: int) -> None:
        super().__init__(bg, params, range_max, n, n_inf)
        self.n_absorb = n_absorb
        self.near = [NO_CANDIDATE] * len(self.bg)
        self.near_count = [0] * len(self.bg)

    def step(self, r: FloatArray) -> list[bool]:
        before = list(self.bg)
        fg = super().step(r)
        m = self.p.margin
        for b, x in enumerate(r.tolist()):
            if self.bg[b] != before[b]:                  # receded: counting restarts
                self.near[b], self.near_count[b] = NO_CANDIDATE, 0
                continue
            if not x > self.near[b] + m:                 # NaN, at or nearer than it
                if fg[b] and abs(x - self.near[b]) <= m / 2:
                    self.near_count[b] += 1
                    self.near[b] += (x - self.near[b]) / self.near_count[b]
            elif fg[b]:
                self.near[b], self.near_count[b] = x, 1
            else:
                self.near[b], self.near_count[b] = NO_CANDIDATE, 0
            if self.near_count[b] >= self.n_absorb:
                self.bg[b] = self.near[b]
                self.near[b], self.near_count[b] = NO_CANDIDATE, 0
                self.count[b], self.cand[b] = 0, NO_CANDIDATE
                fg[b] = False
        return fg


@pytest.mark.parametrize("frame_pass", [False, True])
def test_absorb_matches_per_beam_oracle(frame_pass: bool) -> None:
    rng = np.random.default_rng(5)
    sc = make_scanner(n_beams=40, range_max=10.0)                 # 10 Hz
    params = ReferenceParams(recede_time=0.3, recede_inf_time=0.6, absorb_time=0.8)
    model = ReferenceBackground([sc], params)
    wall = np.where(np.arange(40) < 10, 9.5, 5.0)
    model.learn_whole(scan_at(sc, k, wall + rng.normal(0, 0.005, 40)) for k in range(20))
    oracle = AbsorbOracle(model.background(sc.name), params, 10.0, 3, 6, 8)
    absorbed = 0
    for k in range(500):
        r = wall + rng.normal(0.0, 0.005, 40)
        r[15:25] = np.where(rng.random(10) < 0.7, 3.0 + 0.005 * rng.random(10), r[15:25])
        r[25:30] = np.where(rng.random(5) < 0.5, 2.0 + rng.random(5), r[25:30])
        r[:10] = np.where(rng.random(10) < 0.3, np.inf, r[:10])
        r[rng.random(40) < 0.05] = np.nan
        r[rng.random(40) < 0.05] = 1.0
        scan = scan_at(sc, 20 + k, r)
        before = model.background(sc.name)
        if frame_pass:
            whole = model.foreground_frame([scan])
            assert whole is not None
            got = whole[1].tolist()
        else:
            got = model.foreground(scan).tolist()
        absorbed += int(np.count_nonzero(model.background(sc.name) < before))
        assert got == oracle.step(r), k
        np.testing.assert_array_equal(model.background(sc.name), oracle.bg)
    assert absorbed >= 10


def test_occupancy_grid_primed_by_the_first_pass() -> None:
    sc = make_scanner(rate=RATE)
    scans = _scans(sc, 20.0, lambda t: [STANDER] if t < 12 else [_walker(t)])
    grid = OccupancyBackground([sc])
    learn_whole(grid, scans)
    assert grid.ready(sc.name)
    on = _beams(sc, STANDER)
    fg = [grid.foreground(s) for s in scans]
    walls = [s.ranges > 4.8 for s in scans]
    assert not any((f & w).any() for f, w in zip(fg, walls, strict=True))   # walls static at once
    # the person standing from the first scan is dynamic until time_to_static = 10 s of hits
    assert all(f[on].all() for f in fg[:95]) and not fg[105][on].any()
