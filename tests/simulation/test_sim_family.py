"""The randomised scene family: deterministic per seed, every draw within its range."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan.cli import main
from crowdscan.errors import ConfigError
from crowdscan.simulation import make_scene, run_scene
from crowdscan.simulation.family import (
    DENSE_FILES,
    MAX_PEOPLE,
    MIN_COVERAGE,
    REPLAY_FILES,
    SPAN,
    SPARSE_MAX,
    WALK_SPEED,
    FamilyScene,
    family_seeds,
    random_scene,
)
from crowdscan.simulation.family_geometry import coverage
from crowdscan.simulation.presets import PRESETS, preset
from crowdscan.simulation.replay import replay_motion
from crowdscan.simulation.scene import _point_segment_distance, scene_from_dict
from crowdscan.simulation.walkers import crowd_motion

SEEDS = range(0, 40)


@pytest.fixture(scope="module")
def family() -> list[FamilyScene]:
    """40 seeds of each mode and 12 of the dense sub-family."""
    out = [random_scene(s, m) for m in ("legs", "bodies") for s in SEEDS]
    return out + [random_scene(s, "legs", dense=True) for s in range(1000, 1012)]


def test_same_seed_same_scene_and_seeds_differ() -> None:
    a, b = random_scene(1003, "legs"), random_scene(1003, "legs")
    assert a.scene.to_dict() == b.scene.to_dict() and a.drawn == b.drawn
    assert random_scene(1004, "legs").scene.to_dict() != a.scene.to_dict()
    assert random_scene(1003, "bodies").scene.to_dict() != a.scene.to_dict()
    assert random_scene(1003, "legs", dense=True).scene.to_dict() != a.scene.to_dict()


def test_scene_toml_reloads_to_the_same_scene(family: list[FamilyScene]) -> None:
    for f in family[:10]:
        assert scene_from_dict(f.scene.to_dict()).to_dict() == f.scene.to_dict()


def test_scanners_are_within_their_ranges(family: list[FamilyScene]) -> None:
    for f in family:
        n = len(f.scene.scanners)
        assert 1 <= n <= 6
        for s in f.scene.scanners:
            assert 10.0 <= s.rate <= 50.0 and 180 <= s.n_beams <= 1081
            assert 180.0 <= s.fov_deg <= 270.0 and 8.0 <= s.range_max <= 30.0
            assert 0.005 <= s.noise_sigma <= 0.03 and 0.0 <= s.dropout <= 0.02
            assert 0.0 <= s.phase < 1.0 / s.rate
        assert f.drawn.coverage >= MIN_COVERAGE
        assert f.drawn.coverage == pytest.approx(coverage(f.scene), abs=1e-4)
    kinds = {k for f in family for k in f.drawn.placement}
    assert kinds == {"corner", "edge", "inside"}
    assert {len(f.scene.scanners) for f in family} == set(range(1, 7))
    # unsynchronised: the scanners of one scene do not share their phases
    multi = [f for f in family if len(f.scene.scanners) > 1]
    assert all(len({s.phase for s in f.scene.scanners}) > 1 for f in multi)


def test_scanners_are_never_inside_walls_or_clutter_and_face_the_floor(
        family: list[FamilyScene]) -> None:
    for f in family:
        sc = f.scene
        seg = sc.segments()
        for s, kind in zip(sc.scanners, f.drawn.placement, strict=True):
            xy = np.array([s.x, s.y])
            if seg.shape[0]:
                assert _point_segment_distance(xy, seg).min() >= 0.05
            assert all(math.hypot(s.x - p.x, s.y - p.y) > p.radius for p in sc.pillars)
            assert not any(fu.contains(s.x, s.y) for fu in sc.furniture)
            if kind != "inside":
                fl = sc.floor
                to_centre = math.atan2((fl.ymin + fl.ymax) / 2 - s.y, (fl.xmin + fl.xmax) / 2 - s.x)
                off = (math.degrees(to_centre) - s.yaw_deg + 180.0) % 360.0 - 180.0
                assert abs(off) < 90.0
            else:
                assert sc.floor.contains(xy)


def test_people_and_shapes_are_within_their_ranges(family: list[FamilyScene]) -> None:
    for f in family:
        p, g, d = f.scene.people, f.scene.gait, f.drawn
        assert 0.05 <= d.density_target <= 0.4 and d.people <= MAX_PEOPLE
        assert 0.04 <= p.leg_radius_min <= p.leg_radius_max <= 0.08
        assert 0.0 <= g.pass_phase <= 1.0
        step = math.sqrt(60.0 * WALK_SPEED * g.walk_ratio_mean)    # gait.py: L = sqrt(60 v W)
        assert 0.5 - 1e-3 <= step <= 0.9 + 1e-3
        lo, hi = p.torso_a - 3 * p.torso_sd, p.torso_a + 3 * p.torso_sd
        assert lo >= 0.15 - 1e-9 and hi <= 0.30 + 1e-9
        assert p.torso_b - 3 * p.torso_sd >= 0.15 - 1e-9 and p.torso_b <= p.torso_a
        if p.source == "replay":
            assert p.scale == 1.0 and p.effective_time_scale == 1.0 and p.loop
            assert p.file in (DENSE_FILES if d.density_target > SPARSE_MAX else REPLAY_FILES)
        else:
            assert p.count == max(2, round(d.density_target * f.scene.floor.area))
            assert 0.0 <= p.stand_at_start <= 0.5
    sources = {f.scene.people.source for f in family}
    assert sources == {"crowd", "replay"}
    assert any(f.scene.people.doors for f in family)
    assert any(f.scene.pillars for f in family) and any(f.scene.furniture for f in family)


def test_dense_sub_family_is_four_corners_at_03_to_04(family: list[FamilyScene]) -> None:
    for f in (f for f in family if f.drawn.dense):
        assert f.drawn.placement == ("corner",) * 4
        assert {(s.x > 0, s.y > 0) for s in f.scene.scanners} == {
            (a, b) for a in (True, False) for b in (True, False)}
        assert 0.3 <= f.drawn.density_target <= 0.4
        if f.scene.people.source == "replay":
            assert f.scene.people.file in DENSE_FILES


def test_densities_are_as_drawn(family: list[FamilyScene]) -> None:
    times = np.arange(0.0, SPAN, 0.4)
    rel = []
    for f in family[::3]:
        sc = f.scene
        if sc.people.source == "replay":
            present = replay_motion(sc, times).present
        else:
            present = crowd_motion(sc, times[:3], np.random.default_rng(0)).present
        measured = present.sum(axis=1).mean() / sc.floor.area
        assert measured == pytest.approx(f.drawn.density, rel=0.08)
        assert present[0].sum() >= 1
        rel.append(abs(f.drawn.density / f.drawn.density_target - 1))
    # the drawn density is met: exactly up to rounding in crowds, nearly in replays
    assert np.median(rel) < 0.05 and np.mean(np.array(rel) < 0.15) >= 0.9


@pytest.mark.parametrize(("seed", "mode"), [(3, "legs"), (1007, "bodies"), (1002, "legs")])
def test_people_are_there_from_the_first_frame(seed: int, mode: str) -> None:
    f = random_scene(seed, mode)
    sim = run_scene(f.scene, 0.3, seed)
    first = sim.gt.time == sim.gt.time.min()
    assert sim.gt.time.min() < 0.11                 # the first frame, no lead-in
    assert first.sum() >= max(1, 0.5 * f.drawn.density * f.scene.floor.area)
    assert sim.gt.hits[first].sum() > 0


def test_presets_are_untouched_by_the_new_keys() -> None:
    for name in PRESETS:
        d = preset(name).to_dict()
        assert "gait" not in d and "description" not in d
        assert "stand_at_start" not in d["people"]


def test_make_scene_options_apply_only_to_their_presets() -> None:
    assert make_scene("random", seed=5, mode="bodies").to_dict() == \
        random_scene(5, "bodies").scene.to_dict()
    for kwargs, match in ((dict(preset_name="hall", mode="legs"), "only to the randomised"),
                          (dict(preset_name="lab", dense=True), "only to the randomised"),
                          (dict(preset_name="random", people=5), "do not apply"),
                          (dict(preset_name="random", mode="feet"), "'legs' or 'bodies'"),
                          (dict(preset_name="random", seed=-1), "must be an integer >= 0"),
                          (dict(preset_name="nope"), "known: hall, lab, corridor, crowd, random")):
        with pytest.raises(ConfigError, match=match):
            make_scene(**kwargs)  # type: ignore[arg-type]


def test_family_seeds_parse() -> None:
    assert family_seeds("1000-1003") == [1000, 1001, 1002, 1003]
    assert family_seeds("1, 5-6") == [1, 5, 6]
    for bad in ("a", "5-3", "-2", "1-b"):
        with pytest.raises(ConfigError, match="seeds"):
            family_seeds(bad)


def test_simulate_random_cli_writes_a_recording_info_reads(tmp_path: Path) -> None:
    out = tmp_path / "r"
    runner = CliRunner()
    res = runner.invoke(main, ["simulate", "random", "--seed", "1003", "--mode", "bodies",
                               "--duration", "0.5", "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    assert {p.name for p in out.iterdir()} >= {"recording.mcap", "background.mcap", "gt.csv",
                                               "scene.toml", "scanners.toml", "truth.npz"}
    assert "randomised family, seed 1003, bodies" in (out / "scene.toml").read_text()
    info = runner.invoke(main, ["info", str(out / "recording.mcap")])
    assert info.exit_code == 0 and "/scan_0" in info.output
    # the written scene reproduces the recording byte for byte
    again = tmp_path / "again"
    res = runner.invoke(main, ["simulate", "x", "--scene", str(out / "scene.toml"), "--seed",
                               "1003", "--duration", "0.5", "--out", str(again), "--quiet"])
    assert res.exit_code == 0, res.output
    assert (again / "recording.mcap").read_bytes() == (out / "recording.mcap").read_bytes()


@pytest.mark.parametrize(("args", "match"), [
    (["--mode", "feet"], "mode = 'feet' must be 'legs' or 'bodies'"),
    (["--seed", "-3"], "seed = -3 must be an integer >= 0"),
    (["--people", "4"], "do not apply to 'random'"),
])
def test_simulate_random_cli_bad_options(tmp_path: Path, args: list[str], match: str) -> None:
    res = CliRunner().invoke(main, ["simulate", "random", *args, "--duration", "0.5", "--out",
                                    str(tmp_path / "x"), "--quiet"])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and match in lines[0]
