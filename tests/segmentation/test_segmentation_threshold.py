"""The threshold baseline ([R] §4) and Segment conversion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdscan.errors import ConfigError
from crowdscan.params import params_from_dict
from crowdscan.segmentation import (
    FuzzyParams,
    ThresholdParams,
    fuzzy_segmentation,
    segment_scan,
    threshold_segmentation,
)
from crowdscan.segmentation.threshold import segment_scan_threshold
from crowdscan.types import Scan, Scanner, ScannerPose

RES = math.radians(0.25)


def test_threshold_splits_and_size_model() -> None:
    # 3 m away: a 0.5 m body (beams 0-37), a 0.3 m step back (38-75), a lone return (80)
    beams = np.r_[np.arange(76), 80]
    ranges = np.r_[np.full(38, 3.0), np.full(38, 3.3), 3.0]
    angles = beams * RES
    seg = threshold_segmentation(ranges, angles, RES, ThresholdParams(d_max=0.25), beams=beams)
    assert seg.start.tolist() == [0, 38, 76] and seg.stop.tolist() == [38, 76, 77]
    assert np.all(seg.parent == -1) and np.all(seg.strength == 1.0)
    assert seg.probability.tolist() == [1.0, 1.0, 0.0]  # the lone return is too small
    assert seg.count == 2.0
    # d_max above the step merges the first two: 1.0 m wide, fails l_max
    merged = threshold_segmentation(ranges, angles, RES, ThresholdParams(d_max=0.35),
                                    beams=beams)
    assert merged.start.tolist() == [0, 76] and merged.count == 0.0
    # φ_max cuts at the 4-beam gap even with a huge d_max
    gap = threshold_segmentation(ranges, angles, RES, ThresholdParams(d_max=5.0,
                                                                       phi_max=3 * RES),
                                 beams=beams)
    assert gap.start.tolist() == [0, 76]
    assert threshold_segmentation([], [], RES, ThresholdParams()).count == 0.0


@pytest.mark.parametrize(("key", "value"), [("d_max", 0.0), ("phi_max", -1.0),
                                            ("l_min", 2.0), ("delta_l", 0.0)])
def test_threshold_params_rejected(key: str, value: float) -> None:
    with pytest.raises(ConfigError, match=key):
        params_from_dict(ThresholdParams, {key: value}, "segmentation.threshold")


def test_scan_level_and_segments() -> None:
    sc = Scanner("/s", "s", -0.5, RES, 400, 0.05, 20.0, ScannerPose(1.0, 2.0, 0.5))
    r = np.full(400, np.inf)
    r[100:140] = 3.0
    r[140:180] = 3.17
    r[300] = np.nan
    scan = Scan(sc, 5, r, 0)
    mask = np.zeros(400, bool)
    mask[100:180] = True
    mask[300] = True  # NaN beams are never returns
    seg = segment_scan(scan, FuzzyParams(), mask, scanner_index=1)
    assert seg.n_returns == 80 and seg.stamp_ns == 5 and seg.scanner_index == 1
    assert seg.scan_ranges is scan.ranges
    whole = fuzzy_segmentation(r[100:180], sc.angles[100:180], RES, FuzzyParams())
    assert seg.count == pytest.approx(whole.count)
    segs = seg.to_segments(sc)
    assert len(segs) == len(seg) and sum(s.probability for s in segs) == pytest.approx(seg.count)
    world = segs[0].xy
    local = np.c_[3.0 * np.cos(sc.angles[100]), 3.0 * np.sin(sc.angles[100])]
    c, s = math.cos(0.5), math.sin(0.5)
    assert world[0] == pytest.approx(local[0] @ np.array([[c, s], [-s, c]]) + [1.0, 2.0])
    kept = seg.to_segments(sc, min_probability=0.5)
    assert all(s.probability >= 0.5 for s in kept) and all(s.parent == -1 for s in kept)
    thr = segment_scan_threshold(scan, ThresholdParams(), mask, scanner_index=1)
    assert thr.method == "threshold" and thr.scan_ranges is scan.ranges
    # nothing dynamic: count 0, no error
    none = segment_scan(scan, FuzzyParams(), np.zeros(400, bool))
    assert none.count == 0.0 and len(none) == 0 and none.to_segments(sc) == []
