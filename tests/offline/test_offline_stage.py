"""The offline stage on tracklets of known people: breaks stitched, swaps undone, bad input."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from offline_synth import PERIOD, Q, Tracklet, rows_of, walk

from crowdscan.tracking.offline import OfflineParams, run_offline
from crowdscan.types import NS_PER_S

PARAMS = OfflineParams()


def _err(table, path: np.ndarray, frames: np.ndarray) -> np.ndarray:
    return np.hypot(table.x - path[frames, 0], table.y - path[frames, 1])


def _frames(table, stamps: np.ndarray) -> np.ndarray:
    return np.searchsorted(stamps, table.stamp_ns)


def test_a_broken_trajectory_becomes_one_person_with_its_gap_filled() -> None:
    # one walker, the causal track lost for 0.4 s (frames 120–131) and a new id after:
    # one identity, every frame present, the 12 missing ones flagged and near the path
    rng = np.random.default_rng(1)
    path = walk((0.0, 0.0), (1.0, 0.2), 300)
    f1, f2 = np.arange(0, 120), np.arange(132, 300)
    rows = rows_of([Tracklet(1, f1, path[f1]), Tracklet(2, f2, path[f2])], 300, rng)
    out = run_offline(rows, PARAMS, Q)
    t = out.tracks
    frames = _frames(t, rows.stamp_ns)
    assert np.unique(t.track_id).tolist() == [1]
    assert frames.tolist() == list(range(300))
    assert t.interpolated is not None
    assert np.flatnonzero(t.interpolated).tolist() == list(range(120, 132))
    err = _err(t, path, frames)
    assert err[t.interpolated].max() < 0.15
    assert (out.stats.links, out.stats.people, out.stats.interpolated) == (1, 1, 12)
    assert out.frame_count.tolist() == [1] * 300


def test_a_gap_longer_than_max_fill_is_linked_not_filled() -> None:
    # 1 s lost: still one identity, its frames without rows (max_fill 0.5 s) — or
    # filled with max_fill 1.5 s
    rng = np.random.default_rng(1)
    path = walk((0.0, 0.0), (1.0, 0.2), 300)
    f1, f2 = np.arange(0, 120), np.arange(150, 300)
    rows = rows_of([Tracklet(1, f1, path[f1]), Tracklet(2, f2, path[f2])], 300, rng)
    out = run_offline(rows, PARAMS, Q)
    assert np.unique(out.tracks.track_id).tolist() == [1] and len(out.tracks) == 270
    assert out.stats.interpolated == 0
    filled = run_offline(rows, OfflineParams(max_fill=1.5), Q)
    assert len(filled.tracks) == 300 and filled.stats.interpolated == 30
    assert filled.tracks.interpolated is not None
    err = _err(filled.tracks, path, _frames(filled.tracks, rows.stamp_ns))
    assert err[filled.tracks.interpolated].max() < 0.2


def test_a_gap_longer_than_the_horizon_is_not_linked() -> None:
    # 3.5 s without the person, max_gap 3 s: two identities, the gap not filled — only
    # the second one's lead-in, its 0.4 s (12 frames) before its first row, on the path
    rng = np.random.default_rng(2)
    path = walk((0.0, 0.0), (1.0, 0.0), 300)
    f1, f2 = np.arange(0, 100), np.arange(205, 300)
    rows = rows_of([Tracklet(1, f1, path[f1]), Tracklet(2, f2, path[f2])], 300, rng)
    out = run_offline(rows, PARAMS, Q)
    t = out.tracks
    assert np.unique(t.track_id).tolist() == [1, 2]
    assert out.stats.links == 0
    frames = _frames(t, rows.stamp_ns)
    assert t.interpolated is not None
    assert frames[t.interpolated].tolist() == list(range(193, 205))
    assert (t.track_id[t.interpolated] == 2).all()
    assert _err(t, path, frames)[t.interpolated].max() < 0.15
    bare = run_offline(rows, replace(PARAMS, lead_in=0.0), Q)
    assert bare.tracks.interpolated is not None and not bare.tracks.interpolated.any()


def test_lead_in_only_before_a_long_first_tracklet_and_within_the_recording() -> None:
    # a person confirmed at frame 60 gets 0.4 s (12 frames) before it; one confirmed at
    # frame 5 only the 5 frames the recording has; a tracklet shorter than lead_life none
    rng = np.random.default_rng(5)
    a = walk((0.0, 0.0), (1.2, 0.0), 300)
    b = walk((0.0, 3.0), (0.0, -1.0), 300)
    c = walk((5.0, 5.0), (0.5, 0.5), 300)
    fa, fb, fc = np.arange(60, 300), np.arange(5, 300), np.arange(100, 160)
    rows = rows_of([Tracklet(1, fa, a[fa]), Tracklet(2, fb, b[fb]), Tracklet(3, fc, c[fc])],
                   300, rng)
    t = run_offline(rows, PARAMS, Q).tracks
    frames = _frames(t, rows.stamp_ns)
    assert t.interpolated is not None
    lead = {i: frames[t.interpolated & (t.track_id == i)].tolist() for i in (1, 2, 3)}
    assert lead == {1: list(range(48, 60)), 2: list(range(5)), 3: []}
    on = t.track_id == 1
    assert np.hypot(t.x[on] - a[frames[on], 0], t.y[on] - a[frames[on], 1])[
        t.interpolated[on]].max() < 0.15


def test_one_track_keeps_its_identity_and_is_smoothed() -> None:
    rng = np.random.default_rng(3)
    path = walk((2.0, 1.0), (-0.8, 0.9), 240)
    f = np.arange(240)
    rows = rows_of([Tracklet(7, f, path)], 240, rng)
    out = run_offline(rows, PARAMS, Q)
    t = out.tracks
    assert np.unique(t.track_id).tolist() == [7] and len(t) == 240
    assert t.interpolated is not None and not t.interpolated.any()
    smoothed = np.sqrt(np.mean(_err(t, path, f) ** 2))
    causal = np.sqrt(np.mean(np.hypot(*(rows.mean[:, :2] - path).T) ** 2))
    assert smoothed < 0.8 * causal
    # the last frame's smoothed estimate is the filtered one
    np.testing.assert_array_equal([t.x[-1], t.y[-1], t.vx[-1], t.vy[-1]], rows.mean[-1])
    np.testing.assert_array_equal(t.existence, rows.existence)


def test_an_empty_recording_gives_no_rows() -> None:
    # frames but no track (a results folder without tracks): an empty table with the
    # interpolated column, a zero count for every frame
    rows = rows_of([], 50, np.random.default_rng(0))
    out = run_offline(rows, PARAMS, Q)
    assert len(out.tracks) == 0
    assert out.tracks.interpolated is not None and out.tracks.interpolated.size == 0
    assert out.frame_count.tolist() == [0] * 50
    assert (out.stats.tracklets, out.stats.people, out.stats.interpolated) == (0, 0, 0)
    nothing = rows_of([], 0, np.random.default_rng(0))
    assert len(run_offline(nothing, PARAMS, Q).tracks) == 0


def test_identical_stamps() -> None:
    # frames in pairs with one stamp (a scanner's two scans in one frame's window):
    # smoothed over dt = 0 without error; a tracklet that ends at the stamp another
    # starts at overlaps it in time, so the two are never one person
    n = 200
    stamps = ((np.arange(n) + 1) // 2) * round(2 * PERIOD * NS_PER_S) + NS_PER_S
    rng = np.random.default_rng(4)
    path = walk((0.0, 0.0), (0.5, 0.5), n)
    f = np.arange(n)
    one = run_offline(rows_of([Tracklet(1, f, path)], n, rng, stamps), PARAMS, Q)
    assert len(one.tracks) == n and np.isfinite(one.tracks.x).all()
    assert np.hypot(one.tracks.x - path[:, 0], one.tracks.y - path[:, 1]).max() < 0.3
    assert stamps[99] == stamps[100]
    f1, f2 = np.arange(0, 100), np.arange(100, n)
    two = run_offline(rows_of([Tracklet(1, f1, path[f1]), Tracklet(2, f2, path[f2])], n, rng,
                              stamps), PARAMS, Q)
    assert np.unique(two.tracks.track_id).tolist() == [1, 2]
    # a stamp further back than the tracker's backward tolerance is a restart:
    # tracklets on either side are never linked either
    back = stamps.copy()
    back[150:] -= 10 * NS_PER_S
    f1, f2 = np.arange(0, 140), np.arange(150, n)
    restart = run_offline(rows_of([Tracklet(1, f1, path[f1]), Tracklet(2, f2, path[f2])], n,
                                  rng, back), PARAMS, Q)
    assert np.unique(restart.tracks.track_id).tolist() == [1, 2]


def _crossing(swap: bool, rng: np.random.Generator) -> tuple:
    """Two walkers crossing at the origin at frame 150; the causal tracks swap there or not."""
    n = 300
    a = walk((-5.0, 0.0), (1.0, 0.0), n)
    b = walk((0.0, -5.0), (0.0, 1.0), n)
    f = np.arange(n)
    after = f >= 150
    one = np.where((after & swap)[:, None], b, a)
    two = np.where((after & swap)[:, None], a, b)
    rows = rows_of([Tracklet(1, f, one), Tracklet(2, f, two)], n, rng)
    return rows, a, b


@pytest.mark.parametrize("seed", [5, 6, 7])
def test_a_swap_at_a_crossing_is_undone(seed: int) -> None:
    rows, a, b = _crossing(True, np.random.default_rng(seed))
    out = run_offline(rows, PARAMS, Q)
    t = out.tracks
    frames = _frames(t, rows.stamp_ns)
    assert out.stats.cuts >= 2 and out.stats.crossed == 2
    # away from the crossing (the walkers more than 1 m apart) every row nearest to
    # walker a carries one id, every row nearest to walker b the other
    apart = np.hypot(*(a[frames] - b[frames]).T) > 1.0
    to_a = _err(t, a, frames) < _err(t, b, frames)
    ids_a = np.unique(t.track_id[apart & to_a])
    ids_b = np.unique(t.track_id[apart & ~to_a])
    assert ids_a.size == ids_b.size == 1 and ids_a[0] != ids_b[0]


@pytest.mark.parametrize("seed", [5, 6, 7])
def test_a_crossing_without_a_swap_is_left_alone(seed: int) -> None:
    rows, _, _ = _crossing(False, np.random.default_rng(seed))
    out = run_offline(rows, PARAMS, Q)
    assert out.stats.cuts >= 2 and out.stats.crossed == 0
    assert np.unique(out.tracks.track_id).tolist() == [1, 2]


@pytest.mark.parametrize("seed", [9, 13, 21])
def test_a_duplicate_beside_a_pair_takes_over_no_identity(seed: int) -> None:
    """Two people walk side by side 0.6 m apart, each with their own causal track; a
    second track on one of them for 1 s ends beside the pair.  The causal tracks go on
    through the handover cuts plausibly, so the stage keeps both identities (a relink
    there needs the motion after the cut to reject the causal continuation)."""
    rng = np.random.default_rng(seed)
    n = 300
    a = walk((0.0, 0.0), (1.0, 0.0), n) + 0.003 * rng.normal(0, 1, (n, 2)).cumsum(0)
    b = walk((0.0, 0.6), (1.0, 0.0), n) + 0.003 * rng.normal(0, 1, (n, 2)).cumsum(0)
    f = np.arange(n)
    d = np.arange(120, 150)
    rows = rows_of([Tracklet(1, f, a), Tracklet(2, f, b),
                    Tracklet(3, d, b[d] + rng.normal(0, 0.1, (d.size, 2)))], n, rng)
    out = run_offline(rows, PARAMS, Q)
    t = out.tracks
    frames = _frames(t, rows.stamp_ns)
    to_a = _err(t, a, frames) < _err(t, b, frames)
    away = (frames < 100) | (frames > 170)
    assert np.unique(t.track_id[away & to_a]).tolist() == [1]
    assert np.unique(t.track_id[away & ~to_a]).tolist() == [2]
