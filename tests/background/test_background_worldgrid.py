"""The world grid: a moving platform's static background in the fixed frame."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdscan.background import make_background
from crowdscan.background.worldgrid import WorldGridBackground, WorldGridParams
from crowdscan.config import Config
from crowdscan.errors import ConfigError
from crowdscan.pipeline import Pipeline
from crowdscan.simulation.raycast import beam_directions, cast_circles, cast_segments
from crowdscan.types import Frame, Scan, Scanner, ScannerPose

RATE = 10.0
SCANNER = Scanner("/scan", "laser", -2.0, 4.0 / 399, 400, 0.02, 8.0, ScannerPose(), 0.1, 0.0,
                  "simulation")
#: a 6 × 6 m room
ROOM = np.array([[-3, -3, 3, -3], [3, -3, 3, 3], [3, 3, -3, 3], [-3, 3, -3, -3]], float)
#: four table legs (radius 5 cm: leg-shaped to a scanner)
POSTS = np.array([[1.5, 1.5], [1.5, 2.2], [2.2, 1.5], [2.2, 2.2]])
YAW_DRIFT = 0.004    # rad/s: twice the simulated robot's


def _true_pose(t: float) -> tuple[float, float, float]:
    """A robot circling the room's middle (radius 1 m, one turn in 40 s), facing ahead."""
    a = 2 * math.pi * t / 40.0
    return math.cos(a) - 0.5, math.sin(a) - 0.5, a + math.pi / 2


def _odometry(t: float) -> ScannerPose:
    """The true pose seen through a heading drift (the map turns about the start)."""
    x, y, yaw = _true_pose(t)
    d = YAW_DRIFT * t
    c, s = math.cos(d), math.sin(d)
    return ScannerPose(c * x - s * y, s * x + c * y, yaw + d)


def _walker(t: float) -> np.ndarray:
    """(2, 2) the feet of a person crossing the room along y = -2 at 1 m/s from t = 60 s."""
    x = -3.0 + (t - 60.0)
    swing = 0.15 * math.sin(2 * math.pi * t)
    return np.array([[x + swing, -2.1], [x - swing, -1.9]])


def _scans(duration: float, walker: bool) -> list[Scan]:
    rng = np.random.default_rng(0)
    out = []
    for k in range(int(duration * RATE)):
        t = k / RATE
        x, y, yaw = _true_pose(t)
        dirs = beam_directions(yaw, SCANNER.angles)
        r = np.minimum(cast_segments(np.array([x, y]), dirs, ROOM)[0],
                       cast_circles(np.array([x, y]), dirs, POSTS, np.full(4, 0.05))[0])
        if walker and 60.0 <= t <= 65.0:
            r = np.minimum(r, cast_circles(np.array([x, y]), dirs, _walker(t),
                                           np.full(2, 0.06))[0])
        r = r + rng.normal(0, 0.01, r.size)
        out.append(Scan(SCANNER.with_pose(_odometry(t), "tf"), round(t * 1e9), r, k))
    return out


def _tracks(background: str, scans: list[Scan]) -> list[tuple[float, np.ndarray]]:
    """(time, (T, 2) confirmed track positions) per scan, in the odometry frame."""
    cfg = Config().with_section("pipeline", platform="moving", background=background,
                                detector="segments")
    pipe = Pipeline.from_config(cfg, [SCANNER])
    out = []
    for scan in scans:
        res = pipe.step(Frame(scan.stamp_ns, (scan,), scan.index))
        out.append((scan.stamp_ns / 1e9,
                    np.array([tr.state[:2] for tr in res.tracks]).reshape(-1, 2)))
    return out


@pytest.fixture(scope="module")
def runs() -> dict[str, list[tuple[float, np.ndarray]]]:
    scans = _scans(70.0, walker=True)
    return {bg: _tracks(bg, scans) for bg in ("none", "world")}


def test_drifting_walls_and_table_legs_make_no_tracks(runs: dict) -> None:
    # without a background the table legs are people; the grid learns them (10 s of
    # hits; in view half the time, by ≈ 40 s) and, with the heading drifting 0.28 rad
    # over the run (the walls 0.8 m off by its end), keeps the room static: no track
    # from 42 s on but the walker's (61–65 s)
    none = [len(xy) for t, xy in runs["none"] if 20.0 <= t < 60.0]
    world = [len(xy) for t, xy in runs["world"] if 42.0 <= t < 60.0 or t >= 66.0]
    assert np.mean(none) >= 1
    assert max(world) == 0


def test_a_walking_person_is_kept(runs: dict) -> None:
    near = []
    for t, xy in runs["world"]:
        if 61.0 <= t <= 64.5:
            p = _walker(t).mean(axis=0)
            d = ScannerPose(*(0.0, 0.0, YAW_DRIFT * t))   # the person seen through the drift
            c, s = math.cos(d.yaw), math.sin(d.yaw)
            q = np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])
            near.append(bool(len(xy)) and float(np.hypot(*(xy - q).T).min()) < 0.3)
    assert np.mean(near) > 0.9


def test_grid_follows_the_platform_and_forgets() -> None:
    p = WorldGridParams(cell=0.1, forget_time=2.0)
    bg = WorldGridBackground([SCANNER], p)
    assert bg.n == 2 * math.ceil(9.0 / 0.1) + 1
    wall = np.full(SCANNER.n_beams, 3.0)
    pose = ScannerPose(0.0, 0.0, 0.0)
    for k in range(120):    # 12 s of one wall: static after time_to_static (10 s)
        fg = bg.foreground(Scan(SCANNER.with_pose(pose, "tf"), k * 100_000_000, wall, k))
    assert not fg.any() and bg.static(Scan(SCANNER.with_pose(pose, "tf"), 0, wall, 0)).all()
    # 30 m on, the old wall has left the grid: the same ranges there are new again
    far = ScannerPose(30.0, 0.0, 0.0)
    fg = bg.foreground(Scan(SCANNER.with_pose(far, "tf"), 12 * 10**9, wall, 121))
    assert fg.all()
    # nothing seen for longer than forget_time: forgotten (the grid looks every 10 scans)
    assert bg.seen.any()
    for k in range(10):
        bg.foreground(Scan(SCANNER.with_pose(far, "tf"), 20 * 10**9 + k,
                           np.full(SCANNER.n_beams, np.nan), 122 + k))
    assert not bg.seen.any()


def test_bad_parameters() -> None:
    with pytest.raises(ConfigError, match="time_to_static_unseen"):
        WorldGridParams(time_to_static_unseen=20.0)
    with pytest.raises(ConfigError, match="cell"):
        WorldGridParams(cell=0.0)
    with pytest.raises(ConfigError, match="WorldGridParams"):
        make_background("world", [SCANNER], Config().reference)
    assert Config.from_dict({"background": {"world": {"cell": 0.05}}}).world.cell == 0.05



def test_a_relocalisation_starts_the_grid_afresh() -> None:
    bg = WorldGridBackground([SCANNER])
    wall = np.full(SCANNER.n_beams, 3.0)

    def scan(k: int, x: float) -> Scan:
        return Scan(SCANNER.with_pose(ScannerPose(x, 0.0, 0.0), "tf"), k * 100_000_000, wall, k)

    for k in range(120):
        fg = bg.foreground(scan(k, 0.0))
    assert not fg.any()
    assert not bg.foreground(scan(120, 0.5)).all()     # a step: still the known grid
    assert bg.foreground(scan(121, 2.0)).all()         # a 1.5 m jump: all new
    assert not bg.seen.reshape(-1)[bg.evidence.reshape(-1) > 1.0].any()
