"""crowdscan on recordings it has never seen: other drivers' conventions, other formats.

Recordings come from ``robust_gen`` (its own ray caster, written by rosbags' writers,
not by crowdscan): a ROS1 ``.bag`` with three unsynchronised scanners of different
models (Hokuyo UTM-30LX 1081 beams / 40 Hz with NaN, ±Inf and ≥ range_max values and
intensities; SICK TiM 811 beams / 15 Hz writing 0.0 for no return, negative
``angle_increment``; a 541-beam 10 Hz scanner writing exactly ``range_max``), poses in
ROS1 ``/tf_static`` as a world → base_link → laser chain, frame ids with leading
slashes, topics ``/front/scan`` …, an epoch clock; ROS2 sqlite3 and mcap folders of the
same scans; a body-height recording for the bodies mode.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner
from robust_gen import (
    Generated,
    Spec,
    World,
    generate,
    gt_at_frames,
    hokuyo,
    loop_people,
    sick_tim,
    standard_people,
)

from crowdscan.cli import main
from crowdscan.io.rosbag import open_recording

EPOCH = 1.7e9
LEARN = 3.0  # background learning time for the short recordings, seconds


def three_scanners() -> list[Spec]:
    """Hokuyo (quirky values, intensities), SICK TiM (negative increment), a 10 Hz 180°."""
    return [
        hokuyo("/front/scan", "/laser_front", (0.3, 0.3, math.pi / 4), phase_s=0.003,
               special=True, intensities=True),
        sick_tim("/rear/scan", "/laser_rear", (11.7, 9.7, -3 * math.pi / 4), phase_s=0.031,
                 negative=True),
        Spec("/side/scan", "laser_side", 541, 180.0, 10.0, (0.3, 9.7, -math.pi / 4 - 0.2),
             phase_s=0.05, range_max=20.0, no_return=20.0),
    ]


def cli(*args: str, code: int = 0) -> str:
    res = CliRunner().invoke(main, list(args))
    assert res.exit_code == code, (res.output, res.exception)
    return res.output


def config(root: Path) -> Path:
    """A configuration with a short learning time (the recordings last seconds)."""
    path = root / "short.toml"
    path.write_text(f"[background.reference]\nlearn_time = {LEARN}\n")
    return path


def read_csv(path: Path) -> np.ndarray[Any, Any]:
    return np.atleast_1d(np.genfromtxt(path, delimiter=",", names=True, dtype=None,
                                       encoding="utf-8"))


@pytest.fixture(scope="module")
def legs(tmp_path_factory: pytest.TempPathFactory) -> tuple[World, Generated, Path]:
    """An 8 s ROS1 leg-height recording of three scanners and four walkers, epoch clock."""
    root = tmp_path_factory.mktemp("robust_legs")
    world = World(three_scanners(), standard_people(4), duration=8.0, start_s=EPOCH, seed=1)
    gen = generate(world, root / "rec", fmt="ros1")
    gt_at_frames(world, gen)
    return world, gen, config(root)


@pytest.fixture(scope="module")
def bodies(tmp_path_factory: pytest.TempPathFactory) -> tuple[World, Generated, Path]:
    """An 8 s ROS2 mcap body-height recording: two scanners at 12.5 and 15 Hz."""
    root = tmp_path_factory.mktemp("robust_bodies")
    specs = [Spec("/lidar_a/scan", "lidar_a", 441, 110.0, 12.5, (0.2, 0.2, math.radians(38)),
                  phase_s=0.01, range_max=20.0),
             Spec("/lidar_b/scan", "lidar_b", 541, 270.0, 15.0, (11.8, 9.8, -2.4),
                  phase_s=0.037, no_return=0.0, range_max=25.0, negative=True)]
    world = World(specs, standard_people(3), duration=8.0, mode="bodies", start_s=0.0,
                  seed=2)
    gen = generate(world, root / "rec", fmt="mcap")
    gt_at_frames(world, gen)
    return world, gen, config(root)


# --------------------------------------------------------------------- reading


def test_info_reads_foreign_ros1(legs: tuple[World, Generated, Path]) -> None:
    world, gen, _ = legs
    info = json.loads(cli("info", str(gen.path), "--json"))
    assert info["storage"] == "ros1"
    by = {s["topic"]: s for s in info["scanners"]}
    assert sorted(by) == ["/front/scan", "/rear/scan", "/side/scan"]
    for spec in world.specs:
        s = by[spec.topic]
        assert s["frame_id"] == spec.frame_id.lstrip("/")
        assert s["beams"] == spec.n_beams
        assert s["increment_sign"] in ("-", -1) if spec.negative else s["increment_sign"] in (
            "+", 1)
        assert s["rate_hz"] == pytest.approx(spec.rate_hz, rel=0.01)
        assert s["fov_deg"] == pytest.approx(spec.fov_deg, abs=0.01)
        assert s["scans"] == gen.n_scans[spec.topic]
        assert s["pose_source"] == "tf_static"
        # the tf chain world → base_link → laser composed back to the true pose
        assert s["pose"]["x"] == pytest.approx(spec.pose[0], abs=1e-5)
        assert s["pose"]["y"] == pytest.approx(spec.pose[1], abs=1e-5)
        assert s["pose"]["yaw"] == pytest.approx(spec.pose[2], abs=1e-5)
        assert s["first_time"] == pytest.approx(gen.stamps[spec.topic][0], abs=1e-6)


def test_rep117_values_from_foreign_drivers(legs: tuple[World, Generated, Path]) -> None:
    _, gen, _ = legs
    with open_recording(gen.path) as rec:
        seen = {s.name: 0 for s in rec.scanners}
        for scan in rec.scans():
            r, sc = scan.ranges, scan.scanner
            fin = r[np.isfinite(r)]
            # finite = a return inside [range_min, range_max); nothing else is finite
            assert fin.size and fin.min() >= sc.range_min and fin.max() < sc.range_max
            assert not np.isneginf(r).any()
            if sc.name == "/front/scan":  # 16 NaN/−inf → NaN, 24 ≥ range_max → +inf
                assert np.isnan(r).sum() >= 16 and np.isposinf(r).sum() >= 24
            seen[sc.name] += 1
            assert scan.stamp_ns / 1e9 > EPOCH
    assert seen == gen.n_scans
    # the negative increment is kept: the angles descend
    rear = next(s for s in rec.scanners if s.name == "/rear/scan")
    assert rear.angle_increment < 0 and rear.n_beams == 811


@pytest.mark.parametrize("fmt", ["sqlite3", "mcap"])
def test_ros2_folders_read_the_same_scans(tmp_path: Path, fmt: str) -> None:
    """ROS1 bag, ROS2 sqlite3 and mcap folders of one world give identical scans."""
    world = World(three_scanners()[:2], standard_people(2), duration=1.0, start_s=EPOCH)
    a = generate(world, tmp_path / "ros1", fmt="ros1")
    b = generate(world, tmp_path / fmt, fmt=fmt)
    with open_recording(a.path) as ra, open_recording(b.path) as rb:
        assert rb.storage == f"ros2-{fmt}"
        np.testing.assert_allclose([(s.pose.x, s.pose.y, s.pose.yaw) for s in ra.scanners],
                                   [(s.pose.x, s.pose.y, s.pose.yaw) for s in rb.scanners],
                                   atol=1e-12)
        sa, sb = list(ra.scans()), list(rb.scans())
    assert len(sa) == len(sb) == sum(a.n_scans.values())
    for x, y in zip(sa, sb, strict=True):
        assert (x.scanner.name, x.stamp_ns, x.index) == (y.scanner.name, y.stamp_ns, y.index)
        np.testing.assert_array_equal(x.ranges, y.ranges)


def test_changed_frame_id_is_a_one_line_error(tmp_path: Path) -> None:
    world = World([hokuyo("/scan", "laser", (0.3, 0.3, 0.7))], standard_people(1),
                  duration=1.0)
    gen = generate(world, tmp_path, fmt="mcap", tf="flat", frame_change_at=7)
    res = CliRunner().invoke(main, ["info", str(gen.path)])
    assert res.exit_code == 2
    line = res.output.strip()
    assert "\n" not in line and "Traceback" not in res.output
    assert "topic /scan" in line and "scan 7" in line and "laser_moved" in line


def test_several_scanners_without_poses_is_a_one_line_error(tmp_path: Path) -> None:
    world = World(three_scanners()[:2], standard_people(1), duration=1.0)
    gen = generate(world, tmp_path, fmt="sqlite3", tf="none")
    res = CliRunner().invoke(main, ["track", str(gen.path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and res.output.count("\n") == 1
    assert "crowdscan: error:" in res.output and "/front/scan" in res.output
    assert not (tmp_path / "o" / "tracks.csv").exists()
    # with a poses file the same recording runs
    cli("track", str(gen.path), "--out", str(tmp_path / "o"), "--scanners",
        str(gen.scanners_toml), "--config", str(config(tmp_path)))
    assert (tmp_path / "o" / "tracks.csv").exists()


# --------------------------------------------------------------------- commands


def _check_times(times: np.ndarray[Any, Any], gen: Generated) -> None:
    lo = min(float(s[0]) for s in gen.stamps.values())
    hi = max(float(s[-1]) for s in gen.stamps.values())
    assert times.size and np.isfinite(times).all()
    # the background is learned from the whole recording first: output from its start on
    assert times.min() >= lo - 1e-6 and times.max() <= hi + 1e-6


def test_track_legs_on_foreign_ros1(legs: tuple[World, Generated, Path],
                                    tmp_path: Path) -> None:
    _, gen, cfg = legs
    for assoc in ("rbmcdaf", "independent"):
        out = tmp_path / assoc
        cli("track", str(gen.path), "--out", str(out), "--config", str(cfg),
            "--association", assoc)
        t = read_csv(out / "tracks.csv")
        _check_times(t["time"], gen)
        for col in ("x", "y", "vx", "vy", "existence"):
            assert np.isfinite(t[col]).all()
        assert (t["x"] > -0.5).all() and (t["x"] < 12.5).all()  # inside the room
        rep = json.loads(cli("evaluate", str(out / "tracks.csv"), str(gen.gt_csv),
                             "--start", str(LEARN + 0.5), "--json"))
        # measured 0.74 / 0.80 (rbmcdaf / independent) on this seed
        assert rep["mota"] >= 0.5, rep
        assert rep["idf1"] >= 0.5, rep


def test_detect_both_detectors_on_foreign_ros1(legs: tuple[World, Generated, Path],
                                               tmp_path: Path) -> None:
    _, gen, cfg = legs
    for det in ("accumulation", "clustering"):
        out = tmp_path / det
        cli("detect", str(gen.path), "--out", str(out), "--detector", det, "--config",
            str(cfg))
        d = read_csv(out / "detections.csv")
        _check_times(d["time"], gen)
        assert np.isfinite(d["x"]).all() and np.isfinite(d["intensity"]).all()
        rep = json.loads(cli("evaluate-detection", str(out / "detections.csv"),
                             str(gen.gt_csv), "--scanners", str(gen.scanners_toml),
                             "--every", "5", "--start", str(LEARN + 0.5), "--json"))
        assert rep["situation"]["I"]["ratio_mean"] >= 0.9, rep["situation"]


def test_count_rows_per_scanner_on_foreign_ros1(legs: tuple[World, Generated, Path],
                                                tmp_path: Path) -> None:
    _, gen, cfg = legs
    cli("count", str(gen.path), "--out", str(tmp_path), "--config", str(cfg))
    c = read_csv(tmp_path / "counts.csv")
    with open_recording(gen.path) as rec:
        n_frames = sum(1 for _ in rec.frames())
    for topic, stamps in gen.stamps.items():
        rows = c[c["scanner"] == topic]
        assert len(rows) == gen.n_scans[topic]
        # a per-scanner row carries that scan's own stamp (recording clock)
        np.testing.assert_allclose(rows["time"], stamps, atol=2e-6, rtol=0)
    assert (c["scanner"] == "fused").sum() == n_frames
    assert np.isfinite(c["count"]).all() and (c["count"] >= 0).all()
    assert c["count"].max() <= 20


def test_foreground_both_methods(legs: tuple[World, Generated, Path], tmp_path: Path) -> None:
    _, gen, _ = legs
    cfg = tmp_path / "fg.toml"
    cfg.write_text("[background.occupancy]\nlearn_time = 3.0\ntime_to_static = 3.0\n")
    cli("foreground", str(gen.path), "--out", str(tmp_path / "occ"), "--method", "occupancy",
        "--config", str(cfg))
    cli("foreground", str(gen.path), "--out", str(tmp_path / "ref"), "--config",
        str(config(tmp_path)))
    gt = read_csv(gen.gt_csv)
    for m in ("occ", "ref"):
        with np.load(tmp_path / m / "foreground.npz") as z:
            arrays = {k: z[k] for k in z.files}
        floats = [a for a in arrays.values() if a.dtype.kind == "f"]
        assert floats and all(np.isfinite(a).all() for a in floats)
        # after learning, the foreground is the walkers: the share of points within
        # 0.5 m of a person at the frame's time
        near, total = 0, 0
        off, xy, stamps = arrays["offsets"], arrays["xy"], arrays["frame_stamp_ns"] / 1e9
        for k, t in enumerate(stamps):
            if t - stamps[0] < LEARN + 0.5 or off[k] == off[k + 1]:
                continue
            at = gt[np.abs(gt["time"] - t) < 1e-3]
            if not len(at):
                continue
            pts = xy[off[k]:off[k + 1]]
            d = np.hypot(pts[:, None, 0] - at["x"][None], pts[:, None, 1] - at["y"][None])
            near += int((d.min(axis=1) < 0.5).sum())
            total += len(pts)
        # measured: 97.5 % of ≈ 5,930 points, both methods
        assert total > 5000 and near / total > 0.96, (m, near, total)


def test_register_recovers_perturbed_poses(legs: tuple[World, Generated, Path],
                                           tmp_path: Path) -> None:
    world, gen, _ = legs
    init = tmp_path / "init.toml"
    init.write_text('fixed_frame = "world"\n' + "".join(
        f'[[scanner]]\ntopic = "{s.topic}"\nx = {s.pose[0] + 0.15 * (k > 0)}\n'
        f'y = {s.pose[1] - 0.1 * (k > 0)}\nyaw = {s.pose[2] + 0.04 * (k > 0)}\n'
        for k, s in enumerate(world.specs)))
    out = tmp_path / "registered.toml"
    cli("register", str(gen.path), "--initial", str(init), "--out", str(out), "--scans", "100")
    got = {s["topic"]: s for s in tomllib.loads(out.read_text())["scanner"]}
    for s in world.specs:
        g = got[s.topic]
        assert math.hypot(g["x"] - s.pose[0], g["y"] - s.pose[1]) < 0.03, (s.topic, g)
        assert abs(g["yaw"] - s.pose[2]) < math.radians(0.3), (s.topic, g)


def test_bodies_count_and_track_on_foreign_mcap(bodies: tuple[World, Generated, Path],
                                                tmp_path: Path) -> None:
    _, gen, cfg = bodies
    cli("count", str(gen.path), "--out", str(tmp_path / "c"), "--config", str(cfg))
    c = read_csv(tmp_path / "c" / "counts.csv")
    for topic in gen.stamps:
        assert (c["scanner"] == topic).sum() == gen.n_scans[topic]
    rep = json.loads(cli("evaluate-count", str(tmp_path / "c" / "counts.csv"),
                         str(gen.gt_csv), "--scanners", str(gen.scanners_toml), "--start",
                         str(LEARN + 0.5), "--json"))
    fused = rep["fused"] if "fused" in rep else rep["scanners"]["fused"]
    assert fused["mean_abs"] <= 0.6, rep
    cli("track", str(gen.path), "--out", str(tmp_path / "t"), "--mode", "bodies",
        "--config", str(cfg))
    t = read_csv(tmp_path / "t" / "tracks.csv")
    _check_times(t["time"], gen)
    ev = json.loads(cli("evaluate", str(tmp_path / "t" / "tracks.csv"), str(gen.gt_csv),
                        "--start", str(LEARN + 0.5), "--json"))
    assert ev["mota"] >= 0.5, ev


def test_epoch_and_zero_clocks_give_the_same_detections(tmp_path: Path) -> None:
    """The same scans stamped from 0 s or from 1.7e9 s: the same detections, shifted."""
    outs = []
    for start in (0.0, EPOCH):
        world = World(three_scanners()[:2], standard_people(3), duration=5.0, start_s=start,
                      seed=5)
        gen = generate(world, tmp_path / f"c{start:.0f}", fmt="ros1")
        out = tmp_path / f"d{start:.0f}"
        cli("detect", str(gen.path), "--out", str(out), "--config", str(config(tmp_path)))
        outs.append(read_csv(out / "detections.csv"))
    a, b = outs
    assert len(a) == len(b) > 50
    np.testing.assert_allclose(b["time"] - EPOCH, a["time"], atol=1e-6)
    np.testing.assert_allclose(a["x"], b["x"], atol=1e-9)
    np.testing.assert_array_equal(a["new"], b["new"])


def test_pointcloud_to_laserscan_defaults(tmp_path: Path) -> None:
    """range_max = +inf and range_min = 0 (pointcloud_to_laserscan's defaults) run."""
    from crowdscan.io.rosbag import RANGE_MAX_CAP

    spec = Spec("/scan", "laser", 721, 270.0, 25.0, (0.3, 0.3, math.pi / 4),
                range_min=0.0, range_max=math.inf)
    world = World([spec], standard_people(2), duration=6.0)
    gen = generate(world, tmp_path / "rec", fmt="mcap", tf="none")
    with open_recording(gen.path) as rec:
        assert rec.scanners[0].range_max == RANGE_MAX_CAP
        scans = list(rec.scans())
    assert all(np.isfinite(s.ranges).sum() > 600 for s in scans)  # the room's walls
    cli("track", str(gen.path), "--out", str(tmp_path / "t"), "--config",
        str(config(tmp_path)))
    t = read_csv(tmp_path / "t" / "tracks.csv")
    assert len(t) > 0 and np.isfinite(t["x"]).all()
    # no /tf: the tracks are in the scanner's frame; with its pose they meet the truth
    cli("track", str(gen.path), "--out", str(tmp_path / "w"), "--config",
        str(config(tmp_path)), "--scanners", str(gen.scanners_toml))
    rep = json.loads(cli("evaluate", str(tmp_path / "w" / "tracks.csv"), str(gen.gt_csv),
                         "--start", str(LEARN + 0.5), "--json"))
    assert rep["mota"] > 0.97 and rep["idf1"] > 0.97, rep   # measured: 1.0 / 1.0


def test_changed_beam_geometry_is_a_one_line_error(tmp_path: Path) -> None:
    """A topic whose angle_increment changes mid-recording (e.g. two drivers on one topic)."""
    from rosbags.rosbag2 import Writer as Ros2Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    with Ros2Writer(tmp_path / "bag", version=9) as w:
        conn = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        for i in range(6):
            inc = 0.01 if i < 4 else 0.0125
            msg = T["sensor_msgs/msg/LaserScan"](
                header=T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=100 + i, nanosec=0),
                    frame_id="laser"),
                angle_min=-0.5, angle_max=-0.5 + 99 * inc, angle_increment=inc,
                time_increment=0.0, scan_time=0.1, range_min=0.1, range_max=10.0,
                ranges=np.full(100, 2.0, np.float32), intensities=np.zeros(0, np.float32))
            w.write(conn, (100 + i) * 10**9,
                    store.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
    res = CliRunner().invoke(main, ["info", str(tmp_path / "bag")])
    assert res.exit_code == 2 and res.output.count("\n") == 1
    assert "topic /scan" in res.output and "scan 4" in res.output
    assert "0.0125" in res.output


@pytest.mark.parametrize(("offset", "ok"), [(0.3, True), (2.0, False), (-EPOCH, False)])
def test_unsynchronised_scanner_clocks(tmp_path: Path, offset: float, ok: bool) -> None:
    """A driver stamping with its own clock (headers off the recorder's receive times)."""
    specs = three_scanners()[:2]
    specs[1].clock_offset_s = offset
    world = World(specs, standard_people(1), duration=1.0, start_s=EPOCH)
    gen = generate(world, tmp_path, fmt="ros1")
    res = CliRunner().invoke(main, ["info", str(gen.path), "--json"])
    if ok:  # transport latency is not a clock error
        assert res.exit_code == 0, res.output
        return
    assert res.exit_code == 2 and res.output.count("\n") == 1
    assert "/rear/scan" in res.output and "not synchronised" in res.output


def test_zero_is_invalid_even_when_range_min_is_zero() -> None:
    from crowdscan.io.rosbag import normalize_ranges

    r = normalize_ranges(np.array([0.0, 0.5, -1.0, -np.inf, np.inf, np.nan, 999.0, 1000.0],
                                  np.float32), 0.0, 1000.0)
    np.testing.assert_array_equal(r, [np.nan, 0.5, np.nan, np.nan, np.inf, np.nan, 999.0,
                                      np.inf])


def test_window_of_one_nominal_period_on_a_jittery_10hz_scanner() -> None:
    """window = 0.1 s on a '10 Hz' scanner whose stamps measure 0.10003 s is one frame."""
    from crowdscan.legs.accumulation import AccumulationParams, Accumulator
    from crowdscan.types import Points

    acc = Accumulator(AccumulationParams(window=0.1))
    for k in range(8):
        xy = np.array([[1.0, 2.0]])
        acc.step(Points(xy, np.zeros(1, np.int64), np.zeros(1, np.int64)),
                 k * 100_030_000)
    assert acc.n_frames == 1


@pytest.mark.parametrize("tf", ["chain", "flat"])
def test_upside_down_scanner_from_tf_static(tmp_path: Path, tf: str) -> None:
    """A scanner mounted z-down (tf roll = π) sweeps clockwise: its returns land on the walls."""
    from crowdscan.geometry import polar_to_xy, transform_points

    spec = hokuyo("/scan", "laser", (0.3, 0.3, math.pi / 4), upside_down=True, noise=0.0)
    world = World([spec], [], duration=0.2)
    gen = generate(world, tmp_path, fmt="mcap", tf=tf)
    with open_recording(gen.path) as rec:
        sc = rec.scanners[0]
        assert sc.angle_increment < 0 and sc.pose.yaw == pytest.approx(math.pi / 4)
        scan = next(iter(rec.scans()))
    ok = np.isfinite(scan.ranges)
    xy = transform_points(sc.pose, polar_to_xy(scan.ranges[ok], sc.angles[ok]))
    # every return lies on a wall of the 12 × 10 m room or on a pillar
    x, y = xy[:, 0], xy[:, 1]
    d_wall = np.min(np.abs(np.stack([x, 12.0 - x, y, 10.0 - y])), axis=0)
    d_pillar = np.min([np.abs(np.hypot(x - px, y - py) - pr) for px, py, pr in world.boxes],
                      axis=0)
    assert np.minimum(d_wall, d_pillar).max() < 0.01


def test_scanner_dropouts(tmp_path: Path) -> None:
    """Both scanners drop out for a while (3 s and 1 s, overlapping): tracks go on."""
    specs = [hokuyo("/a/scan", "la", (0.3, 0.3, 0.78), gaps=((6.0, 9.0),)),
             sick_tim("/b/scan", "lb", (11.7, 9.7, -2.35), gaps=((7.0, 8.0),))]
    world = World(specs, loop_people(3), duration=12.0, start_s=EPOCH)
    gen = generate(world, tmp_path / "rec", fmt="ros1")
    gt_at_frames(world, gen)
    info = json.loads(cli("info", str(gen.path), "--json"))
    gaps = {s["topic"]: s["longest_gap_s"] for s in info["scanners"]}
    assert gaps["/a/scan"] == pytest.approx(3.0, abs=0.06)
    assert gaps["/b/scan"] == pytest.approx(1.0, abs=0.15)
    cfg = config(tmp_path)
    cli("track", str(gen.path), "--out", str(tmp_path / "t"), "--config", str(cfg))
    t = read_csv(tmp_path / "t" / "tracks.csv")
    _check_times(t["time"], gen)
    # the SICK alone keeps people tracked while the Hokuyo is out
    during = t[(t["time"] > EPOCH + 6.3) & (t["time"] < EPOCH + 6.9)]
    assert len(np.unique(during["time"])) > 5
    rep = json.loads(cli("evaluate", str(tmp_path / "t" / "tracks.csv"), str(gen.gt_csv),
                         "--start", str(LEARN + 0.5), "--json"))
    assert rep["mota"] >= 0.5, rep
    cli("count", str(gen.path), "--out", str(tmp_path / "c"), "--config", str(cfg))
    c = read_csv(tmp_path / "c" / "counts.csv")
    for topic in gen.stamps:
        assert (c["scanner"] == topic).sum() == gen.n_scans[topic]


@pytest.mark.parametrize("fmt", ["ros1", "mcap"])
def test_poses_from_tf_when_there_is_no_tf_static(tmp_path: Path, fmt: str) -> None:
    """Old ROS1 set-ups publish fixed mounts on /tf: the poses come from its start."""
    world = World(three_scanners(), standard_people(1), duration=1.0, start_s=EPOCH)
    gen = generate(world, tmp_path, fmt=fmt, tf="tf")
    info = json.loads(cli("info", str(gen.path), "--json"))
    assert "/tf_static" not in info["topics"]
    for spec, s in zip(world.specs, info["scanners"], strict=True):
        assert s["pose_source"] == "tf"
        assert (s["pose"]["x"], s["pose"]["y"]) == pytest.approx(spec.pose[:2], abs=1e-5)
        assert s["pose"]["yaw"] == pytest.approx(spec.pose[2], abs=1e-5)


@pytest.mark.parametrize(("fmt", "compression"), [("ros1", "bz2"), ("ros1", "lz4"),
                                                  ("mcap", "zstd-message"),
                                                  ("sqlite3", "zstd-file")])
def test_compressed_recordings_read_the_same_scans(tmp_path: Path, fmt: str,
                                                   compression: str) -> None:
    world = World(three_scanners()[:2], standard_people(2), duration=0.6, start_s=EPOCH)
    plain = generate(world, tmp_path / "plain", fmt=fmt)
    packed = generate(world, tmp_path / "packed", fmt=fmt, compression=compression)
    with open_recording(plain.path) as ra, open_recording(packed.path) as rb:
        sa, sb = list(ra.scans()), list(rb.scans())
    assert len(sa) == len(sb) == sum(plain.n_scans.values())
    for x, y in zip(sa, sb, strict=True):
        assert (x.scanner.name, x.stamp_ns) == (y.scanner.name, y.stamp_ns)
        np.testing.assert_array_equal(x.ranges, y.ranges)


def test_two_topics_with_one_frame_id(tmp_path: Path) -> None:
    """``/scan`` and a filtered copy share a frame id (and so one tf pose): both are read.

    Two *different* scanners left at a driver's default frame id cannot be told from
    this; give their poses with a scanners TOML file.
    """
    specs = three_scanners()[:2]
    specs[1].pose = specs[0].pose
    specs[0].frame_id = specs[1].frame_id = "laser"
    world = World(specs, standard_people(1), duration=0.5, start_s=EPOCH)
    gen = generate(world, tmp_path, fmt="ros1", tf="flat")
    info = json.loads(cli("info", str(gen.path), "--json"))
    poses = [(s["pose"]["x"], s["pose"]["y"], s["pose"]["yaw"]) for s in info["scanners"]]
    assert poses[0] == pytest.approx(poses[1]) and info["scanners"][0]["frame_id"] == "laser"
