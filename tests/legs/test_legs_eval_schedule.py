"""evaluate-detection when ground truth and detections tick on different schedules."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.evaluation.detection import DetectionEvalParams, evaluate_detection
from crowdscan.io.detections import DetectionTable
from crowdscan.io.groundtruth import GroundTruthTable

PEOPLE = np.array([[1.0, 2.0], [4.0, -1.0], [-3.0, 0.5]])
FOOT = np.array([0.1, 0.0])


def ground_truth(rate: float, seconds: float = 20.0) -> GroundTruthTable:
    times = np.arange(0.0, seconds, 1.0 / rate)
    t = np.repeat(times, len(PEOPLE))
    xy = np.tile(PEOPLE, (len(times), 1))
    n = len(t)
    return GroundTruthTable(t, np.tile(np.arange(len(PEOPLE)), len(times)), xy[:, 0], xy[:, 1],
                            np.zeros(n), np.zeros(n), np.full(n, 10), np.full((n, 2), 5),
                            ("/a", "/b"), left=xy - FOOT, right=xy + FOOT)


def detections(rate: float, seconds: float = 20.0, offset: float = 0.0,
               who: slice = slice(None)) -> DetectionTable:
    times = np.arange(0.0, seconds, 1.0 / rate) + offset
    feet = PEOPLE[who] - FOOT
    t = np.repeat(times, len(feet))
    m = len(t)
    return DetectionTable(t, np.tile(feet, (len(times), 1)), np.ones(m), np.ones(m, bool))


@pytest.mark.parametrize(("gt_rate", "det_rate"), [(10.0, 40.0), (40.0, 10.0), (30.0, 30.0)])
def test_every_person_detected_whatever_the_two_rates(gt_rate: float, det_rate: float) -> None:
    report = evaluate_detection(detections(det_rate, offset=0.004), ground_truth(gt_rate),
                                DetectionEvalParams(every=5))
    assert report.situation["I"]["ratio_mean"] == pytest.approx(1.0)
    assert report.noisy["sampled_frames"] == 0


def test_one_person_missed_counts_against_the_ratio() -> None:
    report = evaluate_detection(detections(40.0, who=slice(0, 2)), ground_truth(10.0),
                                DetectionEvalParams(every=5))
    assert report.situation["I"]["ratio_mean"] == pytest.approx(2 / 3)
