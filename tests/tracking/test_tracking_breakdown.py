"""frame_matches and the failure-class breakdown on a case counted by hand."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.errors import ConfigError
from crowdscan.evaluation.breakdown import BreakdownParams, error_breakdown, recent_returns
from crowdscan.evaluation.tracking import Hypotheses, evaluate_tracking, frame_matches
from crowdscan.io.groundtruth import GroundTruthTable

# people: A walks at (0, 0) with 10 returns a frame; B stands at (5, 0), 50 a frame;
# C walks at (0.6, 0), 0, 0, 200, 0 returns; D walks at (10, 0), 5 a frame, and
# leaves after frame 1.  Frames every 0.1 s.
PEOPLE = {1: ((0.0, 0.0), 1.0, (10, 10, 10, 10)), 2: ((5.0, 0.0), 0.0, (50, 50, 50, 50)),
          3: ((0.6, 0.0), 1.0, (0, 0, 200, 0)), 4: ((10.0, 0.0), 1.0, (5, 5))}
TIMES = (0.0, 0.1, 0.2, 0.3)


def _gt() -> GroundTruthTable:
    rows = [(t, pid, xy[0], xy[1], v, hits[k]) for k, t in enumerate(TIMES)
            for pid, (xy, v, hits) in PEOPLE.items() if k < len(hits)]
    a = np.array(rows)
    n = a.shape[0]
    hits = a[:, 5].astype(np.int64)
    return GroundTruthTable(a[:, 0], a[:, 1].astype(np.int64), a[:, 2], a[:, 3], a[:, 4],
                            np.zeros(n), hits, hits[:, None], ("/scan_0",))


# frame 0: every person on their own track (11 A, 12 B, 13 C, 14 D);
# frame 1: 11 and 13 swap A and C (0.6 m apart: two switches at a close pair), B on 12
#          (0.3 m), D on 14, 15 far from everybody (clutter);
# frame 2: D has left but 14 stays (ghost), 12 is 0.8 m from B (B missed; 12 displaced),
#          16 beside A and C, both matched (duplicate);
# frame 3: nothing on A (missed), 12 back on B (no switch: its last track), 11 on C,
#          17 2.5 m from everybody (clutter), 18 0.7 m from B, who is matched (other).
HYP = [
    (0.0, 11, 0.0, 0.0), (0.0, 12, 5.0, 0.0), (0.0, 13, 0.6, 0.0), (0.0, 14, 10.0, 0.0),
    (0.1, 11, 0.6, 0.0), (0.1, 13, 0.0, 0.0), (0.1, 12, 5.0, 0.3), (0.1, 14, 10.0, 0.0),
    (0.1, 15, 20.0, 20.0),
    (0.2, 13, 0.0, 0.0), (0.2, 11, 0.6, 0.0), (0.2, 12, 5.0, 0.8), (0.2, 14, 10.0, 0.0),
    (0.2, 16, 0.3, 0.3),
    (0.3, 11, 0.6, 0.0), (0.3, 12, 5.0, 0.0), (0.3, 17, 2.5, 0.0), (0.3, 18, 5.0, 0.7),
]


def _hyp() -> Hypotheses:
    a = np.array(HYP)
    return Hypotheses(a[:, 0], a[:, 1].astype(np.int64), a[:, 2], a[:, 3])


def test_frame_matches_are_the_metrics_rows() -> None:
    gt, hyp = _gt(), _hyp()
    m = evaluate_tracking(hyp, gt)
    fm = frame_matches(hyp, gt)
    assert (m.misses, m.false_positives, m.id_switches) == (2, 6, 2)
    assert int((fm.gt_track < 0).sum()) == m.misses and fm.fp_frame.size == m.false_positives
    assert int(fm.switch.sum()) == m.id_switches
    # row by row: gt rows are ordered by time, then person
    assert fm.gt_track.tolist() == [11, 12, 13, 14, 13, 12, 11, 14, 13, -1, 11, -1, 12, 11]
    assert np.flatnonzero(fm.switch).tolist() == [4, 6]
    fps = sorted(zip(fm.fp_frame.tolist(), fm.fp_track.tolist(), strict=True))
    assert fps == [(1, 15), (2, 12), (2, 14), (2, 16), (3, 17), (3, 18)]
    at = {t: xy for t, xy in zip(fm.fp_track.tolist(), fm.fp_xy.tolist(), strict=True)}
    assert at[16] == [0.3, 0.3] and at[12] == [5.0, 0.8]


def test_recent_returns_sum_the_last_half_second() -> None:
    r = recent_returns(_gt(), 0.5)
    # rows (time, person): A 10 20 30 40, B 50 100 150 200, C 0 0 200 200, D 5 10
    assert r.tolist() == [10, 50, 0, 5, 20, 100, 0, 10, 30, 150, 200, 40, 200, 200]
    assert recent_returns(_gt(), 0.15).tolist()[8:11] == [20, 100, 200]


def test_breakdown_by_hand() -> None:
    gt, hyp = _gt(), _hyp()
    b = error_breakdown(frame_matches(hyp, gt), gt, np.array([[0.0, -3.0]]),
                        BreakdownParams(time_bins=(0.15,)))
    miss = b["misses"]
    assert miss["total"] == 2
    # B missed at 150 returns, A at 40
    assert {k: (v["rows"], v["misses"]) for k, v in miss["by_returns"].items()} == {
        "<= 0": (2, 0), "1-30": (5, 0), "31-100": (3, 1), "> 100": (4, 1)}
    assert miss["by_returns"]["31-100"]["rate"] == pytest.approx(1 / 3)
    assert {k: (v["rows"], v["misses"]) for k, v in miss["by_motion"].items()} == {
        "walking": (10, 1), "standing": (4, 1)}
    # scanner at (0, -3): A 3 m, C 3.06 m, B 5.83 m, D 10.4 m
    assert {k: (v["rows"], v["misses"]) for k, v in miss["by_distance"].items()} == {
        "< 5 m": (8, 1), "5-10 m": (4, 1), "10-15 m": (2, 0), ">= 15 m": (0, 0)}
    assert miss["by_distance"][">= 15 m"]["rate"] is None
    assert {k: (v["rows"], v["misses"]) for k, v in miss["by_time"].items()} == {
        "< 0.15 s": (8, 0), ">= 0.15 s": (6, 2)}
    # A and B were matched before they were missed; D, never missed, from its first row
    assert {k: (v["rows"], v["misses"]) for k, v in miss["by_acquisition"].items()} == {
        "before first match": (0, 0), "acquired": (14, 2)}
    assert b["false_positives"] == {"total": 6, "ghost": 1, "duplicate": 1, "displaced": 1,
                                    "static": 0, "clutter": 2, "other": 1}
    assert b["id_switches"] == {"total": 2, "close_pair": 2, "elsewhere": 0}
    # a wall along y = 20: track 15 at (20, 20) is on it, 17 at (2.5, 0) is not
    on_wall = error_breakdown(frame_matches(hyp, gt), gt, None, free=lambda xy, margin: np.abs(
        xy[:, 1] - 20.0) > margin)["false_positives"]
    assert (on_wall["static"], on_wall["clutter"]) == (1, 1)
    far = error_breakdown(frame_matches(hyp, gt), gt, None, BreakdownParams(close_pair=0.5))
    assert far["id_switches"] == {"total": 2, "close_pair": 0, "elsewhere": 2}
    assert "by_distance" not in far["misses"]


def test_misses_before_the_first_match() -> None:
    # no track in frame 0: everybody's first row is missed before they are acquired;
    # A's miss in frame 3 comes after
    gt, hyp = _gt(), _hyp()
    late = hyp.time > 0.05
    h = Hypotheses(hyp.time[late], hyp.track_id[late], hyp.x[late], hyp.y[late])
    miss = error_breakdown(frame_matches(h, gt), gt, None)["misses"]
    assert miss["total"] == 6
    assert {k: (v["rows"], v["misses"]) for k, v in miss["by_acquisition"].items()} == {
        "before first match": (4, 4), "acquired": (10, 2)}


def test_breakdown_checks_its_inputs() -> None:
    gt, hyp = _gt(), _hyp()
    fm = frame_matches(hyp, gt)
    with pytest.raises(ValueError, match="matches of 14 rows for a ground truth of 4"):
        error_breakdown(fm, gt.select(np.arange(4)))
    with pytest.raises(ConfigError, match="returns_bins"):
        BreakdownParams(returns_bins=(50, 20))
    with pytest.raises(ConfigError, match="returns_bins"):
        BreakdownParams(returns_bins=(-1, 20))
    with pytest.raises(ConfigError, match="duplicate_radius"):
        BreakdownParams(duplicate_radius=2.0)
