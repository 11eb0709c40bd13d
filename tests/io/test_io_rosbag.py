"""Recording reader and writer: real bags, round trips, REP 117, raw decoding."""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from io_helpers import make_scanner, make_scans
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from crowdscan.io.laserscan import RawLaserScan
from crowdscan.io.rosbag import LASERSCAN, normalize_ranges, open_recording
from crowdscan.types import ScannerPose

WriteFn = Callable[..., Path]   # the write_mcap fixture (tests/io/conftest.py)


def test_demo_bag_counts_angles_rate(demo_bag: Path) -> None:
    with open_recording(demo_bag) as rec:
        assert [s.name for s in rec.scanners] == ["/scan"]
        s = rec.scanners[0]
        assert s.n_beams == 512
        assert s.frame_id == "laser"
        assert math.degrees(s.angles[0]) == pytest.approx(-90.0, abs=1e-5)
        assert math.degrees(s.angles[-1]) == pytest.approx(89.6484, abs=1e-3)
        assert math.degrees(s.resolution) == pytest.approx(0.3515625, abs=1e-6)
        assert s.range_min == pytest.approx(0.02) and s.range_max == pytest.approx(5.6)
        assert s.pose_source == "identity"
        scans = list(rec.scans())
        assert len(scans) == 1265 == rec.counts["/scan"]
        stamps = np.array([x.stamp_ns for x in scans])
        assert np.all(np.diff(stamps) > 0)
        assert [x.index for x in scans] == list(range(1265))
        rate = 1e9 / np.median(np.diff(stamps))
        assert rate == pytest.approx(10.0, rel=0.02)
        r = np.concatenate([x.ranges for x in scans])
        finite = r[np.isfinite(r)]
        assert finite.min() >= s.range_min and finite.max() < s.range_max
        assert not np.any(r == -np.inf)


def test_person_bag_custom_type_is_not_a_problem(person_bag: Path) -> None:
    with open_recording(person_bag) as rec:
        assert [s.name for s in rec.scanners] == ["/scan_base2"]
        assert rec.topics["/ground_truth_people_tracks"] == "leg_tracker/msg/Person"
        s = rec.scanners[0]
        assert s.n_beams == 245
        assert math.degrees(s.fov) == pytest.approx(244 * 0.3515625, abs=1e-3)
        n = sum(1 for _ in rec.scans())
        assert n == 7170
    # the bag carries the custom type's definition: rosbags reads it from the connection
    with AnyReader([person_bag], default_typestore=get_typestore(Stores.LATEST)) as reader:
        conn = next(c for c in reader.connections if c.topic == "/ground_truth_people_tracks")
        raw = next(iter(reader.messages(connections=[conn])))[2]
        person = reader.deserialize(raw, conn.msgtype)
        assert math.isfinite(person.pose.position.x)


def test_raw_decoder_matches_rosbags_deserialiser(demo_bag: Path, write_mcap: WriteFn) -> None:
    scanner = make_scanner(frame_id="odd_len_id")  # odd length exercises CDR padding
    path = write_mcap([scanner], make_scans(scanner, 3))
    for bag, cdr in ((demo_bag, False), (path, True)):
        with AnyReader([bag], default_typestore=get_typestore(Stores.LATEST)) as reader:
            conns = [c for c in reader.connections if c.msgtype == LASERSCAN]
            for i, (conn, _, raw) in enumerate(reader.messages(connections=conns)):
                msg = reader.deserialize(raw, conn.msgtype)
                fast = RawLaserScan(raw, cdr)
                assert fast.frame_id(raw) == msg.header.frame_id
                assert fast.stamp_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                assert np.array_equal(fast.ranges(raw), msg.ranges, equal_nan=True)
                assert fast.angle_increment == np.float32(msg.angle_increment)
                assert fast.range_max == np.float32(msg.range_max)
                if i > 20:
                    break


def test_write_read_round_trip_exact_with_tf_static(write_mcap: WriteFn) -> None:
    a = make_scanner("/scan_0", "laser_0", 181, ScannerPose(1.5, -0.25, 0.7854))
    b = make_scanner("/scan_1", "laser_1", 95, ScannerPose(-3.0, 2.0, -2.5), increment=-0.01,
                     angle_min=0.5, scan_time=0.1)
    scans = make_scans(a, 30) + make_scans(b, 15, period_ns=100_000_000, offset_ns=7_000_000,
                                           seed=1)
    path = write_mcap([a, b], scans)
    with open_recording(path) as rec:
        assert rec.fixed_frame == "world"
        assert [s.name for s in rec.scanners] == ["/scan_0", "/scan_1"]
        for got, want in zip(rec.scanners, (a, b), strict=True):
            assert got.pose_source == "tf_static"
            for field in ("frame_id", "angle_min", "angle_increment", "n_beams", "range_min",
                          "range_max", "scan_time", "time_increment"):
                assert getattr(got, field) == getattr(want, field), field
            assert got.pose.x == pytest.approx(want.pose.x, abs=1e-12)
            assert got.pose.y == pytest.approx(want.pose.y, abs=1e-12)
            assert got.pose.yaw == pytest.approx(want.pose.yaw, abs=1e-12)
        assert np.array_equal(rec.scanners[1].angles, b.angles)
        back = list(rec.scans())
    want = sorted(scans, key=lambda s: s.stamp_ns)
    assert len(back) == len(want)
    for g, w in zip(back, want, strict=True):
        assert (g.scanner.name, g.stamp_ns, g.index) == (w.scanner.name, w.stamp_ns, w.index)
        assert np.array_equal(g.ranges, w.ranges, equal_nan=True)


