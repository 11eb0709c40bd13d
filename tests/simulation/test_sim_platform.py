"""The moving-platform preset: a robot following a person through hall's crowd."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan.app import evaluate_leg_tracker, track
from crowdscan.cli import main
from crowdscan.config import Config
from crowdscan.errors import ConfigError
from crowdscan.io.groundtruth import read_gt_csv
from crowdscan.io.people import read_people_truth
from crowdscan.io.rosbag import open_recording
from crowdscan.simulation.platform import PlatformParams, simulate_platform

DURATION = 20.0


@pytest.fixture(scope="module")
def robot(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("robot") / "sim"
    result = CliRunner().invoke(main, ["simulate", "robot", "--out", str(out), "--duration",
                                       str(DURATION), "--seed", "3", "--quiet"])
    assert result.exit_code == 0, result.output
    return out


def test_labels_are_the_truth_in_the_scanners_frame(robot: Path) -> None:
    run = simulate_platform(DURATION, 3)
    # each label is its world position seen from the robot's true pose
    pose = run.true_pose[run.label_frame]
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    lx, ly = run.label_xy[:, 0], run.label_xy[:, 1]
    world = np.column_stack([pose[:, 0] + c * lx - s * ly, pose[:, 1] + s * lx + c * ly])
    assert world == pytest.approx(run.world_xy, abs=1e-9)
    assert np.hypot(lx, ly).max() < PlatformParams().range_max + 0.5   # a centre behind its feet
    # the followed person is labelled nearly always, and the odometry drifts
    assert np.mean(run.label_id == run.followed) > 0
    err = np.hypot(*(run.odom_pose[:, :2] - run.true_pose[:, :2]).T)
    assert err[0] == 0.0 and err[-1] > 0.01
    with open_recording(robot / "recording.mcap") as rec:
        truth = read_people_truth(rec)
    assert truth.person_id.tolist() == run.label_id.tolist()
    assert truth.xy == pytest.approx(run.label_xy, abs=1e-6)
    assert len(read_gt_csv(robot / "gt.csv")) == run.label_id.size


def test_info_tracks_and_scores_it(robot: Path, tmp_path: Path) -> None:
    info = json.loads(CliRunner().invoke(main, ["info", str(robot / "recording.mcap"),
                                                "--json"]).stdout)
    assert info["motion"] == {"tf": "moving", "moving_frames": ["laser"], "agreement": None,
                              "platform": "moving"}
    track(Config(), robot / "recording.mcap", tmp_path / "t")
    m = evaluate_leg_tracker(robot / "recording.mcap", tmp_path / "t" / "tracks.csv")
    # measured 0.702 (926 valid, 22 switches, 299 misses, 51 FP) on this seed: floors under it
    assert m.mota > 0.68 and m.valid > 900
    assert m.valid + m.id_switches + m.misses == m.objects
    assert 'platform = "moving"' in (tmp_path / "t" / "config.toml").read_text()


def test_bad_input() -> None:
    with pytest.raises(ConfigError, match="legs-mode"):
        simulate_platform(5.0, 0, PlatformParams(scene="lab"))
    with pytest.raises(ConfigError, match="lag"):
        PlatformParams(lag=-1.0)
    result = CliRunner().invoke(main, ["simulate", "robot", "--out", "/tmp/x", "--people", "3"])
    assert result.exit_code == 2 and "robot takes" in result.output
    assert math.isfinite(PlatformParams().yaw_drift)
