"""Fixed or moving: /tf chains, no /tf at all, and the scans' agreement."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from ros1_helpers import scan_msg, store, tf_msg, write_ros1

from crowdscan.app.common import for_platform
from crowdscan.cli import main
from crowdscan.config import Config
from crowdscan.io.motion import platform_of
from crowdscan.io.rosbag import open_recording
from crowdscan.io.scanners import write_scanners_toml

S = 10**9


def _bag(tmp_path: Path, *, moving_scans: bool = False, tf: list | None = None,
         static: list | None = None, n: int = 30) -> Path:
    ts = store()
    rng = np.random.default_rng(0)
    base = rng.uniform(1.0, 8.0, 20)
    msgs = []
    for k in range(n):
        r = rng.uniform(1.0, 8.0, 20) if moving_scans else base
        msgs.append(("/scan", S + k * S // 10, scan_msg(ts, S + k * S // 10, r)))
    for k, edges in enumerate(tf or []):
        msgs.append(("/tf", S + k * S // 10, tf_msg(ts, S + k * S // 10, edges)))
    if static:
        msgs.append(("/tf_static", S, tf_msg(ts, S, static)))
    return write_ros1(tmp_path / "rec.bag", msgs)


def _motion(path: Path) -> dict:
    with open_recording(path) as rec:
        return platform_of(rec).as_dict()


def test_no_tf_still_scans_are_a_fixed_scanner(tmp_path: Path) -> None:
    m = _motion(_bag(tmp_path))
    assert m == {"tf": "none", "moving_frames": [], "agreement": 1.0, "platform": "fixed"}


def test_no_tf_changing_scans_are_a_moving_platform(tmp_path: Path) -> None:
    m = _motion(_bag(tmp_path, moving_scans=True))
    assert m["tf"] == "none" and m["platform"] == "moving" and m["agreement"] < 0.2


def test_a_scanners_toml_makes_an_installation(tmp_path: Path) -> None:
    path = _bag(tmp_path, moving_scans=True)
    with open_recording(path) as rec:
        write_scanners_toml(tmp_path / "s.toml", rec.scanners)
    with open_recording(path, scanners_toml=tmp_path / "s.toml") as rec:
        assert platform_of(rec).platform == "fixed"


def test_moving_tf_chain_with_and_without_leading_slash(tmp_path: Path) -> None:
    odom = [[("/odom", "base_link", 0.1 * k, 0.0, 0.01 * k)] for k in range(30)]
    m = _motion(_bag(tmp_path, tf=odom, static=[("base_link", "/laser", 0.2, 0.0, 0.0)]))
    assert m == {"tf": "moving", "moving_frames": ["laser"], "agreement": None,
                 "platform": "moving"}


def test_constant_tf_and_static_tf_are_fixed(tmp_path: Path) -> None:
    const = [[("odom", "laser", 1.0, 2.0, 0.3)] for _ in range(30)]
    assert _motion(_bag(tmp_path, tf=const, moving_scans=True))["tf"] == "static"
    # a moving transform off the scanner's chain does not move it
    other = [[("odom", "laser", 1.0, 2.0, 0.3), ("odom", "arm", 0.1 * k, 0.0, 0.0)]
             for k in range(30)]
    (tmp_path / "rec.bag").unlink()
    assert _motion(_bag(tmp_path, tf=other))["platform"] == "fixed"


def test_for_platform_switches_background_and_detector(tmp_path: Path) -> None:
    with open_recording(_bag(tmp_path, moving_scans=True)) as rec:
        cfg, motion = for_platform(Config(), rec)
        assert motion is not None and motion.platform == "moving"
        p = cfg.pipeline
        assert (p.platform, p.background, p.detector) == ("moving", "none", "segments")
        fixed = Config().with_section("pipeline", platform="fixed")
        assert for_platform(fixed, rec) == (fixed, None)
        # no /tf: no world grid; a background chosen for a moving platform is kept
        mine = Config().with_section("pipeline", background="world")
        assert for_platform(mine, rec)[0].pipeline.background == "world"


def test_for_platform_moving_tf_gets_the_world_grid(tmp_path: Path) -> None:
    odom = [[("odom", "base_link", 0.1 * k, 0.0, 0.01 * k)] for k in range(30)]
    with open_recording(_bag(tmp_path, tf=odom, static=[("base_link", "laser", 0, 0, 0)])) as rec:
        cfg, motion = for_platform(Config(), rec)
        assert motion is not None and motion.tf == "moving"
        assert (cfg.pipeline.background, cfg.pipeline.detector) == ("world", "segments")
        none = Config().with_section("pipeline", background="none")
        assert for_platform(none, rec)[0].pipeline.background == "none"


def test_info_says_which(tmp_path: Path) -> None:
    result = CliRunner().invoke(main, ["info", str(_bag(tmp_path, moving_scans=True))])
    assert result.exit_code == 0, result.output
    assert "platform moving (no /tf, scans agree 0.0" in result.stdout


def test_real_bags(person_bag: Path, demo_bag: Path) -> None:
    info = json.loads(CliRunner().invoke(main, ["info", str(person_bag), "--json"]).stdout)
    assert info["motion"]["platform"] == "moving" and info["motion"]["tf"] == "none"
    assert info["motion"]["agreement"] < 0.1
    m = _motion(demo_bag)
    assert m["platform"] == "fixed" and m["agreement"] > 0.5


@pytest.mark.parametrize("value", ["walking", 3])
def test_bad_platform_is_a_config_error(value: object) -> None:
    from crowdscan.errors import ConfigError
    with pytest.raises(ConfigError, match="platform"):
        Config().with_section("pipeline", platform=value)