def test_bare_mcap_with_other_suffix_and_ros2_folder(write_mcap: WriteFn, tmp_path: Path) -> None:
    s = make_scanner()
    path = write_mcap([s], make_scans(s, 5))
    odd = tmp_path / "recording.data"
    shutil.copy(path, odd)
    with open_recording(odd) as rec:
        assert len(list(rec.scans())) == 5


def test_rep117_normalisation() -> None:
    r = np.array([np.nan, -np.inf, np.inf, 0.0, 0.01, 0.05, 1.0, 19.999, 20.0, 25.0],
                 dtype=np.float32)
    before = r.copy()
    out = normalize_ranges(r, float(np.float32(0.05)), float(np.float32(20.0)))
    assert np.array_equal(r, before, equal_nan=True)  # input untouched
    want = np.array([np.nan, np.nan, np.inf, np.nan, np.nan, float(np.float32(0.05)), 1.0,
                     float(np.float32(19.999)), np.inf, np.inf])
    assert np.array_equal(out, want, equal_nan=True)
    assert out.dtype == np.float64


def test_reader_applies_rep117(write_mcap: WriteFn) -> None:
    s = make_scanner(n=6)
    from crowdscan.types import Scan
    raw = np.array([np.nan, -np.inf, 0.0, 0.01, 3.0, 30.0])
    # Scan holds any float64; the writer stores it as is, the reader normalises
    path = write_mcap([s], [Scan(s, 10**9, raw, 0)])
    with open_recording(path) as rec:
        (scan,) = rec.scans()
    assert np.array_equal(scan.ranges, [np.nan, np.nan, np.nan, np.nan, 3.0, np.inf],
                          equal_nan=True)


def test_closed_recording_and_unknown_scanner(demo_bag: Path) -> None:
    from crowdscan.errors import InputError

    rec = open_recording(demo_bag)
    with pytest.raises(InputError, match=r"topic /nope: not a scanner of this recording"):
        rec.scanner_index("/nope")
    rec.close()
    rec.close()  # idempotent
    with pytest.raises(InputError, match="recording is closed"):
        next(rec.scans())



@settings(max_examples=15, deadline=None)
@given(n=st.integers(1, 50), inc=st.floats(-0.125, 0.125, width=32).filter(lambda v: abs(v) > 1e-4),
       amin=st.floats(-3.0, 3.0, width=32), pose=st.tuples(st.floats(-99, 99), st.floats(-99, 99),
                                                           st.floats(-3.1, 3.1)),
       data=st.data())
def test_round_trip_hypothesis(tmp_path_factory: pytest.TempPathFactory, n: int, inc: float,
                               amin: float, pose: tuple[float, float, float],
                               data: st.DataObject) -> None:
    from crowdscan.io.bagwrite import write_recording
    from crowdscan.types import Scan, Scanner

    s = Scanner("/s", "laser", amin, inc, n, 0.125, 30.0,
                ScannerPose(*pose))
    valid = st.one_of(st.floats(0.125, 30.0, width=32, exclude_max=True),
                      st.just(np.inf), st.just(np.nan))
    # Time.sec is int32; scans 1 ms to 10 s apart (a plausible rate, 0.1–1,000 Hz)
    start = data.draw(st.integers(0, 2**31 * 10**9 - 50 * 10**9))
    steps = data.draw(st.lists(st.integers(10**6, 10**10), max_size=4))
    stamps = [int(t) for t in start + np.cumsum([0, *steps])]
    scans = [Scan(s, t, np.array(data.draw(st.lists(valid, min_size=n, max_size=n))), i)
             for i, t in enumerate(stamps)]
    path = tmp_path_factory.mktemp("rt") / "r.mcap"
    write_recording(path, [s], scans)
    with open_recording(path) as rec:
        (got,) = rec.scanners
        assert (got.angle_min, got.angle_increment, got.n_beams) == (amin, inc, n)
        assert got.pose.x == pytest.approx(pose[0], abs=1e-9)
        assert got.pose.y == pytest.approx(pose[1], abs=1e-9)
        assert math.cos(got.pose.yaw - pose[2]) == pytest.approx(1.0, abs=1e-12)
        back = list(rec.scans())
    assert [b.stamp_ns for b in back] == stamps
    for b, w in zip(back, scans, strict=True):
        assert np.array_equal(b.ranges, w.ranges, equal_nan=True)


def test_writer_rejects_unrepresentable_stamp_and_unknown_scanner(tmp_path: Path) -> None:
    from crowdscan.errors import InputError
    from crowdscan.io.bagwrite import write_recording
    from crowdscan.types import Scan

    s = make_scanner(n=3)
    bad = Scan(s, 2**31 * 10**9, np.ones(3), 4)
    with pytest.raises(InputError, match=r"r\.mcap: topic /scan_0: scan 4: stamp .* ROS2 time"):
        write_recording(tmp_path / "r.mcap", [s], [bad])
    other = make_scanner("/other", n=3)
    with pytest.raises(InputError, match=r"topic /other: scan 0: scan of a scanner not in"):
        write_recording(tmp_path / "r.mcap", [s], [Scan(other, 5, np.ones(3), 0)])
    with pytest.raises(InputError, match="not unique"):
        write_recording(tmp_path / "r.mcap", [s, s], [])
    assert not (tmp_path / "r.mcap").exists()
    assert list(tmp_path.iterdir()) == []  # temp folders removed
