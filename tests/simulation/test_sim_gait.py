"""Gait: stance foot still, swing foot passes it, step length and cadence follow speed."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.errors import ConfigError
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


@pytest.mark.parametrize("c", [0.0, 0.25, 0.5, 0.8, 1.0])
def test_pass_phase_puts_the_landing_foot_c_steps_ahead(c: float) -> None:
    """Straight walk at constant speed: footprint ``F_k`` is the body at phase ``k + c``,
    so at landing (phase ``k``) it lies ``c·L`` ahead of the body, ``L = v / f``, and
    the half stance width beside the line of walking."""
    speed = 1.2
    params = GaitParams(walk_ratio_sd=0.0, placement_sd=0.0, half_width_min=0.08,
                        half_width_max=0.08, pass_phase=c)
    t, pos, vel, heading = _straight(speed, duration=10.0, rate=200.0)
    ft = feet(t, pos, vel, heading, np.random.default_rng(7), params)
    f = cadence(np.array([speed]), params.walk_ratio_mean, params)[0]
    step = speed / f
    phase = ft.phase[:, 0]
    stance = ft.stance()[:, 0]
    k = np.floor(phase).astype(int)
    for s in np.unique(k)[2:-2]:
        i = int(np.flatnonzero(k == s)[0])              # first sample of step s
        foot = ft.left[i, 0] if stance[i] == 0 else ft.right[i, 0]
        # the body at the exact landing instant, phase = s (constant cadence)
        t_land = t[i] - (phase[i] - s) / f
        assert foot[0] - speed * t_land == pytest.approx(c * step, abs=1e-9)
        assert abs(foot[1]) == pytest.approx(0.08, abs=1e-12)


def test_default_pass_phase_is_mid_stance_and_out_of_range_is_an_error() -> None:
    assert GaitParams().pass_phase == 0.5
    t, pos, vel, heading = _straight(1.0, duration=5.0)
    a = feet(t, pos, vel, heading, np.random.default_rng(1), GaitParams())
    b = feet(t, pos, vel, heading, np.random.default_rng(1), GaitParams(pass_phase=0.5))
    assert np.array_equal(a.left, b.left) and np.array_equal(a.right, b.right)
    with pytest.raises(ConfigError, match=r"pass_phase = 1\.5 must be in"):
        GaitParams(pass_phase=1.5)
