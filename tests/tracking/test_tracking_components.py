"""The tracker's components on hand-made tracks: store, clock, detection model, deleter."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from crowdscan.tracking import kalman
from crowdscan.tracking.tracker import (
    ConfirmationParams,
    DeletionParams,
    DetectionParams,
    MotionParams,
    TrackStore,
)
from crowdscan.tracking.tracker.confirmation import Confirmation
from crowdscan.tracking.tracker.deletion import Deleter
from crowdscan.tracking.tracker.detection import DetectionModel
from crowdscan.tracking.tracker.motion import Clock
from crowdscan.tracking.tracker.store import CONFIRMED, FIELDS, TENTATIVE
from crowdscan.types import NS_PER_S


def _born(ids: list[int], now: int = 0) -> TrackStore:
    k = len(ids)
    xy = np.arange(2.0 * k).reshape(k, 2)
    return TrackStore.born(np.array(ids, np.int64), xy,
                           kalman.initial_covariance(np.broadcast_to(np.eye(2) * 0.01, (k, 2, 2)),
                                                     1.0),
                           xy + 0.1, np.full(k, 0.5), now)


def test_store_fields_keep_append_take() -> None:
    empty = TrackStore.empty()
    assert len(empty) == 0
    assert tuple(f.name for f in dataclasses.fields(TrackStore)) == FIELDS
    tracks = TrackStore.empty()
    tracks.append(_born([1, 2, 3], now=5))
    tracks.append(_born([4], now=7))
    assert len(tracks) == 4
    for name in FIELDS:
        # every field has one row per track, with the empty store's dtype and row shape
        a, e = getattr(tracks, name), getattr(empty, name)
        assert a.shape == (4, *e.shape[1:]) and a.dtype == e.dtype, name
    assert tracks.status.tolist() == [TENTATIVE] * 4
    assert tracks.born_ns.tolist() == [5, 5, 5, 7]
    assert tracks.close_since_ns.tolist() == [-1] * 4
    np.testing.assert_array_equal(tracks.mean[:, 0:2], tracks.origin)
    np.testing.assert_array_equal(tracks.anchor, tracks.anchor2)
    assert not np.shares_memory(tracks.anchor, tracks.anchor2)
    sub = tracks.take(np.array([3, 1]))
    assert sub.ids.tolist() == [4, 2]
    np.testing.assert_array_equal(sub.cov, tracks.cov[[3, 1]])
    tracks.keep(np.array([True, False, True, False]))
    assert tracks.ids.tolist() == [1, 3]
    for name in FIELDS:
        assert getattr(tracks, name).shape[0] == 2, name


def test_clock_small_step_back_is_now_big_one_restarts() -> None:
    clock = Clock(MotionParams(backward_tolerance=0.1))
    assert clock.advance(5 * NS_PER_S) == (5 * NS_PER_S, 0.0)
    assert clock.first_ns == 5 * NS_PER_S
    assert clock.advance(5 * NS_PER_S + NS_PER_S // 10) == (5 * NS_PER_S + NS_PER_S // 10, 0.1)
    back = 5 * NS_PER_S
    assert not clock.jumps_back(back)                     # exactly the tolerance
    assert clock.advance(back) == (5 * NS_PER_S + NS_PER_S // 10, 0.0)
    assert clock.jumps_back(back - 1)
    clock.reset()
    assert clock.time_ns is None and not clock.jumps_back(0)
    assert clock.advance(0) == (0, 0.0) and clock.first_ns == 0


@pytest.mark.parametrize(("rate", "closed"), [(10.0, [False]), (30.0, [True, True, False])])
def test_step_interval_closes_the_frames_right_after_a_hit(rate: float,
                                                           closed: list[bool]) -> None:
    # docs of min_step_interval: at 10 Hz the frame 0.1 s after a hit is open, at
    # 30 Hz the two frames within 0.083 s are closed (stamps jittered by ±2 ms)
    model = DetectionModel(DetectionParams(min_step_interval=0.1))
    dt = 1.0 / rate
    for k, want in enumerate(closed, start=1):
        for jitter in (-0.002, 0.0, 0.002):
            now = round((k * dt + jitter) * NS_PER_S)
            pd = model.p_detect(np.array([0, -NS_PER_S], np.int64), now, dt + jitter, foot=True)
            walking = 1.0 - np.exp(-1.8 * (dt + jitter))
            assert pd[0] == (1e-6 if want else pytest.approx(walking, rel=1e-12))
            assert pd[1] == pytest.approx(walking, rel=1e-12)     # its hit a second ago
    bodies = model.p_detect(np.array([0, 5], np.int64), 10, 0.1, foot=False)
    assert bodies.tolist() == [0.9, 0.9]
    assert model.target_noise(np.ones((3, 2)), foot=False).tolist() == np.zeros((3, 2, 2)).tolist()
    assert model.lead(True) == 0.1 and model.lead(False) == 0.0


def test_deleter_expires_rejects_and_reports() -> None:
    p = DeletionParams()
    tracks = _born([1, 2, 3, 4])
    tracks.status[:] = [CONFIRMED, CONFIRMED, TENTATIVE, TENTATIVE]
    s = NS_PER_S
    tracks.last_support_ns[:] = [0, round(0.5 * s), round(0.7 * s), round(0.2 * s)]
    tracks.score[:] = [5.0, 5.0, p.tentative_delete_score - 0.1, 0.0]
    deleter = Deleter(p)
    now = round(1.6 * s)
    # reported: confirmed and supported within report_coast
    assert deleter.reported(tracks, round(0.7 * s)).tolist() == [False, True, False, False]
    assert deleter.reported(tracks, None).tolist() == [True, True, False, False]
    deleter.expire(tracks, now)   # 1.6 s > max_coast, 1.4 s > tentative_coast; 1.1, 0.9 s not
    assert tracks.ids.tolist() == [2, 3]
    deleter.reject(tracks)
    assert tracks.ids.tolist() == [2]


def test_start_speedup_gathers_the_same_evidence_faster() -> None:
    assert Confirmation(ConfirmationParams()).speedup == 2.0
    assert Confirmation(ConfirmationParams(start_confirm=0.0)).speedup == 1.0
    assert Confirmation(ConfirmationParams(start_confirm=6.0)).speedup == 1.0
