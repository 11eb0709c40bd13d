"""Tests of the accumulated-distribution stance-foot detector (SPEC.md §4.2–§4.4)."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.errors import ConfigError, InputError
from crowdscan.legs import accumulation, cells
from crowdscan.legs.accumulation import AccumulationParams, Accumulator, dense_density
from crowdscan.legs.cells import cell_keys
from crowdscan.types import Points

PERIOD_NS = 33_333_333  # 30 Hz
CELL = 0.02


def pts(xy: np.ndarray) -> Points:
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    n = xy.shape[0]
    return Points(xy, np.zeros(n, np.int64), np.arange(n, dtype=np.int64))


def foot(rng: np.random.Generator, center: np.ndarray, n: int = 3, noise: float = 0.005,
         ) -> np.ndarray:
    """``n`` returns on the near side of a 10 cm foot, with range noise."""
    lateral = np.linspace(-0.03, 0.03, n)
    xy = np.stack((np.zeros(n), lateral), axis=1) + center
    return xy + rng.normal(0.0, noise, xy.shape)


def run(acc: Accumulator, frames: list[np.ndarray]) -> list:  # type: ignore[type-arg]
    return [acc.step(pts(f), (k + 1) * PERIOD_NS) for k, f in enumerate(frames)]


def test_still_foot_gives_exactly_one_new_maximum_at_its_position() -> None:
    rng = np.random.default_rng(1)
    center = np.array([1.234, 5.678])
    acc = Accumulator(AccumulationParams())
    dets = run(acc, [foot(rng, center) for _ in range(40)])
    new = np.concatenate([d.xy[d.new] for d in dets])
    assert new.shape == (1, 2)
    assert np.all(np.abs(new[0] - center) <= CELL)
    first = next(k for k, d in enumerate(dets) if len(d))
    reported = next(k for k, d in enumerate(dets) if d.new.any())
    # reported once it has stayed put for the dwell (0.05 s: the 2nd frame at 30 Hz)
    assert reported - first == 1
    # from then on exactly one maximum per frame, never new again
    assert all(len(d) == 1 and not d.new.any() for d in dets[reported + 1:])
    assert all(len(d) == 1 for d in dets[first:])
    assert all(0 < d.intensity[0] <= 1 for d in dets[first:])


def test_swinging_foot_gives_no_maximum() -> None:
    rng = np.random.default_rng(2)
    acc = Accumulator(AccumulationParams())
    speed = 2.5  # m/s, a swing foot's typical speed
    frames = [foot(rng, np.array([k * speed * PERIOD_NS * 1e-9, 0.0])) for k in range(45)]
    assert sum(len(d) for d in run(acc, frames)) == 0


def test_walking_foot_pattern_gives_one_new_per_stance() -> None:
    """Stance 0.6 s, swing 0.4 s over a 1.4 m stride: one new maximum per landing."""
    rng = np.random.default_rng(3)
    frames = []
    stride = 1.4
    for stance in range(4):
        x0 = stride * stance
        frames += [foot(rng, np.array([x0, 0.0])) for _ in range(18)]
        u = np.arange(1, 13) / 13
        for s in u * u * (3 - 2 * u):  # smooth swing: slow at lift-off and landing
            frames.append(foot(rng, np.array([x0 + stride * s, 0.0])))
    acc = Accumulator()
    new = np.concatenate([d.xy[d.new] for d in run(acc, frames)])
    assert new.shape[0] == 4
    assert np.allclose(np.sort(new[:, 0]), stride * np.arange(4), atol=CELL)
    assert np.allclose(new[:, 1], 0.0, atol=CELL)


def test_two_feet_15cm_apart_are_separated() -> None:
    rng = np.random.default_rng(4)
    a, b = np.array([3.0, 2.0]), np.array([3.0, 2.15])
    acc = Accumulator()
    dets = run(acc, [np.vstack((foot(rng, a), foot(rng, b))) for _ in range(20)])
    last = dets[-1]
    assert len(last) == 2
    got = last.xy[np.argsort(last.xy[:, 1])]
    assert np.all(np.abs(got - np.vstack((a, b))) <= CELL)
    assert sum(int(d.new.sum()) for d in dets) == 2


@pytest.mark.parametrize("step", [(2, 0), (0, 2), (2, 2), (2, -2)])
@pytest.mark.parametrize("peak_radius", [0.12, 0.17])
def test_plateau_gives_one_maximum_at_the_lower_key(step: tuple[int, int],
                                                     peak_radius: float) -> None:
    """Two equal piles of points within ``peak_radius``: one maximum, the lower key's.

    Both cells sum the same two terms (in key order), so their densities tie
    exactly; the tie goes to the lower cell key, whichever side of the query
    the other cell lies (the suppression's ``offset < r`` test, and the second
    search when ``peak_radius`` exceeds the kernel).  The position is the mean-
    shift step from the winner, which is not the midpoint.
    """
    lo = np.array([10, 10]) if step[1] >= 0 else np.array([10, 12])
    cells = np.stack((lo, lo + np.array(step)))
    acc = Accumulator(AccumulationParams(frame_period=0.1, window=0.1, peak_radius=peak_radius))
    det = acc.step(pts(np.repeat((cells + 0.5) * CELL, 3, axis=0)), PERIOD_NS)
    assert len(det) == 1
    # the winner's cell is the first of the two in key order
    first = cells[np.argmin(cell_keys((cells + 0.5) * CELL, CELL))]
    d2 = float(step[0] ** 2 + step[1] ** 2)
    w = np.exp(-0.5 * d2 * (CELL / 0.04) ** 2)
    other = cells[1] if np.array_equal(first, cells[0]) else cells[0]
    want = ((first + w * other) / (1 + w) + 0.5) * CELL
    np.testing.assert_allclose(det.xy[0], want, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("recent", "peak_radius"), [(0, 0.12), (1, 0.12), (3, 0.12), (1, 0.17)])
def test_sparse_density_and_maxima_equal_dense_oracle(recent: int, peak_radius: float) -> None:
    # peak_radius 0.17 m (8 cells) reaches beyond the kernel's 6 cells: the
    # suppression then searches its own pairs instead of the density's
    rng = np.random.default_rng(5)
    params = AccumulationParams(window=0.2, recent=recent, peak_radius=peak_radius)
    acc = Accumulator(params)
    frames = [np.vstack([foot(rng, c, n=4, noise=0.02) for c in
                         ([0.1, 0.1], [0.35, 0.2], [0.5, 0.6])] + [rng.uniform(0, 0.7, (5, 2))])
              for _ in range(10)]
    run(acc, frames)
    assert acc.n_frames == 6
    window_xy = np.vstack(frames[-6:])
    dense, origin = dense_density(window_xy, params, acc.n_frames)
    ii, jj = np.meshgrid(np.arange(dense.shape[0]), np.arange(dense.shape[1]), indexing="ij")
    centres = (np.stack((ii.ravel(), jj.ravel()), axis=1) + origin + 0.5) * params.cell
    sparse = acc.density_at(centres).reshape(dense.shape)
    np.testing.assert_allclose(sparse, dense, rtol=1e-9, atol=1e-12)
    # the counts themselves: occupied cells == nonzero cells of the dense count image
    cells, counts = acc.occupied
    assert counts.sum() == window_xy.shape[0]
    assert np.array_equal(np.unique(cell_keys(window_xy, params.cell)),
                          cell_keys((cells + 0.5) * params.cell, params.cell))
    # maxima == brute force on the dense image: candidates (cells hit in the latest
    # `recent` frames, or all) above the threshold, none higher within peak_radius
    _xy, dens = acc.maxima()
    recent_xy = np.vstack(frames[-recent:]) if recent else window_xy
    cand = np.unique(np.floor(recent_xy / params.cell).astype(np.int64), axis=0)
    v = dense[cand[:, 0] - origin[0], cand[:, 1] - origin[1]]
    ok = v >= params.min_density
    c, v = cand[ok], v[ok]
    d = np.hypot(*(c[:, None, :] - c[None, :, :]).transpose(2, 0, 1))
    near = (d <= params.peak_radius / params.cell) & (d > 0)
    rank = np.arange(v.size)  # np.unique(axis=0) sorts like the keys
    higher = (v[None, :] > v[:, None]) | ((v[None, :] == v[:, None])
                                          & (rank[None, :] < rank[:, None]))
    is_max = ~(near & higher).any(axis=1)
    np.testing.assert_allclose(np.sort(dens), np.sort(v[is_max]), rtol=1e-9)
    assert len(dens) >= 3


def test_empty_frames_and_draining_window() -> None:
    rng = np.random.default_rng(6)
    acc = Accumulator()
    frames = [np.zeros((0, 2))] * 3 + [foot(rng, np.array([0.0, 0.0]))] * 15
    frames += [np.zeros((0, 2))] * 12
    dets = run(acc, frames)
    assert all(len(d) == 0 for d in dets[:3])
    assert any(len(d) for d in dets[3:18])
    assert all(len(d) == 0 for d in dets[-3:])
    assert acc.occupied[1].size == 0


def test_single_point() -> None:
    acc = Accumulator()
    d = acc.step(pts([[2.0, 3.0]]), PERIOD_NS)
    assert len(d) == 0  # period not known yet
    dets = run(Accumulator(), [np.array([[2.0, 3.0]])] * 12)
    assert sum(int(x.new.sum()) for x in dets) == 1
    assert np.allclose(dets[-1].xy, [[2.01, 3.01]])  # the cell's centre


def test_far_points_need_no_floor_and_huge_ones_fail() -> None:
    acc = Accumulator(AccumulationParams(frame_period=1 / 30))
    for k in range(12):
        acc.step(pts([[-5000.0, 7000.0]]), (k + 1) * PERIOD_NS)
    assert acc.maxima()[0].shape == (1, 2)
    with pytest.raises(InputError, match="from the origin"):
        acc.step(pts([[1e9, 0.0]]), 100 * PERIOD_NS)


def test_window_shorter_than_a_frame_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="shorter than one frame"):
        AccumulationParams(window=0.02, frame_period=1 / 30)
    with pytest.raises(ConfigError, match="recent = -1"):
        AccumulationParams(recent=-1)
    acc = Accumulator(AccumulationParams(window=0.05))
    for k, stamp in enumerate((0, 100_000_000, 101_000_000, 200_000_000)):  # 10 Hz, one jitter
        acc.step(pts([[0.0, 0.0]]), stamp)
        assert acc.n_frames == 0, k
    with pytest.raises(ConfigError, match=r"window = 0\.05"):
        acc.step(pts([[0.0, 0.0]]), 300_000_000)
    # the median interval, not the first one
    acc = Accumulator(AccumulationParams(window=0.2))
    for stamp in (0, 1_000_000, 100_000_000, 200_000_000, 300_000_000):
        acc.step(pts([[0.0, 0.0]]), stamp)
    assert acc.n_frames == 2


def test_bad_params_and_stamps() -> None:
    with pytest.raises(ConfigError, match="h = -1"):
        AccumulationParams(h=-1.0)
    with pytest.raises(ConfigError, match=r"cell = 0\.1 must not exceed h"):
        AccumulationParams(cell=0.1)
    acc = Accumulator()
    acc.step(pts([[0.0, 0.0]]), 10)
    with pytest.raises(InputError, match="not after the previous frame"):
        acc.step(pts([[0.0, 0.0]]), 10)


def test_intensity_and_coherency() -> None:
    rng = np.random.default_rng(7)
    acc = Accumulator()
    # a stance foot at 0 and a swing trail from 0 to 0.5 m
    frames = [np.vstack((foot(rng, np.array([0.0, 0.0])),
                         foot(rng, np.array([0.5 * k / 9, 0.0])))) for k in range(10)]
    run(acc, frames)
    inten = acc.intensity_at(np.array([[0.0, 0.0], [0.25, 0.0], [3.0, 3.0]]))
    assert inten[0] == 1.0 or inten[0] > 0.9
    assert acc.params.floor < inten[1] < inten[0]
    assert inten[2] == acc.params.floor
    start = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    end = np.array([[0.5, 0.0], [0.0, 0.5], [1.0, 1.0]])
    coh = acc.coherency(start, end)
    assert coh[0] > 10 * coh[1]  # along the trail vs. across empty floor
    assert coh[2] == pytest.approx(acc.params.floor)
    # vectorised == one segment at a time == explicit geometric mean
    one = [acc.coherency(start[k:k + 1], end[k:k + 1])[0] for k in range(3)]
    np.testing.assert_allclose(coh, one, rtol=1e-12)
    n = int(np.ceil(0.5 / acc.params.cell)) + 1
    line = np.stack((np.linspace(0, 0.5, n), np.zeros(n)), axis=1)
    centres = (np.floor(line / acc.params.cell) + 0.5) * acc.params.cell
    assert coh[0] == pytest.approx(np.exp(np.log(acc.intensity_at(centres)).mean()), rel=1e-9)
    # pixel intensity == intensity at the cell centres, also far from any point
    probe = np.vstack((line, [[3.0, 3.0], [-0.3, 0.01]]))
    np.testing.assert_allclose(acc.pixel_intensity(probe),
                               acc.intensity_at((np.floor(probe / acc.params.cell) + 0.5)
                                                * acc.params.cell), rtol=1e-9)
    assert acc.coherency(np.zeros((0, 2)), np.zeros((0, 2))).shape == (0,)


def test_inputs_not_modified() -> None:
    xy = np.array([[0.0, 0.0], [0.01, 0.0]])
    p = pts(xy)
    acc = Accumulator()
    for k in range(12):
        acc.step(p, (k + 1) * PERIOD_NS)
    q = np.array([[0.0, 0.0]])
    acc.intensity_at(q)
    assert np.array_equal(q, [[0.0, 0.0]]) and np.array_equal(p.xy, xy)


def test_accumulator_band_and_row_searches_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    """The accumulator's own pairs (offset indices) are the same by any search.

    A wall along ``y`` (crowded bands: the row search) next to a few feet;
    every frame's detections and the coherency of a few lines (one ending
    outside the occupied rows) are bit for bit the same when the band search
    is forced, with and without the row table, and when the row search is.
    """
    rng = np.random.default_rng(11)
    wall = np.stack((np.full(300, 1.0), np.linspace(-3.0, 3.0, 300)), axis=1)
    feet = [np.array([0.5, 0.2]), np.array([0.7, -0.4]), np.array([1.08, 1.0])]
    frames = [np.concatenate([wall + rng.normal(0.0, 0.003, wall.shape)]
                             + [foot(rng, c) for c in feet]) for _ in range(12)]
    start, end = np.array([[0.5, 0.2], [0.7, -0.4]]), np.array([[1.08, 1.0], [-0.5, 0.25]])
    got = []
    # band search with and without the row table, row search
    for limit, table in ((10**9, 8), (10**9, -10**9), (0, 8)):
        monkeypatch.setattr(cells, "BAND_LIMIT", limit)
        monkeypatch.setattr(accumulation, "_ROW_TABLE_LIMIT", table)
        acc = Accumulator()
        got.append([(d.xy.tobytes(), d.new.tobytes(), d.intensity.tobytes(),
                     acc.coherency(start, end).tobytes()) for d in run(acc, frames)])
    assert got[0] == got[1] == got[2]
    assert any(len(xy) > 0 for xy, *_ in got[0])


@pytest.mark.parametrize("n", [1, 2, 50, 400])
def test_row_table_equals_the_counts_cumulative_sum(n: int) -> None:
    """The window's row table is the cumulative count of its cells per row.

    ``start[t]`` = number of occupied cells in rows below ``base + t``, for
    every row from the lowest to one past the highest (rows without cells
    included): the plain ``bincount`` + ``cumsum``, element for element.
    """
    rng = np.random.default_rng(12)
    acc = Accumulator(AccumulationParams(frame_period=1 / 30))
    for k in range(3):
        ij = np.stack((rng.integers(-40, 40, n), rng.integers(-5, 5, n)), axis=1)
        acc.step(pts((ij + 0.5) * CELL), (k + 1) * PERIOD_NS)
        assert acc._row_start is not None
        start, base = acc._row_start
        rows = acc._rows
        want = np.zeros(int(rows[-1]) - int(rows[0]) + 2, np.int64)
        np.bincount(rows - int(rows[0])).cumsum(out=want[1:])
        assert base == int(rows[0])
        assert start.dtype == np.int64 and np.array_equal(start, want)


@pytest.mark.parametrize(("period", "recent_time", "frames_kept"),
                         [(1 / 40, 0.1, 4), (1 / 10, 0.1, 1), (1 / 40, 0.0, 1), (1 / 40, 0.01, 1)])
def test_recent_time_keeps_a_maximum_for_that_long_at_every_rate(
        period: float, recent_time: float, frames_kept: int) -> None:
    # a foot hit once (enough points for a maximum), then frames without it: its
    # maximum stays a candidate for max(1, round(recent_time / period)) frames
    params = AccumulationParams(frame_period=period, window=0.2, recent_time=recent_time)
    acc = Accumulator(params)
    ns = round(period * 1e9)
    foot_xy = np.repeat([[1.0, 1.0]], 40, axis=0)
    acc.step(pts(foot_xy), ns)
    seen = [len(acc.step(pts(np.zeros((0, 2))), (k + 2) * ns)) for k in range(6)]
    # the first frame with the foot, then frames_kept − 1 empty ones with its maximum
    assert seen == [1] * (frames_kept - 1) + [0] * (7 - frames_kept)
    with pytest.raises(ConfigError, match="recent_time = -1"):
        AccumulationParams(recent_time=-1)


def test_a_maximum_of_older_frames_is_never_reported_new() -> None:
    # 40 Hz, candidates from the last 0.1 s (4 frames), dwell 0.05 s (2 frames): a
    # foot hit in one frame only leaves a maximum that stays put in the window —
    # ripe for the dwell on the next frame, yet no landing (a swing foot's trail)
    period = 1 / 40
    ns = round(period * 1e9)
    params = AccumulationParams(frame_period=period, window=0.2, recent_time=0.1)
    foot_xy = np.repeat([[1.0, 1.0]], 40, axis=0)
    empty = np.zeros((0, 2))
    acc = Accumulator(params)
    dets = [acc.step(pts(xy), (k + 1) * ns) for k, xy in enumerate([foot_xy] + [empty] * 5)]
    assert [len(d) for d in dets] == [1, 1, 1, 1, 0, 0]
    assert not any(d.new.any() for d in dets)
    # hit again two frames later: the same anchor is ripe and now reported, once
    acc = Accumulator(params)
    frames = [foot_xy, empty, foot_xy, empty, foot_xy]
    news = [int(acc.step(pts(xy), (k + 1) * ns).new.sum()) for k, xy in enumerate(frames)]
    assert news == [0, 0, 1, 0, 0]
