"""The social-force crowd: avoidance, walls, groups side by side, standing, two-way flow."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from crowdscan.errors import ConfigError
from crowdscan.simulation.gait import GaitParams
from crowdscan.simulation.motion import Motion
from crowdscan.simulation.presets import corridor, crowd
from crowdscan.simulation.scene import (
    FloorParams,
    PeopleParams,
    Scene,
    SensorParams,
    scene_from_dict,
)
from crowdscan.simulation.walkers import SocialForceParams, assign_groups, crowd_motion


def _pair_distances(m: Motion) -> np.ndarray:
    P = m.pos[::5]
    d = np.hypot(P[:, :, None, 0] - P[:, None, :, 0], P[:, :, None, 1] - P[:, None, :, 1])
    n = d.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    return d


@pytest.fixture(scope="module")
def crowd_run() -> tuple[Scene, Motion]:
    scene = crowd(people=60)
    return scene, crowd_motion(scene, np.arange(0.0, 40.0, 0.1), np.random.default_rng(1))


def test_nobody_overlaps_or_leaves_the_floor(crowd_run: tuple[Scene, Motion]) -> None:
    scene, m = crowd_run
    assert _pair_distances(m).min() > 0.35          # bodies of radius 0.25 barely touch
    assert scene.floor.contains(m.pos).all() and m.present.all()
    speed = np.hypot(m.vel[..., 0], m.vel[..., 1])
    assert 0.8 < np.median(speed) < 1.6
    assert speed.max() < 1.3 * 1.8 + 0.1


def test_groups_walk_side_by_side(crowd_run: tuple[Scene, Motion]) -> None:
    _, m = crowd_run
    # re-derive the group assignment the model used (first draw of the same generator)
    group = assign_groups(60, 0.3, np.random.default_rng(1))
    heads = m.headings()
    dist, along = [], []
    for g in np.unique(group):
        members = np.flatnonzero(group == g)
        if members.size != 2:
            continue
        a, b = members
        rel = m.pos[50:, b] - m.pos[50:, a]
        e = np.stack((np.cos(heads[50:, a]), np.sin(heads[50:, a])), axis=1)
        dist.append(np.hypot(rel[:, 0], rel[:, 1]))
        along.append(np.abs((rel * e).sum(axis=1)))
    assert len(dist) >= 4
    d, s = np.concatenate(dist), np.concatenate(along)
    # about a shoulder-to-shoulder spacing apart, mostly across the walking direction
    assert 0.5 < np.median(d) < 0.9
    assert np.median(s) < 0.6 * np.median(d)
    # strangers keep further apart than group members
    others = _pair_distances(m)[10:].min(axis=2)
    assert np.median(others) > 0.5


def test_people_stop_and_stand() -> None:
    scene = Scene("t", "legs", FloorParams(0, 10, 0, 10), (SensorParams(x=-1, y=5),),
                  people=PeopleParams(count=6, group_fraction=0.0, stand_probability=1.0,
                                      stand_min=4.0, stand_max=6.0))
    m = crowd_motion(scene, np.arange(0.0, 60.0, 0.1), np.random.default_rng(3))
    speed = np.hypot(m.vel[..., 0], m.vel[..., 1])
    standing = speed < 0.05
    assert 0.05 < standing.mean() < 0.7
    # a standing spell lasts seconds, not a single sample
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, standing[:, 0].astype(int), 0])))[::2]
    assert runs.size and runs.max() >= 20


def test_corridor_has_two_way_flow_and_people_pass_each_other() -> None:
    scene = corridor(people=10)
    m = crowd_motion(scene, np.arange(0.0, 30.0, 0.1), np.random.default_rng(4))
    vx = m.vel[..., 0]
    assert (vx > 0.5).any(axis=0).sum() >= 3 and (vx < -0.5).any(axis=0).sum() >= 3
    assert (np.abs(m.pos[..., 1]) < 1.5).all()                # between the walls
    assert _pair_distances(m).min() > 0.3


def test_params_are_validated() -> None:
    from crowdscan.errors import ConfigError

    with pytest.raises(ConfigError, match=r"social force: tau = 0 must be > 0"):
        SocialForceParams(tau=0)
    with pytest.raises(ConfigError, match=r"anisotropy = 2"):
        SocialForceParams(anisotropy=2)


def test_stand_at_start_keeps_groups_standing_from_the_first_frame() -> None:
    base = crowd(people=30)
    times = np.arange(0.0, 6.0, 0.1)
    people = dataclasses.replace(base.people, stand_at_start=1.0, stand_min=4.0, stand_max=5.0)
    still = crowd_motion(dataclasses.replace(base, people=people), times,
                         np.random.default_rng(3))
    walk = crowd_motion(base, times, np.random.default_rng(3))
    speed = np.hypot(still.vel[..., 0], still.vel[..., 1])
    # everybody stands for the first 4 s (only nudged by neighbours and group slots),
    # then walks: they stay where they were while the others walk off
    k = int(np.searchsorted(times, 3.9))
    moved = np.hypot(*(still.pos[k] - still.pos[0]).T)
    assert np.median(moved) < 0.3 and np.median(speed[:k]) < 0.1
    assert np.median(np.hypot(*(walk.pos[k] - walk.pos[0]).T)) > 2.0
    assert np.median(speed[times > 5.5]) > 0.5
    # the start positions are the same draw: the standing draws come after everything else
    assert np.array_equal(still.pos[0], walk.pos[0])
    assert np.median(np.hypot(walk.vel[10:, :, 0], walk.vel[10:, :, 1])) > 0.5


def test_new_scene_keys_round_trip_and_stay_out_at_their_defaults() -> None:
    scene = crowd(people=4)
    assert "gait" not in scene.to_dict() and "stand_at_start" not in scene.to_dict()["people"]
    changed = dataclasses.replace(
        scene, gait=GaitParams(pass_phase=0.9), description="a test",
        people=dataclasses.replace(scene.people, stand_at_start=0.25))
    d = changed.to_dict()
    assert d["gait"]["pass_phase"] == 0.9 and d["people"]["stand_at_start"] == 0.25
    again = scene_from_dict(d)
    assert again.gait == changed.gait and again.people == changed.people
    assert again.description == "a test" and again.to_dict() == d
    with pytest.raises(ConfigError, match="description = 3 must be a string"):
        scene_from_dict({**d, "description": 3})
    with pytest.raises(ConfigError, match=r"\[gait\] unknown key .pass_fase"):
        scene_from_dict({**d, "gait": {"pass_fase": 0.2}})
