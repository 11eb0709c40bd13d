"""Exactness on the simulator: straight-line walkers replayed through ``crowdscan simulate``.

Every walker moves at a constant velocity between two points (a replayed
trajectory through collinear, evenly spaced samples is exactly that
straight line), so when each crosses the line, how long each stays in the
zone and how many are in it at any time follow from the construction alone.
``crowdscan analyze --gt`` of the simulator's ``gt.csv`` must reproduce them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan import app
from crowdscan.cli import main
from crowdscan.io.tables import read_csv_table

SPEED = 1.2
ROW = 0.4              # seconds per annotation row
RATE = 10.0            # the scanner's rate: the gt frames
# (id, start time (a whole number of rows), start point, end point): floor [-5, 5] × [-3, 3];
# line "gate" a = (0, 1.5) → b = (0, -1.5): forward = eastward (+x)
WALKERS = [
    (1, 0.0, (-6.0, -1.0), (6.0, -1.0)),     # east through the gate
    (2, 2.0, (-6.0, 0.0), (6.0, 0.0)),       # east
    (3, 4.0, (-6.0, 1.0), (6.0, 1.0)),       # east
    (4, 1.2, (6.0, -0.5), (-6.0, -0.5)),     # west through the gate
    (5, 6.0, (6.0, 0.5), (-6.0, 0.5)),       # west
    (6, 3.2, (-6.0, 2.2), (6.0, 2.2)),       # east, but past the gate's end: no crossing
    (7, 5.2, (6.0, -2.5), (-6.0, -2.5)),     # west, past the other end: no crossing
    (8, 7.2, (2.0, -3.6), (2.0, 3.6)),       # along the line, never across
    (9, 8.0, (-6.0, -2.5), (6.0, 2.5)),      # diagonal, through the gate at y = 0
    (10, 12.0, (6.0, 1.3), (-6.0, 1.3)),     # west, 0.2 m inside the gate's end
]
EXPECTED = {"forward": [1, 2, 3, 9], "backward": [4, 5, 10]}
ZONE = (-1.0, 1.0)      # the zone "middle": |x| < 1 over the whole width


def _path(w: tuple[int, float, tuple[float, float], tuple[float, float]]
          ) -> tuple[np.ndarray, np.ndarray]:
    """Sample times and positions of one walker (one row per 0.4 s)."""
    _, t0, p0, p1 = w
    p0a, p1a = np.array(p0), np.array(p1)
    length = float(np.hypot(*(p1a - p0a)))
    n = int(np.floor(length / (SPEED * ROW))) + 1
    t = t0 + ROW * np.arange(n)
    frac = (t - t0) * SPEED / length
    return t, p0a + frac[:, None] * (p1a - p0a)


def _x_crossing_time(w: tuple[int, float, tuple[float, float], tuple[float, float]],
                     x: float) -> float:
    _, t0, p0, p1 = w
    length = float(np.hypot(p1[0] - p0[0], p1[1] - p0[1]))
    return t0 + (x - p0[0]) / (p1[0] - p0[0]) * length / SPEED


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("straight")
    rows = []
    for w in WALKERS:
        t, xy = _path(w)
        rows += [f"{round(tk / ROW) * 10} {w[0]} {x:.6f} {y:.6f}"
                 for tk, (x, y) in zip(t, xy, strict=True)]
    (root / "walkers.txt").write_text("\n".join(rows) + "\n")
    # the replay centres the data's box on `offset`: put it back where it was
    allxy = np.vstack([_path(w)[1] for w in WALKERS])
    centre = 0.5 * (allxy.min(axis=0) + allxy.max(axis=0))
    (root / "scene.toml").write_text(f"""
name = "straight"
mode = "legs"
[floor]
xmin = -5.0
xmax = 5.0
ymin = -3.0
ymax = 3.0
[[scanners]]
name = "/scan_0"
x = 0.0
y = -3.4
yaw_deg = 90.0
fov_deg = 180.0
n_beams = 91
rate = {RATE}
[people]
source = "replay"
file = "{root / 'walkers.txt'}"
scale = 1.0
offset = [{float(centre[0])!r}, {float(centre[1])!r}]
""")
    app.simulate("hall", root / "rec", duration=25.0, seed=0, scene=root / "scene.toml")
    (root / "zones.toml").write_text(f"""
