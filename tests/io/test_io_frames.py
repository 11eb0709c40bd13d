"""Frame assembly: period from the fastest scanner, every scan once, drop-outs don't stall."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from io_helpers import make_scanner

from crowdscan.errors import ConfigError
from crowdscan.io.frames import FrameAssembler, FrameParams, assemble_frames, estimate_period
from crowdscan.io.rosbag import open_recording
from crowdscan.params import params_from_dict
from crowdscan.types import Scan, Scanner

MS = 1_000_000
T0 = 1_000_000 * MS


def stream(spec: list[tuple[Scanner, list[int]]]) -> list[Scan]:
    scans = [Scan(s, t, np.ones(s.n_beams), i) for s, ts in spec for i, t in enumerate(ts)]
    return sorted(scans, key=lambda x: x.stamp_ns)


def test_single_scanner_with_jitter_one_frame_per_scan() -> None:
    a = make_scanner("/a", n=4)
    rng = np.random.default_rng(0)
    stamps = (T0 + np.arange(200) * 100 * MS + rng.integers(-12 * MS, 12 * MS, 200)).tolist()
    scans = stream([(a, stamps)])
    frames = list(assemble_frames(scans, [a]))
    assert len(frames) == 200
    assert [f.index for f in frames] == list(range(200))
    assert [f.stamp_ns for f in frames] == stamps
    assert all(len(f.scans) == 1 for f in frames)


def test_two_scanners_every_scan_once_slow_one_in_every_other_frame() -> None:
    a, b = make_scanner("/a", n=3), make_scanner("/b", n=5)
    sa = [T0 + i * 100 * MS for i in range(40)]
    sb = [T0 + 30 * MS + i * 200 * MS for i in range(20)]
    asm = FrameAssembler([a, b])
    frames = [f for s in stream([(b, sb), (a, sa)]) for f in asm.push(s)] + asm.flush()
    assert asm.period_s == pytest.approx(0.1)
    assert len(frames) == 40
    used = [(s.scanner.name, s.stamp_ns) for f in frames for s in f.scans]
    assert sorted(used) == sorted([("/a", t) for t in sa] + [("/b", t) for t in sb])
    assert asm.dropped == {"/a": 0, "/b": 0}
    for f in frames:
        assert f.scans[0].scanner.name == "/a"  # recording's scanner order
        assert f.stamp_ns == max(s.stamp_ns for s in f.scans)
    assert [len(f.scans) for f in frames[:4]] == [2, 1, 2, 1]


def test_scanner_dropping_out_does_not_stall() -> None:
    a, b = make_scanner("/a", n=3), make_scanner("/b", n=3)
    sa = [T0 + i * 50 * MS for i in range(100)]
    sb = [T0 + 10 * MS + i * 50 * MS for i in range(30)]  # stops after 1.5 s
    frames = list(assemble_frames(stream([(a, sa), (b, sb)]), [a, b]))
    assert len(frames) == 100
    assert all(len(f.scans) == 2 for f in frames[:30])
    assert all([s.scanner.name for s in f.scans] == ["/a"] for f in frames[30:])
    # and the fast one dropping out: frames follow the other scanner's scans
    frames = list(assemble_frames(stream([(a, sa[:30]), (b, sb + [T0 + 10 * MS + i * 50 * MS
                                                                   for i in range(30, 60)])]),
                                  [a, b]))
    assert len(frames) == 60


def test_older_scan_in_a_window_is_dropped_and_counted() -> None:
    a = make_scanner("/a", n=3)
    sa = [T0 + i * 100 * MS for i in range(10)]
    asm = FrameAssembler([a], FrameParams(period_s=0.2))
    frames = [f for s in stream([(a, sa)]) for f in asm.push(s)] + asm.flush()
    assert [f.scans[0].stamp_ns for f in frames] == sa[1::2]
    assert asm.dropped == {"/a": 5}


def test_period_follows_the_fastest_scanner() -> None:
    a, b = make_scanner("/a", n=3), make_scanner("/b", n=3)
    sa = [T0 + i * 40 * MS for i in range(50)]  # 25 Hz
    sb = [T0 + i * 100 * MS for i in range(20)]  # 10 Hz
    scans = stream([(a, sa), (b, sb)])
    assert estimate_period(scans, [a, b]) == pytest.approx(0.04)
    frames = list(assemble_frames(scans, [a, b]))
    assert sum(1 for f in frames for s in f.scans if s.scanner.name == "/a") == 50
    assert len(frames) == 50


def test_period_fallbacks_and_short_streams() -> None:
    a = make_scanner("/a", n=3, scan_time=0.025)
    one = stream([(a, [T0])])
    assert estimate_period(one, [a]) == pytest.approx(0.025)
    b = Scanner("/b", "b", 0.0, 0.1, 3, 0.1, 10.0)
    assert estimate_period([], [b]) == 0.1
    assert [len(f.scans) for f in assemble_frames(one, [a])] == [1]
    assert list(assemble_frames([], [a])) == []


def test_frame_params_validation() -> None:
    with pytest.raises(ConfigError, match=r"frames.period_s = -1.0"):
        FrameParams(period_s=-1.0)
    with pytest.raises(ConfigError, match="repeat_fraction"):
        params_from_dict(FrameParams, {"repeat_fraction": 1.5}, "frames")
    with pytest.raises(ConfigError, match="unknown key 'period'"):
        params_from_dict(FrameParams, {"period": 0.1}, "frames")


def test_demo_bag_frames(demo_bag: Path) -> None:
    with open_recording(demo_bag) as rec:
        frames = list(rec.frames())
    assert len(frames) == 1265
    assert all(len(f.scans) == 1 for f in frames)


def test_many_unsynchronised_scanners_one_frame_per_period() -> None:
    rng = np.random.default_rng(3)
    scanners = [make_scanner(f"/s{k:02d}", n=3) for k in range(12)]
    phases = rng.integers(0, 33 * MS, len(scanners))
    jitter = rng.integers(-3 * MS, 3 * MS, (len(scanners), 90))
    spec = [(s, [int(T0 + p + i * 33_333_333 + j[i]) for i in range(90)])
            for s, p, j in zip(scanners, phases, jitter, strict=True)]
    frames = list(assemble_frames(stream(spec), scanners))
    assert 89 <= len(frames) <= 91
    assert all(len(f.scans) == 12 for f in frames[1:-1])
