"""world_points: exact pose transform, mask selection, scanner/beam bookkeeping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bgsynth import make_scanner

from crowdscan.errors import InputError
from crowdscan.types import Frame, Scan, ScannerPose
from crowdscan.worldpoints import world_points


def test_world_points_exact_transform() -> None:
    a = make_scanner("/a", n_beams=3)                       # beams at -90°, 0°, +90°
    b = make_scanner("/b", n_beams=3, pose=ScannerPose(1.0, 2.0, math.pi / 2))
    ra = np.array([1.0, 2.0, 3.0])
    rb = np.array([2.0, np.nan, 1.0])
    frame = Frame(0, (Scan(a, 0, ra), Scan(b, 0, rb)))
    pts = world_points(frame, [np.array([True, False, True]), np.ones(3, bool)],
                       {"/a": 0, "/b": 1})
    expected = np.array([[0.0, -1.0], [0.0, 3.0],         # scanner a at the origin
                         [1.0 + 2.0, 2.0], [1.0 - 1.0, 2.0]])  # b: local (0,-2) → (3, 2)
    np.testing.assert_allclose(pts.xy, expected, atol=1e-12)
    assert pts.scanner_index.tolist() == [0, 0, 1, 1]
    assert pts.beam.tolist() == [0, 2, 0, 2]               # NaN beam dropped despite mask


def test_world_points_empty_and_errors() -> None:
    a = make_scanner("/a", n_beams=3)
    assert len(world_points(Frame(0, ()), [], {})) == 0
    frame = Frame(0, (Scan(a, 0, np.ones(3)),), index=7)
    with pytest.raises(InputError, match="frame 7: 0 masks for 1 scans"):
        world_points(frame, [], {"/a": 0})
    with pytest.raises(InputError, match="mask of shape"):
        world_points(frame, [np.ones(2, bool)], {"/a": 0})
    with pytest.raises(InputError, match="topic /a: scan 0: scanner not in the index"):
        world_points(frame, [np.ones(3, bool)], {})
