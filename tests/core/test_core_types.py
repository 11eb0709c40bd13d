"""The nouns validate at construction and are read-only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdscan.errors import InputError
from crowdscan.types import Detections, Points, Scan, Scanner, ScannerPose, TrackEstimate


def scanner(**kw: object) -> Scanner:
    args: dict[str, object] = {"name": "/s", "frame_id": "l", "angle_min": -1.0,
                               "angle_increment": 0.5, "n_beams": 5, "range_min": 0.1,
                               "range_max": 10.0}
    args.update(kw)
    return Scanner(**args)  # type: ignore[arg-type]


def test_scanner_geometry_negative_increment() -> None:
    s = scanner(angle_min=1.0, angle_increment=-0.5)
    assert np.allclose(s.angles, [1.0, 0.5, 0.0, -0.5, -1.0])
    assert s.resolution == 0.5 and s.fov == 2.0 and s.angle_max == -1.0
    with pytest.raises(ValueError, match="read-only"):
        s.angles[0] = 3.0
    moved = s.with_pose(ScannerPose(1, 2, 3), "toml")
    assert moved.pose == ScannerPose(1.0, 2.0, 3.0) and moved.pose_source == "toml"
    assert moved.n_beams == s.n_beams and s.pose_source == "identity"


@pytest.mark.parametrize(("kw", "match"), [
    ({"angle_increment": 0.0}, "angle_increment is 0"),
    ({"angle_min": math.nan}, "angle_min is nan"),
    ({"n_beams": 0}, "n_beams is 0"),
    ({"range_min": 5.0, "range_max": 1.0}, "range limits"),
])
def test_scanner_validation(kw: dict[str, object], match: str) -> None:
    with pytest.raises(InputError, match=match):
        scanner(**kw)


def test_pose_and_scan_validation() -> None:
    with pytest.raises(InputError, match="yaw is inf"):
        ScannerPose(0.0, 0.0, math.inf)
    s = scanner()
    with pytest.raises(InputError, match=r"scan 4 of /s: expected shape \(5,\)"):
        Scan(s, 0, np.ones(4), 4)
    r = np.array([1.0, np.nan, np.inf, 2.0, 3.0])
    scan = Scan(s, 1_500_000_000, r, 0)
    r[0] = 9.0
    assert scan.ranges[0] == 1.0  # a copy
    assert scan.time == 1.5
    assert scan.valid.tolist() == [True, False, False, True, True]


def test_points_detections_tracks() -> None:
    with pytest.raises(InputError, match="non-finite"):
        Points(np.array([[0.0, np.nan]]), np.zeros(1), np.zeros(1))
    assert len(Points.empty()) == 0
    d = Detections.build(5, np.array([[1.0, 2.0], [3.0, 4.0]]), 0.1)
    assert len(d) == 2 and np.allclose(d.cov[1], np.eye(2) * 0.01)
    assert len(Detections.empty(0)) == 0
    with pytest.raises(InputError, match=r"track.state: expected shape \(4,\)"):
        TrackEstimate(1, np.zeros(3), np.eye(4), 1.0)
