"""Tracker on synthetic stance-foot detections: single target, standing, time jumps, MAP."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tracking_synth import Person, detections

from crowdscan.config import Config
from crowdscan.errors import ConfigError
from crowdscan.params import params_from_dict
from crowdscan.tracking import association as assoc
from crowdscan.tracking.tracker import (
    DeletionParams,
    InitiationParams,
    Tracker,
    TrackerParams,
)
from crowdscan.types import NS_PER_S, Detections


def _run(tracker, people, duration, **kw):
    frames = []
    for det, truth in detections(people, duration, **kw):
        frames.append((det.stamp_ns, tracker.step(det), truth))
    return frames


def test_single_walker_without_clutter_is_tracked_exactly() -> None:
    tr = Tracker(area=400.0)
    frames = _run(tr, [Person((-6.0, 0.0), (1.2, 0.2))], 10.0, sigma=0.0)
    ids = {e.id for _, est, _ in frames for e in est}
    assert ids == {1}                      # one track, never a second one
    confirmed_at = next(t for t, est, _ in frames if est) / NS_PER_S
    assert confirmed_at < 2.0
    # once confirmed it never drops out, and it is the person (not a foot)
    errors = []
    for t, est, truth in frames:
        if t / NS_PER_S >= confirmed_at:
            assert len(est) == 1
            errors.append(np.hypot(*(est[0].state[:2] - truth[0])))
    # feet alternate ±10 cm across the path and lead by a step: the centre is within a few cm
    assert np.mean(errors) < 0.08
    assert np.max(errors) < 0.25
    # the velocity wobbles with the alternating feet; its mean over the last steps does not
    vel = np.mean([est[0].state[2:] for t, est, _ in frames if t / NS_PER_S > 6.0], axis=0)
    np.testing.assert_allclose(vel, [1.2, 0.2], atol=0.1)


def test_standing_person_keeps_one_track_for_a_minute() -> None:
    tr = Tracker(area=400.0)
    frames = _run(tr, [Person((1.0, 2.0), (0.0, 0.0))], 62.0, rate=15.0)
    ids = [tuple(e.id for e in est) for _, est, _ in frames]
    first = next(i for i, x in enumerate(ids) if x)
    assert frames[first][0] / NS_PER_S <= 3.5
    assert all(x == (1,) for x in ids[first:])
    final = frames[-1][1][0]
    np.testing.assert_allclose(final.state[:2], [1.0, 2.0], atol=0.05)
    assert np.hypot(*final.state[2:]) < 0.05
    assert final.existence > 0.9


def test_walker_who_stops_keeps_its_track() -> None:
    people = [Person((-3.0, 0.0), (1.0, 0.0), t1=4.0), Person((1.0, 0.0), (0.0, 0.0), t0=4.0)]
    tr = Tracker(area=400.0)
    frames = _run(tr, people, 20.0)
    ids = {e.id for t, est, _ in frames if t / NS_PER_S > 2.0 for e in est}
    assert ids == {1}
    final = frames[-1][1][0]
    assert abs(final.state[0] - 1.0) < 0.2


def test_clutter_gives_no_confirmed_false_tracks() -> None:
    people = [Person((-6.0, -2.0), (1.2, 0.0)), Person((6.0, 2.0), (-1.0, 0.1))]
    tr = Tracker(area=400.0)
    # a false new measurement per frame uniformly over 20 × 20 m (no coherency cue here)
    frames = _run(tr, people, 10.0, clutter_rate=1.0, seed=3)
    false = 0
    for _, est, truth in frames:
        for e in est:
            if min(np.hypot(*(e.state[:2] - c)) for c in truth.values()) > 0.5:
                false += 1
    assert false / len(frames) < 0.05
    assert len({e.id for _, est, _ in frames for e in est}) == 2


def test_seeded_runs_are_reproducible() -> None:
    people = [Person((-4.0, 0.0), (1.0, 0.3)), Person((0.0, -3.0), (0.0, 1.1), t0=1.0)]
    out = []
    for _ in range(2):
        tr = Tracker(area=400.0)
        out.append([(e.id, e.state.tobytes()) for _, est, _ in
                    _run(tr, people, 6.0, clutter_rate=1.0, seed=5) for e in est])
    assert out[0] == out[1]


def test_forward_jump_ends_tracks_and_backward_jump_resets() -> None:
    tr = Tracker(area=400.0)
    _run(tr, [Person((0.0, 0.0), (1.0, 0.0))], 4.0)
    assert tr.estimates()
    # ten seconds with nobody: everything ends, no crash
    assert tr.step(Detections.empty(14 * NS_PER_S)) == ()
    assert len(tr) == 0
    # a small step back (unsynchronised scanners) is tolerated at the current time
    tr.step(Detections.build(14 * NS_PER_S - 20_000_000, [[1.0, 1.0]], 0.05))
    assert tr.time_ns == 14 * NS_PER_S and tr.resets == 0
    # a big one resets; ids keep counting up
    before = tr.initiator.next_id
    tr.step(Detections.build(2 * NS_PER_S, [[1.0, 1.0]], 0.05))
    assert tr.resets == 1 and tr.time_ns == 2 * NS_PER_S
    assert int(tr.store.ids.min()) >= before


def test_long_stretch_without_detections_then_people_again() -> None:
    tr = Tracker(area=400.0)
    for k in range(300):  # 10 s at 30 Hz of nothing
        assert tr.step(Detections.empty(k * NS_PER_S // 30)) == ()
    frames = _run(tr, [Person((0.0, 0.0), (1.0, 0.0))], 4.0)
    # the synthetic clock restarts at 0: a backward jump → reset, then tracking as usual
    assert tr.resets == 1
    assert {e.id for _, est, _ in frames for e in est} == {1}


def test_nan_detection_refused_by_detections() -> None:
    with pytest.raises(ValueError, match="non-finite"):
        Detections.build(0, [[np.nan, 1.0]], 0.05)


def test_params_validation_names_parameter() -> None:
    with pytest.raises(ConfigError, match="max_coast"):
        DeletionParams(max_coast=0.0)
    with pytest.raises(ConfigError, match="unknown key"):
        params_from_dict(TrackerParams, {"nope": 1}, "tracker")
    with pytest.raises(ConfigError, match=r"^\[tracker\.detection\] p_detect = 1\.5 must be in"):
        params_from_dict(TrackerParams, {"detection": {"p_detect": 1.5}}, "tracker")
    # the sequential test's thresholds, set in three tables, must be in order
    with pytest.raises(ConfigError, match="birth_score"):
        TrackerParams(initiation=InitiationParams(birth_score=-5.0))
    with pytest.raises(ConfigError, match=r"^\[tracker\] need .*got -3\.0, 4\.5, 4\.0$"):
        params_from_dict(TrackerParams, {"initiation": {"birth_score": 4.5}}, "tracker")


def test_every_old_flat_key_names_its_new_table() -> None:
    moved = TrackerParams.MOVED
    assert len(moved) == 48
    # each moved key is a field of the table named, and every field moved there
    fields = {f"tracker.{f.name}": {g.name for g in dataclasses.fields(getattr(TrackerParams(),
                                                                               f.name))}
              for f in dataclasses.fields(TrackerParams)}
    added = {"objects", "min_separation"}   # new since the flat table was split
    assert {k for names in fields.values() for k in names} - added == set(moved)
    for key, table in moved.items():
        assert key in fields[table]
        with pytest.raises(ConfigError, match=rf"^\[tracker\] {key} has moved: "
                                              rf"set it in \[{table}\]$"):
            params_from_dict(TrackerParams, {key: 1.0}, "tracker")
    with pytest.raises(ConfigError, match=r"\[tracker\] q has moved: set it in \[tracker\.motion"):
        Config.from_dict({"tracker": {"q": 0.1}})
    p = Config.from_dict({"tracker": {"motion": {"q": 0.2}, "body": {"body_radius": 0.0}}}).tracker
    assert p.motion.q == 0.2 and p.body.body_radius == 0.0
    assert p.deletion == DeletionParams()


def test_bodies_mode_existence_enters_the_score() -> None:
    def run(existence: float) -> float:
        tr = Tracker(area=100.0)
        for k in range(3):
            t = k * NS_PER_S // 12
            tr.step(Detections.build(t, [[0.1 * k / 12, 0.0]], 0.05,
                                     existence=np.array([existence]), kind="object"))
        return max([tr.store.score[0]], default=-1.0)

    assert run(0.95) > run(0.5)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 8), st.integers(0, 10))
def test_association_never_gives_one_measurement_to_two_targets(seed: int, n: int, m: int) -> None:
    rng = np.random.default_rng(seed)
    mean = np.zeros((n, 4))
    mean[:, :2] = rng.uniform(-1, 1, size=(n, 2))
    cov = np.broadcast_to(np.eye(4) * 0.2, (n, 4, 4)).copy()
    z = rng.uniform(-1, 1, size=(m, 2))
    problem = assoc.AssociationProblem(
        ids=np.arange(n), prior_mean=mean, prior_cov=cov, dt=np.full(n, 0.03), q=0.5,
        mean=mean, cov=cov, anchor=mean[:, :2], z=z,
        R_meas=np.broadcast_to(np.eye(2) * 0.01, (m, 2, 2)),
        R_target=np.zeros((n, 2, 2)), existence=np.ones(m), coherency=None,
        p_detect=np.full(n, 0.5), clutter=0.01, gate_d2=20.0, gate_dist=3.0)
    res = assoc.IndependentMAP().associate(problem)
    taken = res.assigned[res.assigned >= 0]
    assert taken.size == np.unique(taken).size
    assert np.all(taken < m)
    # every target that did not get a measurement kept its prediction
    np.testing.assert_array_equal(res.mean[res.assigned < 0], mean[res.assigned < 0])
    # MAP: the chosen pairs' summed log ratio beats the greedy one
    pairs = assoc.gate(problem)
    total = res.log_ratio.sum()
    order = np.argsort(-pairs.log_ratio)
    used_r, used_c, greedy = set(), set(), 0.0
    for k in order:
        r, c, v = int(pairs.rows[k]), int(pairs.cols[k]), float(pairs.log_ratio[k])
        if v > 0 and r not in used_r and c not in used_c:
            used_r.add(r)
            used_c.add(c)
            greedy += v
    assert total >= greedy - 1e-9


def test_coherency_decides_between_two_equally_near_targets() -> None:
    mean = np.array([[0.0, 0.0, 0, 0], [0.6, 0.0, 0, 0]])
    cov = np.broadcast_to(np.eye(4) * 0.1, (2, 4, 4)).copy()
    z = np.array([[0.3, 0.0]])

    def coherency(start, end):  # the right-hand target's region reaches the foot
        return np.where(start[:, 0] > 0.3, 1.0, 1e-3)

    problem = assoc.AssociationProblem(
        ids=np.arange(2), prior_mean=mean, prior_cov=cov, dt=np.full(2, 0.03), q=0.5,
        mean=mean, cov=cov, anchor=mean[:, :2], z=z, R_meas=np.eye(2)[None] * 0.01,
        R_target=np.zeros((2, 2, 2)), existence=np.ones(1), coherency=coherency,
        p_detect=np.full(2, 0.5), clutter=0.01, gate_d2=20.0, gate_dist=3.0)
    res = assoc.IndependentMAP().associate(problem)
    assert res.assigned.tolist() == [-1, 0]
    np.testing.assert_allclose(res.log_coherency[1], 0.0)
