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
from crowdscan.io.people import UNSEEN_TOPIC, read_people_truth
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
    gt = read_gt_csv(robot / "gt.csv")
    assert len(gt) == run.label_id.size
    assert gt.hits.tolist() == run.label_hits.tolist() and run.label_hits.min() >= 3
    # every person present at a sweep is labelled or unseen, never both
    for k in (0, len(run.scans) // 2, len(run.scans) - 1):
        seen = set(run.label_id[run.label_frame == k].tolist())
        hidden = set(run.unseen_id[run.unseen_frame == k].tolist())
        assert seen and hidden and not seen & hidden
    with open_recording(robot / "recording.mcap") as rec:
        unseen = read_people_truth(rec, topic=UNSEEN_TOPIC)
    assert unseen.person_id.tolist() == run.unseen_id.tolist()
    assert unseen.xy == pytest.approx(run.unseen_xy, abs=1e-6)


def test_info_tracks_and_scores_it(robot: Path, tmp_path: Path) -> None:
    info = json.loads(CliRunner().invoke(main, ["info", str(robot / "recording.mcap"),
                                                "--json"]).stdout)
    assert info["motion"] == {"tf": "moving", "moving_frames": ["laser"], "agreement": None,
                              "platform": "moving"}
    # what track uses: the root of /tf above the scanner, not /tf_static's base_link
    assert info["fixed_frame"] == "odom"
    text = CliRunner().invoke(main, ["info", str(robot / "recording.mcap")]).stdout
    assert "fixed frame odom (the root of /tf above the moving scanner)" in " ".join(text.split())
    track(Config(), robot / "recording.mcap", tmp_path / "t")
    m = evaluate_leg_tracker(robot / "recording.mcap", tmp_path / "t" / "tracks.csv")
    # measured MOTA 0.890, with the unseen people not false 0.923 (1179 valid, 12 switches,
    # 56 misses, 69 FP of which 41 on unseen people) on this seed: floors under it
    assert m.mota > 0.87 and m.mota_seen > 0.90 and m.valid > 1150 and m.on_unseen > 20
    assert m.valid + m.id_switches + m.misses == m.objects
    config = (tmp_path / "t" / "config.toml").read_text()
    assert 'platform = "moving"' in config and 'background = "world"' in config


def test_bad_input() -> None:
    with pytest.raises(ConfigError, match="legs-mode"):
        simulate_platform(5.0, 0, PlatformParams(scene="lab"))
    with pytest.raises(ConfigError, match="lag"):
        PlatformParams(lag=-1.0)
    result = CliRunner().invoke(main, ["simulate", "robot", "--out", "/tmp/x", "--people", "3"])
    assert result.exit_code == 2 and "robot takes" in result.output
    assert math.isfinite(PlatformParams().yaw_drift)
