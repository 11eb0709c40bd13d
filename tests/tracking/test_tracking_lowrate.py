"""Legs tracking at a low scan rate with one scanner: a seeded 10 Hz room and the real bag.

The tracker was first tuned on ``hall`` (4 scanners × 361 beams at 30 Hz); these
tests hold it to a single Hokuyo-like scanner at 10 Hz (512 beams over 180°,
5.6 m range), in simulation with ground truth and on the real demo bag.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan.cli import main
from crowdscan.io.results import read_counts_csv, read_tracks_csv

REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real" / \
    "demo_stationary_simple_environment.bag"

# a 6.3 × 5.2 m room with a door, a table, a cabinet and a chest; the scanner sits
# in the middle of the wall opposite the door, at ankle height
ROOM = """
name = "room_10hz"
mode = "legs"

[floor]
xmin = 0.3
xmax = 6.3
ymin = -2.4
ymax = 2.4

[[scanners]]
name = "/scan"
x = 0.1
y = 0.0
yaw_deg = 0.0
fov_deg = 180.0
n_beams = 512
rate = 10.0
phase = 0.0
range_max = 5.6
noise_sigma = 0.01
dropout = 0.002
mixed_pixel = 0.05

[[walls]]
points = [[6.3, 0.5], [6.3, 2.6], [0.0, 2.6], [0.0, -2.6], [6.3, -2.6], [6.3, -0.5]]
closed = false

[[furniture]]
x = 4.2
y = 1.9
width = 1.4
depth = 0.7

[[furniture]]
x = 5.9
y = -1.2
width = 0.5
depth = 1.2

[[furniture]]
x = 2.5
y = -2.25
width = 0.9
depth = 0.5

[people]
source = "crowd"
count = 4
group_fraction = 0.2
stand_probability = 0.35
stand_min = 2.0
stand_max = 10.0
speed_mean = 1.1
speed_sd = 0.2
doors = [[6.3, 0.0]]
leave_probability = 0.25
away_min = 3.0
away_max = 15.0
min_present = 2
"""


@pytest.fixture(scope="module")
def room(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """30 s of the room at 10 Hz, seed 3 (2–4 people, about 40 % of the time standing)."""
    d = tmp_path_factory.mktemp("room10")
    (d / "scene.toml").write_text(ROOM)
    r = CliRunner().invoke(main, ["simulate", "room", "--scene", str(d / "scene.toml"),
                                  "--duration", "30", "--seed", "3", "--out", str(d / "sim"),
                                  "--quiet"])
    assert r.exit_code == 0, r.output
    return d / "sim"


@pytest.mark.parametrize("association", ["independent", "rbmcdaf"])
def test_tracking_lowrate_room_10hz(room: Path, tmp_path: Path, association: str) -> None:
    runner = CliRunner()
    r = runner.invoke(main, ["track", str(room / "recording.mcap"), "--scanners",
                             str(room / "scanners.toml"), "--learn",
                             str(room / "background.mcap"), "--association", association,
                             "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    r = runner.invoke(main, ["evaluate", str(tmp_path / "tracks.csv"), str(room / "gt.csv"),
                             "--start", "1", "--json"])
    assert r.exit_code == 0, r.output
    m = json.loads(r.output)
    tracks = read_tracks_csv(tmp_path / "tracks.csv")
    per_person = np.unique(tracks.track_id).size / m["trajectories"]
    # measured (independent / rbmcdaf): MOTA 0.842 / 0.853, IDF1 0.755 / 0.754,
    # 7 / 6 ids for 4 people; before the body-centre measurements 0.780 / 0.764,
    # 0.725 / 0.714, 8 / 8 ids; before the low-rate fixes 0.690 / 0.703
    assert m["mota"] > 0.80
    assert m["idf1"] > 0.70
    assert per_person <= 2.0


@pytest.mark.skipif(not REAL.exists(), reason="real demo bag not available")
def test_tracking_lowrate_real_bag_bounded_ids(tmp_path: Path) -> None:
    r = CliRunner().invoke(main, ["track", str(REAL), "--out", str(tmp_path),
                                  "--association", "independent"])
    assert r.exit_code == 0, r.output
    tracks = read_tracks_csv(tmp_path / "tracks.csv")
    counts = read_counts_csv(tmp_path / "counts.csv")
    ids, inverse = np.unique(tracks.track_id, return_inverse=True)
    first = np.full(ids.size, np.inf)
    last = np.full(ids.size, -np.inf)
    np.minimum.at(first, inverse, tracks.time)
    np.maximum.at(last, inverse, tracks.time)
    life = last - first
    # 2–3 people walk back and forth for ~115 s; they leave the 5.6 m range and
    # hide each other from the one scanner, so some breaks are unavoidable.
    # Measured (background from the whole recording): 9 ids, median life 32.5 s,
    # 2 static ids; with the first 10 s of learning: 7 ids, median life 49.5 s, 1 static id
    # (before the body-centre measurements and the 0.3 m range margin: 32 ids,
    # median 5.9 s, 6 static; before the low-rate fixes 62 ids, 3.3 s, 12)
    assert ids.size <= 12
    assert np.median(life) >= 30.0
    # frames after 10.8 s: measured 2 / 3 / 4 tracks in 1.6 / 90.0 / 8.4 % (the
    # 4th: a leftover 5.28 m out, inside the margin; before: 1 / 2 / 3 / 4 / 5 in
    # 0.4 / 12.6 / 58.5 / 28.1 / 0.3 %)
    n = np.asarray(counts.count)[108:]
    assert np.mean((n >= 1) & (n <= 4)) >= 0.95
    assert np.mean(n >= 4) < 0.15
    # static tracks: confirmed tracks that never move more than half a metre
    ext = np.zeros(ids.size)
    for axis in (tracks.x, tracks.y):
        lo = np.full(ids.size, np.inf)
        hi = np.full(ids.size, -np.inf)
        np.minimum.at(lo, inverse, axis)
        np.maximum.at(hi, inverse, axis)
        ext = np.hypot(ext, hi - lo)
    assert int(np.sum(ext < 0.5)) <= 2


@pytest.mark.skipif(not REAL.exists(), reason="real demo bag not available")
def test_tracking_lowrate_real_bag_range_margin(tmp_path: Path) -> None:
    # the flickering surface at 5.3 m of the 5.6 m range gives the frames with a
    # 4th track; [pipeline] range_margin = 0.5 drops it (measured: frames with
    # 4+ tracks 9.3 % at the default 0.3 → 0 %, 3 tracks in 97.9 %, 6 ids)
    (tmp_path / "c.toml").write_text("[pipeline]\nrange_margin = 0.5\n")
    r = CliRunner().invoke(main, ["track", str(REAL), "--out", str(tmp_path / "t"),
                                  "--association", "independent",
                                  "--config", str(tmp_path / "c.toml")])
    assert r.exit_code == 0, r.output
    n = np.asarray(read_counts_csv(tmp_path / "t" / "counts.csv").count)[108:]
    assert np.mean(n >= 4) < 0.02
    assert np.mean((n >= 1) & (n <= 3)) >= 0.95
    assert np.unique(read_tracks_csv(tmp_path / "t" / "tracks.csv").track_id).size <= 10


def test_tracking_lowrate_range_margin_is_validated() -> None:
    from crowdscan.config import Config
    from crowdscan.errors import ConfigError

    with pytest.raises(ConfigError, match="range_margin"):
        Config.from_dict({"pipeline": {"range_margin": -1.0}})