[floor]
points = [[-5, -3], [5, -3], [5, 3], [-5, 3]]
[analysis]
bin = 5.0
hysteresis = 0.0
[[zone]]
name = "middle"
points = [[{ZONE[0]}, -3], [{ZONE[1]}, -3], [{ZONE[1]}, 3], [{ZONE[0]}, 3]]
[[line]]
name = "gate"
a = [0.0, 1.5]
b = [0.0, -1.5]
""")
    # the ground truth analysed as if it were a results folder's tracks, and with --gt
    res = root / "res"
    res.mkdir()
    gt = (root / "rec" / "gt.csv").read_text().splitlines()
    header = gt[0].split(",")
    pick = [header.index(c) for c in ("time", "person_id", "x", "y", "vx", "vy")]
    lines = ["time,track_id,x,y,vx,vy,existence"]
    lines += [",".join([*(r.split(",")[i] for i in pick), "1.0"]) for r in gt[1:]]
    (res / "tracks.csv").write_text("\n".join(lines) + "\n")
    out = CliRunner().invoke(main, ["analyze", str(res), "--zones", str(root / "zones.toml"),
                                    "--gt", str(root / "rec" / "gt.csv"), "--out",
                                    str(root / "an"), "--no-figures"])
    assert out.exit_code == 0, out.output
    return root


@pytest.mark.parametrize("source", ["an", "an/gt"])
def test_crossings_of_straight_walkers_are_the_true_ones(sim: Path, source: str) -> None:
    ev = read_csv_table(sim / source / "crossing_events.csv")
    for direction, ids in EXPECTED.items():
        got = sorted(int(p) for p, d in zip(ev["person"], ev["direction"], strict=True)
                     if d == direction)
        assert got == ids, direction
    for p, t in zip(ev["person"], ev["time"], strict=True):
        w = next(w for w in WALKERS if w[0] == int(p))
        # linear motion sampled at the frames: the interpolated crossing is exact
        assert abs(float(t) - _x_crossing_time(w, 0.0)) < 1e-3
    # per 5 s bin
    table = read_csv_table(sim / source / "crossings.csv")
    starts = np.array([float(v) for v in table["bin_start"]])
    for direction, ids in EXPECTED.items():
        want = np.zeros(starts.size, int)
        for pid in ids:
            tc = _x_crossing_time(next(w for w in WALKERS if w[0] == pid), 0.0)
            want[np.searchsorted(starts, tc, side="right") - 1] += 1
        assert [int(v) for v in table[direction]] == want.tolist(), direction


def test_dwell_and_occupancy_of_straight_walkers(sim: Path) -> None:
    period = 1.0 / RATE
    dwell = read_csv_table(sim / "an" / "dwell.csv")
    crossing_x = [w for w in WALKERS if w[2][0] * w[3][0] < 0]
    assert sorted(int(p) for p in dwell["person"]) == sorted(w[0] for w in crossing_x)
    for p, d, c in zip(dwell["person"], dwell["duration"], dwell["complete"], strict=True):
        w = next(w for w in crossing_x if w[0] == int(p))
        true = abs(_x_crossing_time(w, ZONE[1]) - _x_crossing_time(w, ZONE[0]))
        # entry and exit are the first and last frame inside: each up to a period late / early
        assert true - 2 * period - 1e-6 <= float(d) <= true + 1e-6
        assert c == "1"
    occ = read_csv_table(sim / "an" / "occupancy.csv")
    times = np.array([float(t) for t in occ["time"]])
    inside = np.zeros(times.size, int)
    for w in crossing_x:
        a, b = sorted((_x_crossing_time(w, ZONE[0]), _x_crossing_time(w, ZONE[1])))
        inside += (times > a + 1e-6) & (times < b - 1e-6)
    got = np.array([int(v) for v in occ["people"]])
    # frames within a millisecond of a walker's entry or exit may go either way
    edge = np.zeros(times.size, bool)
    for w in crossing_x:
        for x in ZONE:
            edge |= np.abs(times - _x_crossing_time(w, x)) < 1e-3
    assert np.array_equal(got[~edge], inside[~edge])


def test_density_sums_to_the_time_on_the_floor(sim: Path) -> None:
    summary = json.loads((sim / "an" / "summary.json").read_text())
    # a walker is on the floor from entering to leaving it (x or y edge)
    total = 0.0
    for w in WALKERS:
        _, t0, p0, p1 = w
        t, _ = _path(w)
        fine = np.linspace(t[0], t[-1], 200001)
        pos = np.array(p0) + (fine - t0)[:, None] * (np.array(p1) - np.array(p0)) / (
            t[-1] - t0)
        on = (np.abs(pos[:, 0]) <= 5) & (np.abs(pos[:, 1]) <= 3)
        total += on.mean() * (t[-1] - t[0])
    got = summary["truth"]["density_person_seconds"]
    # each walker's presence is quantised to frames at both ends
    assert abs(got - total) <= 2 * len(WALKERS) / RATE
    assert summary["errors"]["lines"]["gate"]["forward"]["error"] == 0
