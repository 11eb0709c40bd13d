"""Output folder: determinism, read-back through the recording reader, gt.csv, truth.npz."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdscan.errors import InputError
from crowdscan.io.groundtruth import GroundTruthTable, read_gt_csv, write_gt_csv
from crowdscan.io.rosbag import open_recording
from crowdscan.simulation import Simulation, load_scene, simulate, write_simulation
from crowdscan.simulation.writer import read_truth

FILES = ("recording.mcap", "scanners.toml", "gt.csv", "scene.toml", "truth.npz")


@pytest.fixture(scope="module")
def lab_sim() -> Simulation:
    return simulate("lab", duration=4.0, seed=11)


@pytest.fixture(scope="module")
def corridor_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Simulation, Path]:
    sim = simulate("corridor", duration=1.5, seed=5, people=6)
    out = tmp_path_factory.mktemp("corridor")
    write_simulation(sim, out)
    return sim, out


def test_same_seed_gives_byte_identical_folder(tmp_path: Path) -> None:
    for name in ("a", "b"):
        write_simulation(simulate("lab", duration=2.0, seed=3), tmp_path / name)
    for f in FILES:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    write_simulation(simulate("lab", duration=2.0, seed=4), tmp_path / "c")
    assert (tmp_path / "a" / "gt.csv").read_bytes() != (tmp_path / "c" / "gt.csv").read_bytes()


def test_recording_reads_back_with_true_poses(corridor_dir: tuple[Simulation, Path]) -> None:
    sim, out = corridor_dir
    rec = open_recording(out / "recording.mcap")
    try:
        assert [s.name for s in rec.scanners] == [s.name for s in sim.scanners]
        for got, want in zip(rec.scanners, sim.scanners, strict=True):
            assert got.pose.x == pytest.approx(want.pose.x, abs=1e-9)
            assert got.pose.y == pytest.approx(want.pose.y, abs=1e-9)
            assert got.pose.yaw == pytest.approx(want.pose.yaw, abs=1e-9)
            assert got.n_beams == want.n_beams
            assert got.angle_increment == pytest.approx(want.angle_increment, rel=1e-6)
        scans = list(rec.scans())
    finally:
        rec.close()
    assert len(scans) == len(sim.scans)
    for a, b in zip(scans, sim.scans, strict=True):
        assert a.stamp_ns == b.stamp_ns and a.scanner.name == b.scanner.name
        np.testing.assert_array_equal(a.ranges, b.ranges)   # float32-exact, NaN/Inf kept
    rec2 = open_recording(out / "recording.mcap", scanners_toml=out / "scanners.toml")
    try:
        assert rec2.scanners[1].pose.yaw == pytest.approx(sim.scanners[1].pose.yaw)
    finally:
        rec2.close()


def test_gt_frames_are_the_readers_frames(corridor_dir: tuple[Simulation, Path]) -> None:
    from crowdscan.io.frames import assemble_frames

    sim, out = corridor_dir
    gt = read_gt_csv(out / "gt.csv")
    rec = open_recording(out / "recording.mcap")
    try:
        frame_times = [f.stamp_ns / 1e9 for f in assemble_frames(rec.scans(), rec.scanners)]
    finally:
        rec.close()
    np.testing.assert_allclose(gt.frame_times, frame_times, atol=1e-9)
    assert len(gt) == len(sim.gt)
    np.testing.assert_array_equal(gt.hits_per_scanner, sim.gt.hits_per_scanner)


def test_hits_agree_with_truth_and_ranges(lab_sim: Simulation, tmp_path: Path) -> None:
    sim = lab_sim
    for scan, hit in zip(sim.scans, sim.hit_id, strict=True):
        assert ((hit == -2) == ~np.isfinite(scan.ranges)).all()
    # gt hits per scanner = the returns on that person in that frame's scan
    rows = {(round(t, 9), int(p)): i for i, (t, p) in
            enumerate(zip(sim.gt.time.tolist(), sim.gt.person_id.tolist(), strict=True))}
    for f in sim.frames[:20]:
        t = max(sim.scans[i].stamp_ns for i in f if i >= 0) / 1e9
        for k, i in enumerate(f.tolist()):
            if i < 0:
                continue
            ids, counts = np.unique(sim.hit_id[i][sim.hit_id[i] >= 0], return_counts=True)
            for pid, c in zip(ids.tolist(), counts.tolist(), strict=True):
                assert sim.gt.hits_per_scanner[rows[(round(t, 9), pid)], k] == c
    assert sim.gt.hits.sum() > 0
    write_simulation(sim, tmp_path)
    truth = read_truth(tmp_path / "truth.npz")
    assert truth["hit_id_0"].dtype == np.int16
    mine = np.stack([h for h, s in zip(sim.hit_id, sim.scanner_index, strict=True) if s == 0])
    np.testing.assert_array_equal(truth["hit_id_0"], mine)
    assert truth["scanner_names"].tolist() == ["/scan_0", "/scan_1"]
    assert truth["frames"].shape == (len(sim.frames), 2)
    # the scene file reloads into the same scene
    again = load_scene(tmp_path / "scene.toml")
    assert again.to_dict() == sim.scene.to_dict()


def test_bodies_mode_is_arcs_legs_mode_is_pairs(lab_sim: Simulation,
                                                corridor_dir: tuple[Simulation, Path]) -> None:
    assert lab_sim.mode == "bodies" and lab_sim.gt.left is None
    sim, _ = corridor_dir
    assert sim.mode == "legs" and sim.gt.left is not None and sim.gt.right is not None
    gap = np.hypot(*(sim.gt.left - sim.gt.right).T)
    assert 0.1 < np.median(gap) < 0.9
    centre = 0.5 * (sim.gt.left + sim.gt.right)
    assert np.hypot(centre[:, 0] - sim.gt.x, centre[:, 1] - sim.gt.y).max() < 0.5


def test_gt_csv_round_trip_and_minimal_columns(lab_sim: Simulation, tmp_path: Path) -> None:
    p = tmp_path / "gt.csv"
    write_gt_csv(p, lab_sim.gt)
    back = read_gt_csv(p)
    np.testing.assert_allclose(back.time, lab_sim.gt.time, atol=1e-9)
    np.testing.assert_array_equal(back.person_id, lab_sim.gt.person_id)
    np.testing.assert_allclose(back.x, lab_sim.gt.x, atol=1e-6)
    np.testing.assert_allclose(back.vy, lab_sim.gt.vy, atol=1e-6)
    np.testing.assert_array_equal(back.hits_per_scanner, lab_sim.gt.hits_per_scanner)
    assert back.left is None
    header = p.read_text().splitlines()[0]
    assert header == "time,person_id,x,y,vx,vy,hits,hits_0,hits_1"
    q = tmp_path / "min.csv"
    q.write_text("person_id,time,x,y\n2,0.5,1,1\n1,0.5,2,2\n1,0.25,3,3\n")
    m = read_gt_csv(q)
    assert m.person_id.tolist() == [1, 1, 2] and (m.hits == 0).all() and m.left is None
    assert [(t, s.stop - s.start) for t, s in m.frames()] == [(0.25, 1), (0.5, 2)]
    assert len(list(m.ground_truth())) == 2


def test_gt_csv_with_feet_round_trip(corridor_dir: tuple[Simulation, Path]) -> None:
    sim, out = corridor_dir
    back = read_gt_csv(out / "gt.csv")
    assert back.left is not None and sim.gt.left is not None
    np.testing.assert_allclose(back.left, sim.gt.left, atol=1e-6)
    assert isinstance(back, GroundTruthTable)
    assert back.scanner_names == ("/scan_0", "/scan_1")


@pytest.mark.parametrize(("text", "match"), [
    ("time,person_id,x\n0,1,2\n", r"missing column 'y'"),
    ("time,person_id,x,y\n0,1,2,nan\n", r"line 2: y is nan"),
    ("time,person_id,x,y\n0,1,2\n", r"line 2: 3 fields"),
    ("time,person_id,x,y\n0,1,a,2\n", r"line 2: not a number"),
    ("", r"empty file"),
])
def test_bad_gt_csv(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "gt.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=match):
        read_gt_csv(p)


def test_empty_crowd_writes_a_complete_folder(tmp_path: Path) -> None:
    from crowdscan.io.groundtruth import read_gt_csv
    from crowdscan.simulation import simulate, write_simulation

    sim = simulate("crowd", duration=1.0, seed=0, people=0)
    write_simulation(sim, tmp_path / "empty")
    gt = read_gt_csv(tmp_path / "empty" / "gt.csv")
    assert len(gt) == 0 and list(gt.frames()) == []
    assert (tmp_path / "empty" / "recording.mcap").stat().st_size > 0
