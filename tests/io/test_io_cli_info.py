"""``crowdscan info`` on the real bags, on a written .mcap and on ROS2 folders."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from io_helpers import make_scanner, make_scans, write_raw_ros2

from crowdscan.cli import main
from crowdscan.io.bagwrite import write_recording
from crowdscan.io.rosbag import open_recording
from crowdscan.io.scanners import write_scanners_toml
from crowdscan.types import ScannerPose

S = 10**9


def run(*args: str) -> str:
    result = CliRunner().invoke(main, ["info", *args])
    assert result.exit_code == 0, result.output
    return result.stdout


def test_info_demo_bag_json(demo_bag: Path) -> None:
    info = json.loads(run(str(demo_bag), "--json"))
    assert info["storage"] == "ros1"
    assert info["scans"] == 1265
    (s,) = info["scanners"]
    assert s["topic"] == "/scan" and s["beams"] == 512 and s["scans"] == 1265
    assert s["rate_hz"] == pytest.approx(10.0, rel=0.02)
    assert s["angle_min_deg"] == pytest.approx(-90.0, abs=1e-4)
    assert s["angle_max_deg"] == pytest.approx(89.648, abs=1e-3)
    assert s["resolution_deg"] == pytest.approx(0.3516, abs=1e-4)
    assert s["range_min"] == pytest.approx(0.02) and s["range_max"] == pytest.approx(5.6)
    assert s["pose_source"] == "identity"
    assert s["gaps"] == 0 and s["missing_scans"] == 0
    assert 0.0 < s["invalid_fraction"] < 0.05
    assert info["duration_s"] == pytest.approx(126.0, abs=0.5)


def test_info_demo_bag_table(demo_bag: Path) -> None:
    out = run(str(demo_bag))
    for text in ("/scan", "512", "10.03", "identity", "1265", "invalid returns", "0.3516°"):
        assert text in out


def test_info_person_bag(person_bag: Path) -> None:
    info = json.loads(run(str(person_bag), "--json", "--topic", "/scan_base2"))
    (s,) = info["scanners"]
    assert (s["beams"], s["scans"]) == (245, 7170)
    assert s["rate_hz"] == pytest.approx(10.0, rel=0.02)
    assert info["topics"]["/ground_truth_people_tracks"] == "leg_tracker/msg/Person"


def test_info_written_mcap_two_scanners_and_toml(tmp_path: Path) -> None:
    a = make_scanner("/scan_0", "laser_0", 181, ScannerPose(1.0, 2.0, 0.5))
    b = make_scanner("/scan_1", "laser_1", 90, ScannerPose(-1.0, 0.0, 3.0), scan_time=0.1)
    # /scan_1 misses 3 scans (a gap of 4 periods)
    sb = [s for s in make_scans(b, 20, period_ns=100_000_000, offset_ns=1000)
          if not 5 <= s.index <= 7]
    path = tmp_path / "two.mcap"
    write_recording(path, [a, b], sorted(make_scans(a, 40) + sb, key=lambda s: s.stamp_ns))
    info = json.loads(run(str(path), "--json"))
    assert info["storage"] == "ros2-mcap"
    sa, sb_ = info["scanners"]
    assert (sa["scans"], sa["rate_hz"], sa["pose_source"]) == (40, pytest.approx(20.0), "tf_static")
    assert sa["pose"] == pytest.approx({"x": 1.0, "y": 2.0, "yaw": 0.5})
    assert (sb_["scans"], sb_["gaps"], sb_["missing_scans"]) == (17, 1, 3)
    assert sb_["longest_gap_s"] == pytest.approx(0.4)
    toml = tmp_path / "s.toml"
    write_scanners_toml(toml, [a.with_pose(ScannerPose(3.0, 4.0, 0.0), "toml"), b])
    info = json.loads(run(str(path), "--json", "--scanners", str(toml), "--topic", "/scan_1",
                          "--topic", "/scan_0"))
    assert [s["topic"] for s in info["scanners"]] == ["/scan_1", "/scan_0"]
    assert info["scanners"][1]["pose"]["x"] == 3.0
    assert {s["pose_source"] for s in info["scanners"]} == {"toml"}


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_folder_merges_topics_in_stamp_order(tmp_path: Path, storage: str) -> None:
    # receive order differs from stamp order across topics (b's latency is 30 ms)
    msgs = []
    for i in range(10):
        msgs.append(("/a", S + i * S // 10, {}))
        msgs.append(("/b", S + i * S // 10 - S // 20, {}))
    tf = [("world", "a_link", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
          ("world", "b_link", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))]
    path = write_raw_ros2(tmp_path / "bag", msgs, storage=storage, tf=tf)
    with open_recording(path) as rec:
        assert rec.storage == f"ros2-{storage}"
        stamps = [s.stamp_ns for s in rec.scans()]
        assert stamps == sorted(stamps) and len(stamps) == 20
        assert rec.reordered == {"/a": 0, "/b": 0}
    info = json.loads(run(str(path), "--json"))
    assert [s["scans"] for s in info["scanners"]] == [10, 10]


def test_info_reports_duplicates_and_reordering(tmp_path: Path) -> None:
    stamps = [10 * S, 11 * S, 11 * S - S // 10, 12 * S, 12 * S, 13 * S]
    path = write_raw_ros2(tmp_path / "bag", [("/scan_0", t, {}) for t in stamps])
    (s,) = json.loads(run(str(path), "--json"))["scanners"]
    assert (s["scans"], s["duplicates_dropped"], s["reordered"], s["messages"]) == (5, 1, 1, 6)
