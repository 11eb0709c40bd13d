"""A recording's /map (nav_msgs/OccupancyGrid) and the world grid that uses it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from ros1_helpers import map_msg, scan_msg, store, tf_msg, write_ros1

from crowdscan.app.background import start_background
from crowdscan.app.common import for_platform
from crowdscan.background import make_background
from crowdscan.background.worldgrid import WorldGridBackground
from crowdscan.config import Config
from crowdscan.errors import InputError
from crowdscan.io.gridmap import read_map
from crowdscan.io.rosbag import open_recording


def test_the_recordings_map_is_static_from_the_first_scan(tmp_path: Path) -> None:
    # a wall 3 m ahead of a scanner driving along x in odom; /map (odom frame, 5 cm
    # cells) has it, and nothing else
    ts = store()
    occupied = np.zeros((200, 200), bool)          # 10 × 10 m from (-5, -5)
    occupied[:, 160] = True                        # x = 3.0 … 3.05 m
    wall = [3.0 / math.cos(a) if abs(a) < 0.7 else 1.5 for a in np.arange(-0.5, 0.5, 0.1)]
    msgs = [("/map", 10**9, map_msg(ts, "/odom", occupied, 0.05, (-5.0, -5.0)))]
    for k in range(5):
        t = 10**9 + k * 10**8
        msgs += [("/scan", t, scan_msg(ts, t, wall)),
                 ("/tf", t, tf_msg(ts, t, [("odom", "laser", 0.0, 0.0, 0.0 + 1e-3 * k)]))]
    path = write_ros1(tmp_path / "map.bag", msgs)
    with open_recording(path) as rec:
        cfg, _ = for_platform(Config(), rec)
        assert (rec.fixed_frame, cfg.pipeline.background) == ("odom", "world")
        bg = make_background("world", rec.scanners, cfg.world)
        assert isinstance(bg, WorldGridBackground)
        start_background(cfg, bg, rec)
        assert bg.map is not None and bg.map.occupied.sum() == 200
        first = next(iter(rec.scans()))
    fg = bg.foreground(first)
    far = np.abs(first.scanner.angles) < 0.7
    assert not fg[far].any() and fg[~far].all()     # the wall static, the near post not
    # a map in another frame than the fixed one is not used
    msgs[0] = ("/map", 10**9, map_msg(ts, "map", occupied, 0.05, (-5.0, -5.0)))
    with open_recording(write_ros1(tmp_path / "other.bag", msgs)) as rec:
        cfg, _ = for_platform(Config(), rec)
        gridmap = read_map(rec)
        assert gridmap is not None and gridmap.frame_id == "map"
        bg = make_background("world", rec.scanners, cfg.world)
        start_background(cfg, bg, rec)
        assert isinstance(bg, WorldGridBackground) and bg.map is None


def test_no_map_and_a_bad_map(tmp_path: Path) -> None:
    ts = store()
    scan = ("/scan", 10**9, scan_msg(ts, 10**9, [2.0] * 10))
    with open_recording(write_ros1(tmp_path / "none.bag", [scan])) as rec:
        assert read_map(rec) is None
    bad = map_msg(ts, "odom", np.zeros((4, 4), bool), 0.05, (0.0, 0.0))
    bad.info.width = 5
    with open_recording(write_ros1(tmp_path / "bad.bag", [scan, ("/map", 10**9, bad)])) as rec, \
            pytest.raises(InputError, match=r"/map.*16 cells for 5 × 4"):
        read_map(rec)
