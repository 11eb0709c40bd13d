"""world_points: exact pose transform, mask selection, scanner/beam bookkeeping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bgsynth import make_scanner

from crowdscan.errors import InputError
from crowdscan.types import Frame, Scan, ScannerPose
from crowdscan.worldpoints import FrameLayout, world_points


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
    with pytest.raises(InputError, match="topic /a: scanner not in the index"):
        FrameLayout([a], {})
    empty = FrameLayout([a], {"/a": 0}).points(np.ones(3), np.zeros(3, bool))
    assert empty.xy.shape == (0, 2) and empty.beam.dtype == np.int64


def test_world_points_bit_identical_to_per_scan_formula() -> None:
    # the cached directions / pose arrays and the per-frame batching must not change one
    # bit against transforming each scan's (r cos a, r sin a) on its own
    from crowdscan.geometry import transform_points

    rng = np.random.default_rng(3)
    scanners = [make_scanner(f"/s{i}", n_beams=n, pose=ScannerPose(*rng.normal(0, 5, 3)))
                for i, n in enumerate((361, 100, 541))]
    index = {s.name: 2 - i for i, s in enumerate(scanners)}
    layout = FrameLayout(scanners, index)
    for _ in range(20):
        scans = []
        for s in scanners:
            r = rng.uniform(0.1, 8.0, s.n_beams)
            r[rng.random(s.n_beams) < 0.1] = np.inf
            r[rng.random(s.n_beams) < 0.1] = np.nan
            scans.append(Scan(s, 0, r))
        masks = [rng.random(s.n_beams) < rng.random() for s in scanners]
        pts = world_points(Frame(0, tuple(scans)), masks, index)
        want = []
        for scan, m in zip(scans, masks, strict=True):
            beam = np.flatnonzero(m & np.isfinite(scan.ranges))
            r, a = scan.ranges[beam], scan.scanner.angles[beam]
            want.append(transform_points(scan.scanner.pose,
                                         np.stack((r * np.cos(a), r * np.sin(a)), axis=-1)))
            assert pts.beam[pts.scanner_index == index[scan.scanner.name]].tolist() == \
                beam.tolist()
        assert pts.xy.tobytes() == np.concatenate(want).tobytes()
        whole = layout.points(np.concatenate([s.ranges for s in scans]), np.concatenate(masks))
        for name in ("xy", "scanner_index", "beam"):
            got, ref = getattr(whole, name), getattr(pts, name)
            assert got.dtype == ref.dtype and got.tobytes() == ref.tobytes(), name
        assert pts.xy.dtype == np.float64 and pts.beam.dtype == pts.scanner_index.dtype \
            == np.int64
        assert not (pts.xy.flags.writeable or pts.beam.flags.writeable
                    or pts.scanner_index.flags.writeable)


def test_world_points_no_selection_and_overflow() -> None:
    a = make_scanner("/a", n_beams=3)
    scan = Scan(a, 0, np.array([1.0, 2.0, 1e308]))
    pts = world_points(Frame(0, (scan,)), [np.zeros(3, bool)], {"/a": 0})
    assert pts.xy.shape == (0, 2) and pts.beam.shape == pts.scanner_index.shape == (0,)
    # beam 1 points along +x: 1e308 m from a scanner at x = 1e308 overflows
    far = Scan(make_scanner("/a", n_beams=3, pose=ScannerPose(1e308, 0.0, 0.0)), 0,
               np.array([1.0, 1e308, 2.0]))
    with np.errstate(over="ignore"), pytest.raises(InputError, match="non-finite coordinates"):
        world_points(Frame(0, (far,)), [np.ones(3, bool)], {"/a": 0})
