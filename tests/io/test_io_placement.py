"""Scans placed by a moving /tf chain: interpolation, stale and missing transforms."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from ros1_helpers import person_msg, scan_msg, store, tf_msg, write_ros1

from crowdscan.app import detect, evaluate_leg_tracker
from crowdscan.config import Config
from crowdscan.errors import InputError
from crowdscan.io.detections import read_detections_csv
from crowdscan.io.motion import placement_by_tf
from crowdscan.io.placement import Edge, PoseTrack
from crowdscan.io.results import TrackTable, write_tracks_csv
from crowdscan.io.rosbag import open_recording

S = 10**9
MOUNT = ("base_link", "laser", 0.2, 0.0, 0.0)
ANGLES = -0.5 + 0.004 * np.arange(250)


def _ranges(pose: tuple[float, float, float], legs: list[tuple[float, float]]) -> np.ndarray:
    """The laser at ``pose`` (x, y, yaw in odom) sees a wall at x = 6 and circular legs."""
    px, py, yaw = pose
    ang = yaw + ANGLES
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    r = (6.0 - px) / np.cos(ang)
    for cx, cy in legs:
        b = d @ np.array([cx - px, cy - py])
        disc = b**2 - ((cx - px) ** 2 + (cy - py) ** 2 - 0.06**2)
        hit = disc >= 0
        r[hit] = np.minimum(r[hit], b[hit] - np.sqrt(disc[hit]))
    return r


def _bag(path: Path, *, n: int = 20, tf_until: float = 99.0, tf_gap: tuple[float, float] = (),
         tf_period: float = 0.1, legs: list[tuple[float, float]] = (), labels: bool = False
         ) -> Path:
    """The robot drives at 1 m/s along x and turns at 0.1 rad/s; /tf on /odom (leading /)."""
    ts = store()
    msgs = []
    t = 0.0
    while t <= min(tf_until, n * 0.1 + 0.2):
        if not (tf_gap and tf_gap[0] < t < tf_gap[1]):
            ns = S + round(t * S)
            msgs.append(("/tf", ns, tf_msg(ts, ns, [("/odom", "base_link", t, 0.0, 0.1 * t)])))
        t = round(t + tf_period, 9)
    msgs.append(("/tf_static", S, tf_msg(ts, S, [MOUNT])))
    for k in range(n):
        t = 0.05 + 0.1 * k                   # between two transforms
        yaw = 0.1 * t
        pose = (t + 0.2 * math.cos(yaw), 0.2 * math.sin(yaw), yaw)
        msgs.append(("/scan", S + round(t * S),
                     scan_msg(ts, S + round(t * S), _ranges(pose, list(legs)),
                              angle_min=-0.5, increment=0.004)))
        if labels:   # a person standing at (3.5, 0) in odom, labelled in the laser's frame
            c, s = math.cos(pose[2]), math.sin(pose[2])
            dx, dy = 3.5 - pose[0], -pose[1]
            msgs.append(("/ground_truth_people_tracks", S + round((t + 0.05) * S),
                         person_msg(ts, 1, c * dx + s * dy, -s * dx + c * dy)))
    return write_ros1(path / "moving.bag", msgs)


def test_each_scan_at_its_interpolated_pose(tmp_path: Path) -> None:
    with open_recording(_bag(tmp_path)) as rec:
        fixed, placement = placement_by_tf(rec)
        rec.place(fixed, placement)
        scans = list(rec.scans())
    assert fixed == "odom" and len(scans) == 20
    for scan in scans:
        t = (scan.stamp_ns - S) / S
        yaw = 0.1 * t
        p = scan.scanner.pose
        assert (p.x, p.y, p.yaw) == pytest.approx((t + 0.2 * math.cos(yaw),
                                                   0.2 * math.sin(yaw), yaw), abs=1e-3)
        assert scan.scanner.pose_source == "tf"


def test_stale_transforms_skip_scans(tmp_path: Path) -> None:
    # /tf stops at 1.0 s: scans after 1.1 s are skipped; a 0.6 s hole skips its scans
    with open_recording(_bag(tmp_path, tf_until=1.0)) as rec:
        rec.place(*placement_by_tf(rec))
        kept = [s.index for s in rec.scans()]
        assert kept == list(range(11)) and rec.placement is not None
        assert rec.placement.skipped == {"/scan": 9}
    (tmp_path / "moving.bag").unlink()
    with open_recording(_bag(tmp_path, tf_gap=(0.25, 0.85))) as rec:
        rec.place(*placement_by_tf(rec))
        kept = [s.index for s in rec.scans()]
    assert kept == [0, 1, *range(9, 20)]   # 0.25 … 0.85 s lie in the 0.7 s hole


def test_odometry_at_another_rate(tmp_path: Path) -> None:
    # /tf at 2.5 Hz (0.4 s apart, within MAX_GAP_S): every scan placed, linearly
    with open_recording(_bag(tmp_path, tf_period=0.4)) as rec:
        rec.place(*placement_by_tf(rec))
        poses = [(s.stamp_ns, s.scanner.pose.x) for s in rec.scans()]
    assert len(poses) == 20


def test_no_chain_to_the_fixed_frame(tmp_path: Path) -> None:
    bag = _bag(tmp_path)
    with open_recording(bag) as rec, \
            pytest.raises(InputError, match="frame 'laser' has no /tf chain to the fixed "
                                            "frame 'map'"):
        placement_by_tf(rec, "map")
    with open_recording(bag) as rec:
        assert placement_by_tf(rec, "/base_link")[0] == "base_link"


def test_edge_rules_jump_and_wrap() -> None:
    t = np.array([0, 4 * S // 10, 8 * S // 10], np.int64)
    # a relocalisation (x jumps 0 → 10) is interpolated; yaw crosses ±π unwrapped
    edge = Edge.of(t, np.array([[0.0, 0, 3.1], [10.0, 0, -3.1], [10.0, 0, -3.0]]))
    track = PoseTrack("laser", (edge,))
    p = track.at(2 * S // 10)
    assert p is not None and p.x == pytest.approx(5.0)
    assert abs(abs(p.yaw) - math.pi) < 1e-9
    assert track.at(-S // 20) is not None              # 0.05 s before the first: held
    assert track.at(-S // 5) is None                    # 0.2 s before: unknown
    assert track.at(S) is None
    one = PoseTrack("laser", (Edge.of(t[:1], np.array([[1.0, 2.0, 0.5]])),))
    assert one.at(123 * S) == pytest.approx(one.at(0))


def test_a_standing_person_stays_put_in_the_fixed_frame(tmp_path: Path) -> None:
    bag = _bag(tmp_path, legs=[(3.5, 0.15), (3.5, -0.15)])
    summary = detect(Config(), bag, tmp_path / "out")
    table = read_detections_csv(summary.out_dir / "detections.csv")
    assert np.unique(table.time).size == 20
    assert table.xy[:, 0] == pytest.approx(3.5, abs=0.03)
    assert table.xy[:, 1] == pytest.approx(0.0, abs=0.03)
    cfg = (tmp_path / "out" / "config.toml").read_text()
    assert 'platform = "moving"' in cfg and 'detector = "segments"' in cfg


def test_labels_of_a_moving_scanner_move_with_it(tmp_path: Path) -> None:
    bag = _bag(tmp_path, labels=True)
    stamps = S + np.round((0.05 + 0.1 * np.arange(20)) * S).astype(np.int64)
    z = np.zeros(20)
    write_tracks_csv(tmp_path / "tracks.csv", TrackTable(stamps, np.ones(20, np.int64),
                                                         z + 3.5, z, z, z, z + 1))
    m = evaluate_leg_tracker(bag, tmp_path / "tracks.csv")
    assert (m.valid, m.id_switches, m.misses, m.false_positives) == (20, 0, 0, 0)
    assert m.motp < 1e-3
