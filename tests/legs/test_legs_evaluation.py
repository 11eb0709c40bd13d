"""Exact checks of [C] §5's detection measures on hand-made ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.evaluation.detection import DetectionEvalParams, central_mask, evaluate_detection
from crowdscan.io.detections import DetectionTable
from crowdscan.io.groundtruth import GroundTruthTable
from crowdscan.types import Detections

DT = 0.1


def gt_table(n_frames: int = 120) -> GroundTruthTable:
    """Person 0 from frame 0, seen by 2 scanners at the centre; person 1 appears at
    frame 60, seen by one scanner, far out."""
    rows = []
    for k in range(n_frames):
        rows.append((k * DT, 0, 0.0, 0.0, 2, (1, 1)))
        if k >= 60:
            rows.append((k * DT, 1, 10.0, 0.0, 1, (1, 0)))
    t, pid, x, y, hits, hps = (np.array(c) for c in zip(*rows, strict=True))
    left = np.stack((x, y + 0.1), axis=1)
    right = np.stack((x, y - 0.1), axis=1)
    return GroundTruthTable(t, pid, x, y, np.zeros_like(x), np.zeros_like(x), hits,
                            np.array(hps), ("/a", "/b"), left, right)


def det_frames(n_frames: int = 120) -> list[Detections]:
    out = []
    for k in range(n_frames):
        xy = []
        if k % 100 != 0:                 # person 0 missed on frames 0 and 100
            xy.append([0.0, 0.12])       # 2 cm from the left foot
        if k >= 63:                      # person 1 found 3 frames after appearing
            xy.append([10.05, -0.1])
        if k == 50:  # a noisy detection, one on the right foot, a split of the left one
            xy += [[5.0, 5.0], [0.0, -0.12], [0.05, 0.1]]
        if k == 70:
            xy += [[0.0, -0.12]]         # both feet: still clean
        new = np.zeros(len(xy), bool)
        if xy:
            new[-1] = True
        if k == 50:
            new[1] = True                # the noisy one is a new measurement
        out.append(Detections.build(round(k * DT * 1e9), np.array(xy).reshape(-1, 2), 0.05,
                                    new=new))
    return out


def test_ratios_first_appearance_and_noise_exactly() -> None:
    gt = gt_table()
    dets = DetectionTable.from_detections(det_frames())
    scanners = np.array([[-20.0, -20.0], [20.0, -20.0], [0.0, 20.0]])
    r = evaluate_detection(dets, gt, DetectionEvalParams(start=0.0), scanners_xy=scanners)
    assert r.sampled_frames == 3                           # frames 0, 50, 100
    s1, s2 = r.situation["I"], r.situation["II"]
    # frame 0: 0 of 1; frame 50: 1 of 1; frame 100: 1 of 2 (person 0 missed)
    assert (s1["true"], s1["detected"]) == (4, 2)
    assert s1["ratio_mean"] == pytest.approx((0 + 1 + 0.5) / 3)
    assert (s1["ratio_min"], s1["ratio_max"]) == (0.0, 1.0)
    # situation II: person 1 has one scanner only → only person 0 counts
    assert (s2["true"], s2["detected"]) == (3, 1)
    # frame 50: a split on person 0's left foot → detected but not clean;
    # frame 100: person 1 clean
    assert s1["clean_detected"] == 1
    fa = r.first_appearance
    assert fa["persons"] == 1                               # person 0 was there at the start
    assert fa["detected_within"] == {"5": 1, "10": 1}
    assert r.noisy["sampled_frames"] == 1                   # the (5, 5) detection
    assert r.noisy["new_all_frames"] == 1 and r.noisy["new_total"] == 120
    assert r.noisy["sampled_unmatched_one_to_one"] == 2     # the noise and the split
    late = evaluate_detection(dets, gt, DetectionEvalParams(start=0.0, late_frames=(2, 3)))
    assert late.first_appearance["detected_within"] == {"2": 0, "3": 1}


def test_auto_start_and_radius() -> None:
    gt = gt_table()
    dets = DetectionTable.from_detections(det_frames())
    r = evaluate_detection(dets, gt)                        # first detection at 0.1 s → 1.1 s
    assert r.params["start_time"] == pytest.approx(1.1)
    assert r.sampled_frames == 3                            # frames 11, 61, 111
    tight = evaluate_detection(dets, gt, DetectionEvalParams(radius=0.01, start=0.0))
    assert tight.situation["I"]["detected"] == 0


def test_central_mask() -> None:
    sq = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    pts = np.array([[5.0, 5.0], [1.0, 5.0], [2.5, 5.0], [-1.0, 5.0]])
    assert central_mask(pts, sq, 2.0).tolist() == [True, False, True, False]
    assert central_mask(pts, None, 2.0).all()
    assert central_mask(pts, sq[:2], 2.0).all()


def test_without_feet_the_centres_are_matched() -> None:
    g = gt_table()
    bodies = GroundTruthTable(g.time, g.person_id, g.x, g.y, g.vx, g.vy, g.hits,
                              g.hits_per_scanner, g.scanner_names)
    dets = DetectionTable.from_detections(det_frames())
    r = evaluate_detection(dets, bodies, DetectionEvalParams(start=0.0))
    # (0, 0.12) is 0.12 m from person 0's centre, (10.05, -0.1) 0.11 m from person 1's
    assert r.situation["I"]["detected"] == 2
    r = evaluate_detection(dets, bodies, DetectionEvalParams(start=0.0, radius=0.1))
    assert r.situation["I"]["detected"] == 0
