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


def test_detections_build_is_the_constructor() -> None:
    # build skips the copies of its own arrays: same values, dtypes, shapes and checks as
    # the validating constructor, and the caller's arrays are still copied
    xy = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    new = np.array([1, 0, 1])
    intensity = np.array([0.5, 1.0, 0.25])
    d = Detections.build(7, xy, 0.3, new=new, intensity=intensity, kind="cluster")
    ref = Detections(7, xy, np.broadcast_to(np.eye(2) * 0.3**2, (3, 2, 2)), np.ones(3),
                     new, intensity, "cluster")
    for name in ("xy", "cov", "existence", "new", "intensity"):
        got, want = getattr(d, name), getattr(ref, name)
        assert got.dtype == want.dtype and got.shape == want.shape, name
        assert got.tobytes() == want.tobytes(), name
        assert not got.flags.writeable and got.flags.c_contiguous, name
    assert d.stamp_ns == 7 and d.kind == "cluster"
    xy[0, 0] = intensity[0] = 9.0
    new[1] = 1
    assert d.xy[0, 0] == 1.0 and d.intensity[0] == 0.5 and not d.new[1]
    assert d.existence is not d.intensity
    with pytest.raises(InputError, match="non-finite xy"):
        Detections.build(0, np.array([[0.0, np.inf]]), 0.1)
    with pytest.raises(InputError, match=r"detections.new: expected shape \(3,\)"):
        Detections.build(0, xy, 0.1, new=np.ones(2, bool))
    e = Detections.empty(3, "object")
    assert e.cov.shape == (0, 2, 2) and e.new.dtype == np.bool_ and e.kind == "object"


def test_scanner_directions_and_owned_points() -> None:
    s = scanner(angle_min=1.0, angle_increment=-0.5)
    assert s.directions.tobytes() == np.stack((np.cos(s.angles), np.sin(s.angles)),
                                              axis=-1).tobytes()
    assert not s.directions.flags.writeable and s.directions is s.directions
    xy, k, b = np.zeros((2, 2)), np.zeros(2, np.int64), np.arange(2, dtype=np.int64)
    p = Points.adopt(xy, k, b)
    assert p.xy is xy and len(p) == 2 and not (xy.flags.writeable or b.flags.writeable)
