"""End to end: simulate the hall → crowdscan detect → crowdscan evaluate-detection."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan.cli import main
from crowdscan.io.detections import read_detections_csv
from crowdscan.simulation import simulate, write_simulation


@pytest.fixture(scope="module")
def hall(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A seeded 6 s hall recording, and a 2 s recording of the empty hall to learn from."""
    root = tmp_path_factory.mktemp("legs_hall")
    sim = simulate("hall", duration=6.0, seed=3)
    write_simulation(sim, root / "rec")
    scene = (root / "rec" / "scene.toml").read_text()
    empty = root / "empty_scene.toml"
    empty.write_text(scene.replace('source = "replay"', 'source = "crowd"'))
    write_simulation(simulate("hall", duration=2.0, seed=4, scene=empty), root / "empty")
    return root


def _detect(hall: Path, detector: str) -> Path:
    out = hall / f"out_{detector}"
    rec = hall / "rec"
    res = CliRunner().invoke(main, [
        "detect", str(rec / "recording.mcap"), "--out", str(out), "--detector", detector,
        "--scanners", str(rec / "scanners.toml"),
        "--learn", str(hall / "empty" / "recording.mcap")])
    assert res.exit_code == 0, res.output
    return out


def _evaluate(hall: Path, out: Path) -> dict:  # type: ignore[type-arg]
    res = CliRunner().invoke(main, [
        "evaluate-detection", str(out / "detections.csv"), str(hall / "rec" / "gt.csv"),
        "--every", "10", "--start", "1", "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.output)  # type: ignore[no-any-return]


def test_detect_and_evaluate_accumulation_beats_clustering(hall: Path) -> None:
    acc_out = _detect(hall, "accumulation")
    clu_out = _detect(hall, "clustering")
    acc, clu = _evaluate(hall, acc_out), _evaluate(hall, clu_out)
    # seeded floors, well above [C]'s 91.41 % / 96.41 %
    assert acc["sampled_frames"] >= 15  # frames 30, 40, …, 170 (or 180)
    assert acc["situation"]["I"]["ratio_mean"] >= 0.95
    assert acc["situation"]["II"]["ratio_mean"] >= 0.96
    # accumulation: clean one-to-one detections and few noisy measurements
    assert acc["situation"]["I"]["clean_ratio_mean"] > clu["situation"]["I"]["clean_ratio_mean"]
    assert acc["noisy"]["new_all_frames"] < clu["noisy"]["new_all_frames"]
    table = read_detections_csv(acc_out / "detections.csv")
    assert table.new.any() and (~table.new).any()
    assert np.all((table.intensity > 0) & (table.intensity <= 1))
    assert read_detections_csv(clu_out / "detections.csv").new.all()
    cfg = (acc_out / "config.toml").read_text()
    assert "[legs.accumulation]" in cfg and "window = 0.2" in cfg
    # the time column has at least 6 decimals
    line = (acc_out / "detections.csv").read_text().splitlines()[1]
    assert len(line.split(",")[0].split(".")[1]) >= 6


def test_detect_bad_config_and_learn(hall: Path, tmp_path: Path) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[legs.accumulation]\nwindow = 0.01\n")
    rec = hall / "rec" / "recording.mcap"
    res = CliRunner().invoke(main, ["detect", str(rec), "--out", str(tmp_path / "o"),
                                    "--config", str(cfg)])
    assert res.exit_code == 2
    assert "window = 0.01 s is shorter than one frame period" in res.output
    cfg.write_text("[legs.accumulation]\nwindwo = 0.3\n")
    res = CliRunner().invoke(main, ["detect", str(rec), "--out", str(tmp_path / "o"),
                                    "--config", str(cfg)])
    assert res.exit_code == 2 and "unknown key 'windwo'" in res.output
    res = CliRunner().invoke(main, ["detect", str(rec), "--out", str(tmp_path / "o"),
                                    "--background", "occupancy", "--learn", str(rec)])
    assert res.exit_code == 2 and "--learn is for --background reference only" in res.output
    assert not (tmp_path / "o" / "detections.csv").exists()


def test_evaluate_detection_bad_input(hall: Path, tmp_path: Path) -> None:
    gt = hall / "rec" / "gt.csv"
    bad = tmp_path / "d.csv"
    bad.write_text("time,x,y,intensity,new\n0.0,1.0,2.0,0.5,2\n")
    res = CliRunner().invoke(main, ["evaluate-detection", str(bad), str(gt)])
    assert res.exit_code == 2
    assert res.output.strip() == f"crowdscan: error: {bad}: line 2: new = '2', expected 0 or 1"
    bad.write_text("time,x,y,intensity,new\n123.0,1.0,2.0,0.5,1\n")
    res = CliRunner().invoke(main, ["evaluate-detection", str(bad), str(gt)])
    assert res.exit_code == 2 and "not the same recording" in res.output
    res = CliRunner().invoke(main, ["evaluate-detection", str(tmp_path / "none.csv"), str(gt)])
    assert res.exit_code == 2 and "none.csv: no such file" in res.output
