"""Body-centre measurements from the frame's points, leg duplicates, start confirmation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from tracking_synth import Person, detections, leg_points

from crowdscan.errors import ConfigError
from crowdscan.tracking import kalman
from crowdscan.tracking.rbmcdaf import JointAssociation
from crowdscan.tracking.tracker import (
    BodyParams,
    ConfirmationParams,
    MergingParams,
    Tracker,
    TrackerParams,
    TrackStore,
)
from crowdscan.tracking.tracker.merging import Merger
from crowdscan.tracking.tracker.store import CONFIRMED
from crowdscan.types import NS_PER_S


def _run(tracker: Tracker, people: list[Person], duration: float, with_points: bool,
         **kw: float) -> list:
    frames = []
    for det, truth in detections(people, duration, **kw):
        t = det.stamp_ns / NS_PER_S
        pts = leg_points(people, t) if with_points else None
        frames.append((t, tracker.step(det, None, pts), truth))
    return frames


def _errors(frames: list, after: float) -> np.ndarray:
    return np.array([np.hypot(*(e.state[:2] - truth[0])) for t, est, truth in frames
                     if t > after for e in est[:1]])


def test_body_points_keep_a_walker_tracked_closer() -> None:
    # feet alone come twice a second; the legs are in every frame
    people = [Person((-5.0, 0.0), (1.3, 0.3))]
    feet_only = _errors(_run(Tracker(area=400.0), people, 8.0, False, sigma=0.05), 2.0)
    with_body = _errors(_run(Tracker(area=400.0), people, 8.0, True, sigma=0.05), 2.0)
    assert with_body.size > 100 and feet_only.size > 100
    # measured: mean 0.016 vs 0.076 m, largest 0.033 vs 0.18 m
    assert np.mean(with_body) < 0.5 * np.mean(feet_only)
    assert np.max(with_body) < 0.08


def test_body_points_are_split_by_the_nearest_track() -> None:
    # two people side by side 0.7 m apart (hall's walking pairs: median 0.8 m):
    # each track keeps its own legs.  (At 0.5 m both people's first feet give
    # one birth between them, which then holds both people's points.)
    people = [Person((-5.0, 0.35), (1.2, 0.0)), Person((-5.0, -0.35), (1.2, 0.0), phase=0.25)]
    tr = Tracker(area=400.0)
    frames = _run(tr, people, 8.0, True)
    _, est, truth = frames[-1]
    assert len(est) == 2
    for e in est:
        d = [np.hypot(*(e.state[:2] - truth[k])) for k in (0, 1)]
        assert min(d) < 0.12
    # the two tracks never swap: each id stays on the side it started on
    side: dict[int, set[bool]] = {}
    for t, est, _ in frames:
        if t > 2.0:
            for e in est:
                side.setdefault(e.id, set()).add(bool(e.state[1] > 0))
    assert len(side) == 2 and all(len(s) == 1 for s in side.values())


def test_body_update_disabled_equals_feet_only() -> None:
    people = [Person((-5.0, 0.0), (1.3, 0.3))]
    off = Tracker(TrackerParams(body=BodyParams(body_radius=0.0)), area=400.0)
    a = _run(off, people, 4.0, True)
    b = _run(Tracker(area=400.0), people, 4.0, False)
    for (_, ea, _), (_, eb, _) in zip(a, b, strict=True):
        assert [e.state.tolist() for e in ea] == [e.state.tolist() for e in eb]


def _two_tracks(positions: np.ndarray, velocities: np.ndarray, born_s: tuple[float, float]
                ) -> TrackStore:
    tracks = TrackStore.empty()
    for k in range(2):
        tracks.append(TrackStore.born(np.array([k + 1]), positions[k:k + 1],
                                      kalman.initial_covariance(np.eye(2)[None] * 0.01, 1.0),
                                      positions[k:k + 1], np.array([5.0]),
                                      round(born_s[k] * NS_PER_S)))
    tracks.mean[:, 2:4] = velocities
    tracks.status[:] = CONFIRMED
    return tracks


@pytest.mark.parametrize(("born", "across", "merged"), [
    ((0.0, 9.5), 0.15, True),    # a newborn track on the other leg of a walker: merges
    ((0.0, 1.0), 0.15, False),   # both old: a close couple, one behind the other
    ((0.0, 9.5), 0.45, False),   # side by side, across the heading: two people
])
def test_inline_leg_duplicates_merge(born: tuple[float, float], across: float,
                                     merged: bool) -> None:
    pos = np.array([[0.0, 0.0], [-0.3, across]])
    vel = np.array([[1.2, 0.0], [0.6, 0.1]])      # a standing and a swinging leg
    tracks = _two_tracks(pos, vel, born)
    p = TrackerParams()
    merger = Merger(p.merging, heading_speed=p.detection.heading_speed)
    for k in range(round(p.merging.merge_time * 30) + 2):
        merger.merge(tracks, round((10.0 + k / 30) * NS_PER_S), foot=True)
    assert (len(tracks) == 1) is merged
    if merged:
        assert tracks.ids.tolist() == [1]         # the older survives


def test_standing_from_the_start_is_confirmed_quickly_later_ones_are_not() -> None:
    people = [Person((1.0, 2.0), (0.0, 0.0)), Person((-2.0, -1.0), (0.0, 0.0), t0=5.0)]
    tr = Tracker(area=400.0)
    first: dict[int, float] = {}
    for det, _ in detections(people, 12.0, rate=15.0):
        for e in tr.step(det):
            pid = 0 if e.state[0] > 0 else 1
            first.setdefault(pid, det.stamp_ns / NS_PER_S)
    p = tr.params.confirmation
    assert first[0] <= p.start_confirm + 0.2
    # appeared later, out of nothing: the full confirm_stationary
    assert first[1] - 5.0 >= p.confirm_stationary - 0.1


def test_observe_conditions_particles_and_keeps_the_group() -> None:
    ja = JointAssociation(rng=np.random.default_rng(3))
    xy = np.array([[0.0, 0.0], [0.35, 0.0]])
    mean = np.zeros((2, 4))
    mean[:, 0:2] = xy
    mean[:, 2] = 1.0
    cov = np.broadcast_to(np.diag([0.04, 0.04, 0.2, 0.2]), (2, 4, 4)).copy()
    R = np.broadcast_to(np.eye(2) * 0.01, (2, 2, 2))
    z = np.array([[0.12, 0.02], [0.22, -0.01]])    # ambiguous: either could be either's
    pm, pc = kalman.predict(mean, cov, 0.1, 0.5)
    r = ja.step([4, 5], pm, pc, NS_PER_S // 10, z, R, q=0.5)
    (key, before), = ja.sets.items()
    assert key == (4, 5)
    body = np.array([[0.13, 0.0]])
    Rb = np.eye(2)[None] * 0.0225
    post, post_cov = ja.observe([4], body, Rb, lead=0.0, q=0.5, stamp_ns=NS_PER_S // 10,
                                mean=r.mean[:1], cov=r.cov[:1])
    # the caller's rows get the plain Kalman update
    want_post = kalman.update_lagged(r.mean[:1], r.cov[:1], body, Rb, 0.0)
    assert post.tobytes() == want_post[0].tobytes()
    assert post_cov.tobytes() == want_post[1].tobytes()
    after = ja.sets[key]
    # a particle gives the body centre to target 4 only if 4 is its target
    # nearest to it (the other particles hold the swapped labelling)
    near = (np.hypot(*(before.mean[:, 0, 0:2] - body[0]).T)
            < np.hypot(*(before.mean[:, 1, 0:2] - body[0]).T))
    assert near.any() and (~near).any()
    want_m, want_c = kalman.update(before.mean[near, 0], before.cov[near, 0], body, Rb)
    np.testing.assert_allclose(after.mean[near, 0], want_m, atol=1e-12)
    np.testing.assert_allclose(after.cov[near, 0], want_c, atol=1e-12)
    np.testing.assert_array_equal(after.mean[~near, 0], before.mean[~near, 0])
    np.testing.assert_array_equal(after.mean[:, 1], before.mean[:, 1])
    np.testing.assert_array_equal(after.log_weight, before.log_weight)
    # the caller's posterior now matches what the group returned: the next step
    # continues these particles instead of rebuilding them from the Gaussians
    prior = r.mean.copy()
    prior[0] = post[0]
    pm, pc = kalman.predict(prior, r.cov, 0.1, 0.5)
    ja.step([4, 5], pm, pc, 2 * NS_PER_S // 10, z + 0.1, R, q=0.5, prior_mean=prior)
    spread = np.ptp(ja.sets[key].mean[:, :, 0], axis=0)
    assert spread.max() > 1e-6                  # fresh particles would all be equal


def test_body_params_are_validated() -> None:
    with pytest.raises(ConfigError, match="body_sigma"):
        BodyParams(body_sigma=0.0)
    with pytest.raises(ConfigError, match="body_min_points"):
        BodyParams(body_min_points=0)
    with pytest.raises(ConfigError, match="inline_across"):
        MergingParams(inline_across=-1.0)


def test_a_walker_whose_feet_do_not_confirm_is_confirmed_on_support() -> None:
    # one sparse scanner: a walker's feet may never count as two coherent steps;
    # the keep-alive support of a track that has moved walk_distance from where it
    # was born confirms it after start_confirm, a static thing needs confirm_stationary
    people = [Person((-4.0, 0.0), (1.2, 0.0), t0=3.0)]
    first = {}
    for walk in (0.5, 1e6):
        confirmation = ConfirmationParams(min_confirm_hits=1000, walk_distance=walk)
        tr = Tracker(TrackerParams(confirmation=confirmation), area=400.0)
        for det, _ in detections(people, 12.0, rate=15.0):
            if tr.step(det) and walk not in first:
                first[walk] = det.stamp_ns / NS_PER_S
    p = ConfirmationParams()
    assert first[0.5] - 3.0 <= p.start_confirm + 0.5
    assert first[1e6] - 3.0 >= p.confirm_stationary - 0.1



@pytest.mark.parametrize(("offset", "merging", "ends"), [
    ((0.0, 0.12), MergingParams(), True),                       # on the walker: ends
    ((0.1, 0.0), MergingParams(), True),                        # just ahead of them: ends
    ((0.0, 0.12), MergingParams(merge_distance=0.0), False),    # merging off: lives on
    ((0.0, 0.9), MergingParams(), False),                       # 0.9 m away: not a duplicate
])
def test_a_duplicate_track_ends_through_step(offset: tuple[float, float], merging: MergingParams,
                                             ends: bool) -> None:
    """A second confirmed track appears on a tracked walker (feet only); the tracker's own
    steps end the younger within ``merge_time`` (measured: 9 frames at 30 Hz), the walker
    keeps its id; without merging, or 0.9 m away, it is still there 0.6 s later."""
    people = [Person((-5.0, 0.0), (1.2, 0.0))]
    tr = Tracker(dataclasses.replace(TrackerParams(), merging=merging), area=400.0)
    frames = [det for det, _ in detections(people, 5.0)]
    for det in frames[:60]:
        tr.step(det)
    (walker,) = tr.estimates()
    dup = tr.store.take(np.array([0]))
    dup.ids[:] = 99
    dup.mean[:, 0:2] += offset
    dup.born_ns[:] = tr.time_ns
    tr.store.append(dup)
    alive = []
    for det in frames[60:80]:
        tr.step(det)
        assert walker.id in tr.store.ids
        alive.append(99 in tr.store.ids)
    due = round(TrackerParams().merging.merge_time * 30) + 1
    assert all(alive[:due - 1]), alive          # not at once: after merge_time together
    assert not any(alive[due:]) if ends else all(alive), alive


def _torso_points(centre: tuple[float, float], n: int = 12) -> np.ndarray:
    """Returns on the near half of a torso (semi-axes 0.22 × 0.13 m) facing −y."""
    a = np.linspace(np.pi * 1.1, np.pi * 1.9, n)
    return np.column_stack((centre[0] + 0.22 * np.cos(a), centre[1] + 0.13 * np.sin(a)))


def test_bodies_mode_splits_a_pair_but_not_one_torso() -> None:
    """Bodies mode: two tracks 0.5 m apart on a pair shoulder to shoulder each move to
    their own torso's points; two tracks 0.2 m apart on one torso (a duplicate) get the
    same measurement (both move towards its centroid, for the merger), not a half each."""
    from crowdscan.tracking.association import IndependentMAP
    from crowdscan.tracking.tracker.body import BodyCentre

    body = BodyCentre(BodyParams(), q=0.5)
    pair = np.vstack((_torso_points((0.0, 0.0)), _torso_points((0.5, 0.0))))
    tracks = _two_tracks(np.array([[0.05, 0.0], [0.45, 0.0]]), np.zeros((2, 2)), (0.0, 0.0))
    body.update(tracks, pair, 0.0, IndependentMAP(), objects=True)
    assert tracks.mean[0, 0] < 0.04 and tracks.mean[1, 0] > 0.46   # each towards its own torso
    one = _torso_points((0.0, 0.0))
    dup = _two_tracks(np.array([[-0.1, 0.0], [0.1, 0.0]]), np.zeros((2, 2)), (0.0, 0.0))
    body.update(dup, one, 0.0, IndependentMAP(), objects=True)
    split = _two_tracks(np.array([[-0.1, 0.0], [0.1, 0.0]]), np.zeros((2, 2)), (0.0, 0.0))
    body.update(split, one, 0.0, IndependentMAP(), objects=False)   # legs mode's split
    # 0.2 m apart before: the shared measurement draws them together, the split apart
    assert abs(dup.mean[1, 0] - dup.mean[0, 0]) < 0.15
    assert abs(split.mean[1, 0] - split.mean[0, 0]) > 0.2
    off = _two_tracks(np.array([[-0.1, 0.0], [0.1, 0.0]]), np.zeros((2, 2)), (0.0, 0.0))
    BodyCentre(BodyParams(min_separation=0.0), q=0.5).update(off, one, 0.0, IndependentMAP(),
                                                            objects=True)
    np.testing.assert_allclose(off.mean, split.mean)
