"""Tracking evaluation against hand-computed CLEAR-MOT / IDF1 and [C] failure classes."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.errors import ConfigError, InputError
from crowdscan.evaluation.tracking import EvaluationParams, Hypotheses, evaluate_tracking
from crowdscan.io.groundtruth import GroundTruthTable


def _gt(rows):
    a = np.array(rows, dtype=float)
    n = a.shape[0]
    z = np.zeros(n)
    return GroundTruthTable(a[:, 0], a[:, 1].astype(np.int64), a[:, 2], a[:, 3], z, z,
                            np.zeros(n, np.int64), np.zeros((n, 0), np.int64), ())


def _hyp(rows):
    a = np.array(rows, dtype=float).reshape(-1, 4)
    return Hypotheses(a[:, 0], a[:, 1].astype(np.int64), a[:, 2], a[:, 3])


# two people standing at (0, 0) and (5, 0) for three frames
GT = _gt([[t, pid, x, 0.0] for t in (0.0, 0.1, 0.2) for pid, x in ((1, 0.0), (2, 5.0))])
# frame 0: A on 1 (0.1 m), B on 2 (0.2 m), C false; frame 1: A on 1 (0.3 m), 2 missed;
# frame 2: A on 1 (0.4 m), D on 2 (0.1 m) — an identity switch.  Output stamps are
# 5 ms off the ground-truth times (nearest-frame matching).
HYP = _hyp([
    [0.005, 10, 0.1, 0.0], [0.005, 11, 5.0, 0.2], [0.005, 12, 10.0, 10.0],
    [0.105, 10, 0.3, 0.0],
    [0.205, 10, 0.0, 0.4], [0.205, 13, 5.0, 0.1],
])


def test_clear_mot_by_hand() -> None:
    m = evaluate_tracking(HYP, GT)
    assert m.num_objects == 6 and m.num_frames == 3
    assert (m.false_positives, m.misses, m.id_switches, m.matches) == (1, 1, 1, 5)
    assert m.mota == pytest.approx(1 - 3 / 6)
    assert m.motp == pytest.approx((0.1 + 0.2 + 0.3 + 0.4 + 0.1) / 5)
    # IDF1: 1↔10 (3 frames), 2↔11 or 2↔13 (1): IDTP 4, IDFN 2, IDFP 2
    assert m.idf1 == pytest.approx(8 / 12)
    assert (m.mostly_tracked, m.partially_tracked, m.mostly_lost) == (1, 1, 0)
    # [C]: person 1 never fails; person 2's track ended and a new one took over
    assert m.trajectories == 2 and m.successful == 1
    assert m.success_ratio == pytest.approx(0.5)
    assert m.failures["broken"] == 1
    assert sum(m.failures.values()) == 1


def test_max_dist_turns_matches_into_errors() -> None:
    m = evaluate_tracking(HYP, GT, EvaluationParams(max_dist=0.25))
    # 0.3 and 0.4 m are now a miss + a false positive each
    assert (m.matches, m.misses, m.false_positives) == (3, 3, 3)


def test_frames_without_output_are_all_misses() -> None:
    frame_times = np.array([0.005, 0.105, 0.205, 0.305])
    gt = _gt([[t, 1, 0.0, 0.0] for t in (0.0, 0.1, 0.2, 0.3)])
    hyp = _hyp([[t, 7, 0.0, 0.0] for t in (0.005, 0.105, 0.205)])
    m = evaluate_tracking(hyp, gt, frame_times=frame_times)
    assert (m.matches, m.misses) == (3, 1)
    # without frame times, the last GT time is 95 ms from the last output: too far
    m2 = evaluate_tracking(hyp, gt)
    assert (m2.matches, m2.misses) == (3, 1)


def test_swap_and_attraction_classes() -> None:
    times = np.round(np.arange(0, 4.0, 0.1), 3)
    gt_rows, hyp_rows = [], []
    for t in times:
        gt_rows += [[t, 1, 0.0, 0.0], [t, 2, 3.0, 0.0], [t, 3, 8.0, 0.0]]
        # person 1 and 2 swap ids at t = 2; person 3's track wanders off for 1 s and returns
        a, b = (10, 11) if t < 2.0 else (11, 10)
        hyp_rows += [[t, a, 0.0, 0.0], [t, b, 3.0, 0.0]]
        hyp_rows += [[t, 12, 8.0 if not 1.0 <= t < 2.0 else 9.5, 0.0]]
    m = evaluate_tracking(_hyp(hyp_rows), _gt(gt_rows))
    assert m.failures["swapped"] == 2
    assert m.failures["attracted"] == 1
    assert m.successful == 0 and m.id_switches == 2


def test_bad_inputs() -> None:
    with pytest.raises(InputError, match="x is nan"):
        Hypotheses(np.array([0.0]), np.array([1]), np.array([np.nan]), np.array([0.0]))
    with pytest.raises(ConfigError, match="max_dist"):
        EvaluationParams(max_dist=0.0)
    with pytest.raises(InputError, match="no rows"):
        evaluate_tracking(HYP, _gt(np.zeros((0, 4))))


def test_no_hypotheses_at_all() -> None:
    m = evaluate_tracking(_hyp(np.zeros((0, 4))), GT)
    assert m.misses == 6 and m.mota == pytest.approx(0.0)
    assert m.failures["missed"] == 2 and m.success_ratio == 0.0


def test_too_fast_disturbed_broken_and_false_track_classes() -> None:
    """[C] Table 2's remaining classes, one person each, by hand.

    Person 1 runs at 2.5 m/s; their track ends at 2 s and a new one takes over at
    2.6 s: *too fast*.  Person 3 walks the same at 1 m/s: *broken*.  Person 2 stands;
    at 2 s their track wanders off (and lives on, a false positive) and a new track
    takes over at 2.5 s: *disturbed*.  Track 40 sits where nobody is for 4 s: a
    *false track* (not a person's failure).
    """
    times = np.round(np.arange(0.0, 4.0, 0.1), 3)
    gt_rows, hyp_rows = [], []
    for t in times:
        people = [(1, 2.5 * t, -10.0, 2.5), (2, 0.0, 10.0, 0.0), (3, 1.0 * t, -20.0, 1.0)]
        gt_rows += [[t, pid, x, y, vx] for pid, x, y, vx in people]
        for pid, x, y, _ in (people[0], people[2]):
            if t < 2.0:
                hyp_rows.append([t, 10 * pid, x, y])
            elif t >= 2.6:
                hyp_rows.append([t, 10 * pid + 1, x, y])
        hyp_rows.append([t, 20, 0.0, 10.0 if t < 2.0 else 14.0])
        if t >= 2.5:
            hyp_rows.append([t, 21, 0.0, 10.0])
        hyp_rows.append([t, 40, 30.0, 30.0])
    a = np.array(gt_rows, dtype=float)
    n = a.shape[0]
    z = np.zeros(n)
    gt = GroundTruthTable(a[:, 0], a[:, 1].astype(np.int64), a[:, 2], a[:, 3], a[:, 4], z,
                          np.zeros(n, np.int64), np.zeros((n, 0), np.int64), ())
    m = evaluate_tracking(_hyp(hyp_rows), gt)
    assert m.failures == {"missed": 0, "broken": 1, "too fast": 1, "false track": 1,
                          "disturbed": 1, "attracted": 0, "swapped": 0}
    assert m.trajectories == 3 and m.successful == 0
    # the speed threshold is what tells "too fast" from "broken"
    slow = evaluate_tracking(_hyp(hyp_rows), gt, EvaluationParams(fast_speed=3.0))
    assert (slow.failures["too fast"], slow.failures["broken"]) == (0, 2)
