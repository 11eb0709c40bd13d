"""Scanner poses: TOML round trip, precedence TOML > /tf_static > identity, tf chains."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from io_helpers import make_scanner, make_scans, write_raw_ros2

from crowdscan.geometry import compose
from crowdscan.io.bagwrite import write_recording
from crowdscan.io.rosbag import open_recording
from crowdscan.io.scanners import (
    StaticTransform,
    load_scanners_toml,
    poses_from_tf,
    tf_root,
    write_scanners_toml,
)
from crowdscan.types import ScannerPose

S = 10**9


def yaw_q(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def test_toml_round_trip_and_exact_format(tmp_path: Path) -> None:
    a = make_scanner("/scan_0", pose=ScannerPose(1.5, -0.25, 0.7854))
    b = make_scanner("/scan_1", pose=ScannerPose(-3.0, 1e-17, -math.pi))
    path = tmp_path / "scanners.toml"
    write_scanners_toml(path, [a, b], fixed_frame="map")
    text = path.read_text()
    assert text.startswith('fixed_frame = "map"\n\n[[scanner]]\ntopic = "/scan_0"\nx = 1.5\n'
                           'y = -0.25\nyaw = 0.7854\n')
    fixed, poses = load_scanners_toml(path)
    assert fixed == "map"
    assert list(poses) == ["/scan_0", "/scan_1"]
    assert poses["/scan_0"] == a.pose and poses["/scan_1"] == b.pose


def test_toml_fixed_frame_optional_and_ints(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('[[scanner]]\ntopic = "/a"\nx = 1\ny = 2\nyaw = 0\n')
    assert load_scanners_toml(path) == (None, {"/a": ScannerPose(1.0, 2.0, 0.0)})


def test_toml_overrides_tf_static(tmp_path: Path) -> None:
    a = make_scanner("/scan_0", "laser_0", pose=ScannerPose(1.0, 2.0, 0.3))
    b = make_scanner("/scan_1", "laser_1", pose=ScannerPose(-1.0, 0.0, 3.0))
    rec_path = tmp_path / "two.mcap"
    write_recording(rec_path, [a, b], make_scans(a, 2) + make_scans(b, 2, offset_ns=1))
    with open_recording(rec_path) as rec:
        assert [s.pose_source for s in rec.scanners] == ["tf_static", "tf_static"]
    toml = tmp_path / "s.toml"
    moved = [a.with_pose(ScannerPose(5.0, 6.0, -0.5), "toml"),
             b.with_pose(ScannerPose(7.0, 8.0, 0.25), "toml")]
    write_scanners_toml(toml, moved, fixed_frame="site")
    with open_recording(rec_path, scanners_toml=toml) as rec:
        assert rec.fixed_frame == "site"
        assert [s.pose_source for s in rec.scanners] == ["toml", "toml"]
        assert [s.pose for s in rec.scanners] == [m.pose for m in moved]
        assert rec.scanner_index("/scan_1") == 1


def test_tf_chain_resolution_through_bag(tmp_path: Path) -> None:
    # map → odom → base (yaw 90°) → laser (0.5 m ahead, yaw 30°, 0.3 m up, tilted 5°)
    tilt = math.radians(5.0)
    yaw = math.radians(30.0)
    # q = q_yaw * q_pitch
    cy, sy, cp, sp = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(tilt / 2), math.sin(tilt / 2)
    q_laser = (-sy * sp, cy * sp, sy * cp, cy * cp)
    tf = [("map", "odom", (0.0, 0.0, 0.0), yaw_q(0.0)),
          ("odom", "base", (1.0, 2.0, 0.0), yaw_q(math.pi / 2)),
          ("base", "laser", (0.5, 0.0, 0.3), q_laser),
          ("map", "camera", (9.0, 9.0, 9.0), yaw_q(1.0))]
    msgs = [("/front", S, {"frame_id": "laser"}), ("/front", 2 * S, {"frame_id": "laser"})]
    path = write_raw_ros2(tmp_path / "bag", msgs, tf=tf)
    with open_recording(path) as rec:
        assert rec.fixed_frame == "map"  # the root of the tree: no "world" in it
        (s,) = rec.scanners
        assert s.pose_source == "tf_static"
        assert s.pose.x == pytest.approx(1.0, abs=1e-12)
        assert s.pose.y == pytest.approx(2.5, abs=1e-12)
        assert s.pose.yaw == pytest.approx(math.pi / 2 + yaw, abs=1e-12)


def test_tf_static_not_reaching_a_single_scanner_gives_identity(tmp_path: Path) -> None:
    tf = [("world", "camera", (1.0, 0.0, 0.0), yaw_q(0.0))]
    path = write_raw_ros2(tmp_path / "bag", [("/scan_0", S, {})], tf=tf)
    with open_recording(path) as rec:
        assert rec.scanners[0].pose_source == "identity"
        assert rec.scanners[0].pose == ScannerPose()


def test_inverse_edge_and_root() -> None:
    # the laser is the parent: the chain is walked backwards
    t = [StaticTransform("laser", "world", (1.0, 0.0, 0.0), yaw_q(math.pi / 2))]
    pose = poses_from_tf(t, "world", ["laser"])["laser"]
    # world = R(90°) laser + (1, 0)  ⇒  laser → world is the inverse
    assert (pose.x, pose.y) == pytest.approx((0.0, 1.0), abs=1e-12)
    assert pose.yaw == pytest.approx(-math.pi / 2, abs=1e-12)
    assert tf_root(t, "world") == "laser"
    assert tf_root(t, "elsewhere") is None
    assert poses_from_tf(t, "map", ["laser"]) == {}


angles = st.floats(-math.pi, math.pi)
coords = st.floats(-50, 50)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(coords, coords, angles), min_size=1, max_size=4))
def test_tf_chain_equals_se2_composition(chain: list[tuple[float, float, float]]) -> None:
    frames = [f"f{i}" for i in range(len(chain) + 1)]
    tfs = [StaticTransform(frames[i], frames[i + 1], (x, y, 0.0), yaw_q(a))
           for i, (x, y, a) in enumerate(chain)]
    want = ScannerPose()
    for x, y, a in chain:
        want = compose(want, ScannerPose(x, y, a))
    got = poses_from_tf(tfs, "f0", [frames[-1]])[frames[-1]]
    assert got.x == pytest.approx(want.x, abs=1e-9)
    assert got.y == pytest.approx(want.y, abs=1e-9)
    assert math.cos(got.yaw - want.yaw) == pytest.approx(1.0, abs=1e-12)


def test_bad_quaternion() -> None:
    from crowdscan.errors import InputError

    with pytest.raises(InputError, match=r"quaternion .* is not a rotation"):
        StaticTransform("a", "b", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)).matrix()
    assert np.allclose(StaticTransform("a", "b", (1.0, 2.0, 3.0),
                                       (0.0, 0.0, 0.0, 2.0)).matrix()[:3, :3], np.eye(3))
