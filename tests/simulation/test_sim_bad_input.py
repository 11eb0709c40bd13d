"""Bad input to the simulator and `crowdscan simulate`: one-line errors."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan.cli import main
from crowdscan.errors import ConfigError
from crowdscan.simulation import load_scene, simulate
from crowdscan.simulation.presets import preset

GOOD = """
name = "mini"
mode = "legs"
[floor]
xmin = 0.0
xmax = 4.0
ymin = 0.0
ymax = 3.0
[[scanners]]
name = "/scan_0"
x = -0.5
y = 1.5
yaw_deg = 0.0
rate = 10.0
[[walls]]
points = [[-1.0, -0.2], [5.0, -0.2], [5.0, 3.2], [-1.0, 3.2]]
closed = true
[[pillars]]
x = 4.5
y = 2.5
radius = 0.2
[[furniture]]
x = 3.5
y = 0.5
width = 0.6
depth = 0.4
[people]
count = 3
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "scene.toml"
    p.write_text(text)
    return p


def test_good_scene_file_runs(tmp_path: Path) -> None:
    sim = simulate("ignored", duration=0.5, seed=1, scene=_write(tmp_path, GOOD))
    assert sim.scene.name == "mini" and len(sim.scanners) == 1
    assert np.unique(sim.gt.person_id).tolist() == [1, 2, 3]


@pytest.mark.parametrize(("change", "match"), [
    (("count = 3", "count = 3\ncolour = 2"), r"scene\.toml: \[people\] unknown key 'colour'"),
    (('mode = "legs"', 'mode = "legs"\nextra = 1'), r"unknown key 'extra'"),
    (("radius = 0.2", "radius = -0.2"), r"pillar: radius = -0.2 must be > 0"),
    (("x = -0.5", "x = -1.0"), r"scanner /scan_0 at \(-1.0, 1.5\) is inside a wall"),
    (("x = -0.5\ny = 1.5", "x = 4.5\ny = 2.45"), r"is inside the pillar at \(4.5, 2.5\)"),
    (("count = 3", "count = 40"), r"count = 40 does not fit on the floor"),
    (("rate = 10.0", "rate = -1.0"), r"rate = -1.0 must be > 0"),
    (("xmax = 4.0", "xmax = -4.0"), r"floor: xmin = 0.0 must be < xmax = -4.0"),
    (('mode = "legs"', 'mode = "knees"'), r"mode = 'knees'"),
    (("yaw_deg = 0.0", 'yaw_deg = "east"'), r"yaw_deg = 'east': expected float"),
])
def test_bad_scene_files(tmp_path: Path, change: tuple[str, str], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        load_scene(_write(tmp_path, GOOD.replace(*change, 1)))


def test_bad_simulate_arguments() -> None:
    with pytest.raises(ConfigError, match="unknown preset 'mall'"):
        simulate("mall", duration=1.0, seed=0)
    with pytest.raises(ConfigError, match="duration = 0 must be > 0"):
        simulate("lab", duration=0, seed=0)
    with pytest.raises(ConfigError, match=r"duration = -1\.0 must be > 0"):
        simulate("lab", duration=-1.0, seed=0)
    with pytest.raises(ConfigError, match="does not fit"):
        preset("lab", people=200)
    with pytest.raises(ConfigError, match="people = -3 must be >= 0"):
        preset("crowd", people=-3)


def test_replay_with_bad_trajectory_file(tmp_path: Path) -> None:
    bad = tmp_path / "traj.txt"
    bad.write_text("1 2 3 4 5\n")
    scene = GOOD.replace("count = 3", f'source = "replay"\nfile = "{bad}"')
    with pytest.raises(Exception, match=r"traj\.txt: line 1: 5 columns"):
        simulate("x", duration=0.5, seed=0, scene=_write(tmp_path, scene))


@pytest.mark.parametrize(("args", "match"), [
    (["mall"], "unknown preset 'mall'"),
    (["lab", "--duration", "0"], "--duration 0.0: must be > 0"),
    (["lab", "--people", "500"], "count = 500 does not fit"),
    (["crowd", "--scanners", "0"], r"scanners = 0 must be in \[1, 64\]"),
])
def test_cli_errors_are_one_line(tmp_path: Path, args: list[str], match: str) -> None:
    result = CliRunner().invoke(main, ["simulate", *args, "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("crowdscan: error: ")
    assert re.search(match, lines[0])


def test_cli_bad_scene_file(tmp_path: Path) -> None:
    p = _write(tmp_path, GOOD.replace("radius = 0.2", "radius = -1.0"))
    result = CliRunner().invoke(main, ["simulate", "x", "--scene", str(p), "--out",
                                       str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "radius = -1.0 must be > 0" in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_cli_writes_folder(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    result = CliRunner().invoke(main, ["simulate", "crowd", "--people", "5", "--scanners",
                                       "3", "--duration", "0.5", "--seed", "2", "--out",
                                       str(out)])
    assert result.exit_code == 0, result.output
    for f in ("recording.mcap", "scanners.toml", "gt.csv", "scene.toml", "truth.npz"):
        assert (out / f).is_file()
    text = (out / "scanners.toml").read_text()
    assert text.count("[[scanner]]") == 3


def test_cli_bad_trajectory_file(tmp_path: Path) -> None:
    bad = tmp_path / "traj.txt"
    bad.write_text("1 2 3 4\n11 2 3\n")
    scene = _write(tmp_path, GOOD.replace("count = 3", f'source = "replay"\nfile = "{bad}"'))
    result = CliRunner().invoke(main, ["simulate", "x", "--scene", str(scene), "--out",
                                       str(tmp_path / "o"), "--quiet"])
    assert result.exit_code == 2
    assert result.output.strip() == (f"crowdscan: error: {bad}: line 2: 3 columns, expected 4")
