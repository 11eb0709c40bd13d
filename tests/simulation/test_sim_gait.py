"""Gait: stance foot still, swing foot passes it, step length and cadence follow speed."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.simulation.gait import GaitParams, cadence, feet


def _straight(speed: float, duration: float = 20.0, rate: float = 100.0):
    t = np.arange(0.0, duration, 1.0 / rate)
    pos = np.zeros((t.shape[0], 1, 2))
    pos[:, 0, 0] = speed * t
    vel = np.zeros_like(pos)
    vel[:, 0, 0] = speed
    heading = np.zeros((t.shape[0], 1))
    return t, pos, vel, heading


def test_walk_ratio_gives_07m_steps_at_13ms() -> None:
    f = cadence(np.array([1.3]), 0.0064, GaitParams())[0]
    assert f * 60 == pytest.approx(110.4, abs=0.2)
    assert 1.3 / f == pytest.approx(0.707, abs=0.002)


@pytest.mark.parametrize("speed", [0.6, 1.0, 1.3, 1.7])
def test_stance_foot_is_still_and_steps_match_model(speed: float) -> None:
    params = GaitParams(walk_ratio_sd=0.0, placement_sd=0.0)
    t, pos, vel, heading = _straight(speed)
    ft = feet(t, pos, vel, heading, np.random.default_rng(3), params)
    stance = ft.stance()[:, 0]
    k = np.floor(ft.phase[:, 0]).astype(int)
    left, right = ft.left[:, 0], ft.right[:, 0]
    stance_xy = np.where((stance == 0)[:, None], left, right)
    swing_xy = np.where((stance == 0)[:, None], right, left)
    # within one step the stance foot does not move at all
    for step in np.unique(k)[1:-1]:
        sel = k == step
        assert np.ptp(stance_xy[sel], axis=0).max() == 0.0
        # the swing foot starts behind the stance foot and ends ahead of it
        assert swing_xy[sel][0, 0] < stance_xy[sel][0, 0] < swing_xy[sel][-1, 0]
    # cadence: steps per second match the walk-ratio model
    f_model = cadence(np.array([speed]), params.walk_ratio_mean, params)[0]
    steps = (k[-1] - k[0]) / (t[-1] - t[0])
    assert steps == pytest.approx(f_model, rel=0.02)
    # step length: distance between successive footprints along the walk
    prints = np.array([stance_xy[k == s][0, 0] for s in np.unique(k)[1:-1]])
    assert np.diff(prints).mean() == pytest.approx(speed / f_model, rel=0.01)
    # feet are on either side of the line of walking
    assert (left[:, 1] > 0).all() and (right[:, 1] < 0).all()


def test_standing_person_keeps_both_feet_still() -> None:
    t, pos, vel, heading = _straight(0.0, duration=10.0)
    pos[:, 0] = [2.0, -1.0]
    ft = feet(t, pos, vel, heading, np.random.default_rng(0), GaitParams(placement_sd=0.0))
    for foot in (ft.left[:, 0], ft.right[:, 0]):
        assert np.ptp(foot, axis=0).max() < 1e-12
    gap = np.hypot(*(ft.left[0, 0] - ft.right[0, 0]))
    assert 0.14 <= gap <= 0.2


def test_feet_follow_a_turning_walker_and_vary_between_people() -> None:
    t = np.arange(0, 10, 0.02)
    ang = 0.2 * t
    pos = np.stack((5 * np.sin(ang), 5 - 5 * np.cos(ang)), axis=-1)[:, None, :].repeat(3, 1)
    vel = np.stack((np.cos(ang), np.sin(ang)), axis=-1)[:, None, :].repeat(3, 1)
    heading = np.repeat(ang[:, None], 3, axis=1)
    ft = feet(t, pos, vel, heading, np.random.default_rng(5))
    mid = 0.5 * (ft.left + ft.right)
    assert np.hypot(*(mid - pos).transpose(2, 0, 1)).max() < 0.5
    assert np.unique(ft.walk_ratio).shape[0] == 3
