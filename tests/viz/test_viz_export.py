"""`crowdscan export`: LaserScans, /tf_static and MarkerArrays in a ROS2 mcap, read back."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan.errors import InputError
from crowdscan.export import TRACKS_TOPIC, export_mcap
from crowdscan.io.bagwrite import write_recording
from crowdscan.io.results import TrackTable, write_tracks_csv
from crowdscan.types import NS_PER_S, Scan, Scanner, ScannerPose

T0 = 1_700_000_000 * NS_PER_S
N_SCANS = 12  # per scanner, 10 Hz


def _scanners() -> list[Scanner]:
    return [Scanner(f"/scan_{k}", f"laser_{k}", -math.pi / 2, math.radians(1.0), 181, 0.05,
                    20.0, ScannerPose(5.0 * k, 0.0, k * math.pi / 2), 0.1)
            for k in range(2)]


@pytest.fixture(scope="module")
def case(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, TrackTable]:
    d = tmp_path_factory.mktemp("export")
    scanners = _scanners()
    scans = []
    for i in range(N_SCANS):
        for k, s in enumerate(scanners):
            # scanner 1 is 20 ms behind scanner 0 (unsynchronised)
            stamp = T0 + i * NS_PER_S // 10 + k * 20_000_000
            scans.append(Scan(s, stamp, np.full(181, 4.0 + k), i))
    rec = d / "rec.mcap"
    write_recording(rec, scanners, scans)
    # two tracks on frames 2..9 (the frame stamp is the newest scan, scanner 1's)
    stamps = np.repeat(T0 + np.arange(2, 10) * NS_PER_S // 10 + 20_000_000, 2)
    ids = np.tile([4, 7], 8)
    table = TrackTable(stamps, ids, np.where(ids == 4, 1.0, 2.0), np.linspace(0, 1, 16),
                       np.full(16, 0.5), np.zeros(16), np.full(16, 0.9))
    res = d / "results"
    write_tracks_csv(res / "tracks.csv", table)
    return rec, res, table


def _read_back(path: Path) -> dict[str, list[object]]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out: dict[str, list[object]] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        for conn, _t, raw in reader.messages():
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out


def test_export_reads_back_with_expected_counts(case: tuple[Path, Path, TrackTable],
                                                tmp_path: Path) -> None:
    rec, res, _ = case
    out = tmp_path / "viz.mcap"
    summary = export_mcap(res, rec, out)
    msgs = _read_back(out)
    assert len(msgs["/scan_0"]) == N_SCANS and len(msgs["/scan_1"]) == N_SCANS
    assert len(msgs["/tf_static"]) == 1
    tf = msgs["/tf_static"][0]
    assert [t.child_frame_id for t in tf.transforms] == ["laser_0", "laser_1"]  # type: ignore[attr-defined]
    assert math.isclose(tf.transforms[1].transform.translation.x, 5.0)  # type: ignore[attr-defined]
    arrays = msgs[TRACKS_TOPIC]
    assert len(arrays) == N_SCANS == summary.frames  # one MarkerArray per frame
    assert summary.messages == {"/scan_0": N_SCANS, "/scan_1": N_SCANS, "/tf_static": 1,
                                TRACKS_TOPIC: N_SCANS}
    sizes = [len(a.markers) for a in arrays]  # type: ignore[attr-defined]
    # DELETEALL + (cylinder, arrow, label) per track on frames 2..9, only DELETEALL elsewhere
    assert sizes == [1, 1] + [7] * 8 + [1, 1]
    third = arrays[2].markers  # type: ignore[attr-defined]
    assert third[0].action == 3
    labels = sorted(m.text for m in third if m.ns == "label")
    assert labels == ["4", "7"]
    arrow = next(m for m in third if m.ns == "velocity" and m.id == 4)
    assert math.isclose(arrow.points[1].x - arrow.points[0].x, 0.5)
    body = next(m for m in third if m.ns == "body" and m.id == 7)
    assert (body.type, body.pose.position.x) == (3, 2.0)
    assert body.header.frame_id == "world"
    # the scans are the recording's
    assert np.allclose(msgs["/scan_1"][0].ranges, 5.0)  # type: ignore[attr-defined]


def test_missing_results(case: tuple[Path, Path, TrackTable], tmp_path: Path) -> None:
    rec, _res, _ = case
    with pytest.raises(InputError, match="results folder does not exist"):
        export_mcap(tmp_path / "nope", rec, tmp_path / "o.mcap")
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "counts.csv").write_text("time,scanner,count\n")
    with pytest.raises(InputError, match=r"no tracks\.csv \(it holds: counts\.csv\)"):
        export_mcap(tmp_path / "empty", rec, tmp_path / "o.mcap")


def test_recording_that_does_not_match(case: tuple[Path, Path, TrackTable],
                                       tmp_path: Path) -> None:
    rec, _res, table = case
    shifted = TrackTable(table.stamp_ns + 100 * NS_PER_S, table.track_id, table.x, table.y,
                         table.vx, table.vy, table.existence)
    write_tracks_csv(tmp_path / "r" / "tracks.csv", shifted)
    out = tmp_path / "o.mcap"
    with pytest.raises(InputError, match="does not match recording"):
        export_mcap(tmp_path / "r", rec, out)
    assert not out.exists() and list(tmp_path.glob(".o.mcap*")) == []


def test_results_of_another_frame_timing(case: tuple[Path, Path, TrackTable],
                                         tmp_path: Path) -> None:
    rec, _res, table = case
    # same span, but not this recording's frame stamps (1 ms off): another recording
    off = TrackTable(table.stamp_ns + 1_000_000, table.track_id, table.x, table.y,
                     table.vx, table.vy, table.existence)
    write_tracks_csv(tmp_path / "r" / "tracks.csv", off)
    with pytest.raises(InputError, match=r"only 0 % of its times in the recording's span are "
                                         r"the recording's frame times"):
        export_mcap(tmp_path / "r", rec, tmp_path / "o.mcap")


def test_unwritable_output(case: tuple[Path, Path, TrackTable], tmp_path: Path) -> None:
    rec, res, _ = case
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="cannot write"):
        export_mcap(res, rec, tmp_path / "file" / "o.mcap")


def test_cli_export_and_one_line_errors(case: tuple[Path, Path, TrackTable],
                                        tmp_path: Path) -> None:
    from crowdscan.cli import main

    rec, res, _ = case
    runner = CliRunner()
    out = tmp_path / "cli.mcap"
    ok = runner.invoke(main, ["export", str(res), str(rec), "--mcap", str(out)])
    assert ok.exit_code == 0, ok.output
    assert out.is_file() and "MarkerArray" in ok.output
    bad = runner.invoke(main, ["export", str(tmp_path / "none"), str(rec), "--mcap", str(out)])
    assert bad.exit_code == 2
    assert bad.output.strip().count("\n") == 0
    assert bad.output.startswith("crowdscan: error: ") and "results folder" in bad.output
