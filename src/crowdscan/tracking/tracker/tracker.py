"""The multi-person tracker: one step per frame of detections, the seven steps in a row.

Each step is one call into a component of this package, each component with
its own table of parameters (:class:`~crowdscan.tracking.tracker.params.TrackerParams`);
the tracks are one :class:`~crowdscan.tracking.tracker.store.TrackStore`.
"""

from __future__ import annotations

import numpy as np

from crowdscan.tracking import kalman
from crowdscan.tracking.association import AssociationStrategy, IndependentMAP
from crowdscan.tracking.likelihood import Coherency
from crowdscan.tracking.tracker.body import BodyCentre
from crowdscan.tracking.tracker.confirmation import Confirmation
from crowdscan.tracking.tracker.deletion import Deleter
from crowdscan.tracking.tracker.detection import DetectionModel, NewMeasurements
from crowdscan.tracking.tracker.initiation import Initiator
from crowdscan.tracking.tracker.keepalive import KeepAlive
from crowdscan.tracking.tracker.merging import Merger
from crowdscan.tracking.tracker.motion import Clock, predict
from crowdscan.tracking.tracker.params import TrackerParams
from crowdscan.tracking.tracker.problem import ProblemBuilder
from crowdscan.tracking.tracker.store import CONFIRMED, TENTATIVE, TrackStore
from crowdscan.types import (
    BoolArray,
    Detections,
    FloatArray,
    IntArray,
    Track,
    TrackEstimate,
    TrackStatus,
)


def _sigmoid(x: FloatArray) -> FloatArray:
    out: FloatArray = 1.0 / (1.0 + np.exp(-x))
    return out


class Tracker:
    """Multi-person tracker: one step per frame of detections.

    Parameters
    ----------
    params : TrackerParams, optional
    association : AssociationStrategy, optional
        Default :class:`~crowdscan.tracking.association.IndependentMAP`.
    area : float
        Covered floor area (m²) for the clutter intensity when
        ``params.association.clutter`` is 0 (see
        :func:`~crowdscan.tracking.likelihood.covered_area`); default 100 m².

    Attributes
    ----------
    store : TrackStore
        The live tracks (tentative and confirmed).
    resets : int
        How often the tracker restarted (:meth:`reset`, or a stamp far back).
    clock, detection, problem, initiator, confirmation, keepalive, body, deleter, merger
        The components, one per step of :meth:`step`.
    """

    def __init__(self, params: TrackerParams | None = None,
                 association: AssociationStrategy | None = None, area: float = 100.0) -> None:
        self.params = p = params or TrackerParams()
        self.association: AssociationStrategy = association or IndependentMAP()
        self.clock = Clock(p.motion)
        self.detection = DetectionModel(p.detection)
        self.problem = ProblemBuilder(p.association, p.motion.q, area)
        self.initiator = Initiator(p.initiation, foot_sigma=p.detection.sigma_along)
        self.confirmation = Confirmation(p.confirmation)
        self.keepalive = KeepAlive(p.keepalive)
        self.body = BodyCentre(p.body, p.motion.q)
        self.deleter = Deleter(p.deletion)
        self.merger = Merger(p.merging, heading_speed=p.detection.heading_speed)
        self.store = TrackStore.empty()
        self.resets = 0
        # seconds by which the last frame's measurements led the body (estimates)
        self._lead = 0.0

    @property
    def time_ns(self) -> int | None:
        """The stamp of the last frame (``None`` before the first, or after a reset)."""
        return self.clock.time_ns

    def __len__(self) -> int:
        return len(self.store)

    def reset(self) -> None:
        """End every track (ids keep counting up) and forget the time."""
        self.store = TrackStore.empty()
        self.clock.reset()
        self.association.reset()
        self.resets += 1

    def step(self, detections: Detections, coherency: Coherency | None = None,
             points: FloatArray | None = None) -> tuple[TrackEstimate, ...]:
        """Advance to ``detections.stamp_ns`` and return every confirmed person.

        Parameters
        ----------
        detections : Detections
            This frame's measurements (``new`` ones update and give birth,
            persisting ones only keep tracks alive).
        coherency : callable, optional
            ``coherency(start (K, 2), end (K, 2)) -> (K,)`` for this frame
            (legs mode: the accumulator's), default 1 everywhere.
        points : (N, 2) ndarray, optional
            The frame's foreground points (world frame), for the body-centre
            measurements (bodies mode: with ``[tracker.body] objects``);
            without them only the detections update the tracks.

        Returns
        -------
        tuple of TrackEstimate
            Confirmed tracks, in id order: person position and velocity,
            covariance, existence probability.
        """
        # 1. predict to the frame time (a stamp far back restarts; stale tracks end first)
        stamp = int(detections.stamp_ns)
        if self.clock.jumps_back(stamp):
            self.reset()
        now, dt = self.clock.advance(stamp)
        tracks = self.store
        self.deleter.expire(tracks, now)
        prior_mean, prior_cov = predict(tracks, dt, self.params.motion.q)
        # 2. what each track expects of this frame's new measurements
        foot = detections.kind == "foot"
        self._lead = self.detection.lead(foot)
        new = NewMeasurements.of(detections)
        pd = self.detection.p_detect(tracks.last_hit_ns, now, dt, foot)
        # 3. gate, score, assign and update; a hit scores
        assigned, hit = self._associate(new, prior_mean, prior_cov, pd, coherency, now, dt,
                                        foot)
        # 4. persisting maxima keep tracks alive (and standing people in place)
        kept, feet = self.keepalive.support(tracks, detections, now, hit)
        self.confirmation.score_support(tracks, hit, kept, feet, pd, now, dt,
                                        self.clock.first_ns)
        # 5. the frame's points measure the body centres
        bodies = detections.kind in ("object", "body") and self.params.body.objects
        if points is not None and (foot or bodies):
            self.body.update(tracks, points, self._lead, self.association, objects=bodies)
        # 6. confirm, end duplicates and failed tracks, give birth
        self.confirmation.confirm(tracks, now, self.clock.first_ns)
        self.merger.merge(tracks, now, foot)
        self.deleter.reject(tracks)
        self.initiator.birth(tracks, new, assigned, now, foot)
        # 7. report the confirmed tracks with recent support
        return self.estimates()

    def _associate(self, new: NewMeasurements, prior_mean: FloatArray, prior_cov: FloatArray,
                   pd: FloatArray, coherency: Coherency | None, now: int, dt: float, foot: bool
                   ) -> tuple[IntArray, BoolArray]:
        """Step 3: the strategy's associations and posteriors; returns ``(assigned, hit)``."""
        tracks = self.store
        if not len(tracks):
            return np.zeros(0, np.int64), np.zeros(0, bool)
        R_target = self.detection.target_noise(tracks.mean[:, 2:4], foot)
        problem = self.problem.build(tracks, prior_mean, prior_cov, dt, new, R_target, pd,
                                     coherency)
        result = self.association.associate(problem)
        assigned = result.assigned
        tracks.mean, tracks.cov = result.mean, result.cov
        hit = assigned >= 0
        # the few hit rows by index: one nonzero instead of a mask per array
        hr = hit.nonzero()[0]
        if hr.size:
            self.confirmation.score_hits(tracks, hr, new, assigned[hr], result.log_ratio[hr],
                                         now, foot)
        return assigned, hit

    def estimates(self, tentative: bool = False) -> tuple[TrackEstimate, ...]:
        """The reported tracks now (confirmed, with recent support) as TrackEstimates;
        ``tentative``: the tentative tracks with recent support instead (the history a
        track has when it is confirmed: :func:`crowdscan.app.track`'s offline stage
        starts a trajectory there)."""
        tracks = self.store
        conf = self.deleter.reported(tracks, self.clock.time_ns,
                                     TENTATIVE if tentative else CONFIRMED).nonzero()[0]
        ex = _sigmoid(tracks.score[conf])
        mean, cov = tracks.mean.take(conf, axis=0), tracks.cov.take(conf, axis=0)
        if self._lead > 0 and conf.size:
            # the state leads the body by foot_lead: move it back (no process noise)
            mean, cov = kalman.predict(mean, cov, -self._lead, 0.0)
        mean.setflags(write=False)
        cov.setflags(write=False)
        # TrackEstimates on read-only rows of arrays made for this frame alone: the
        # defensive copy of __post_init__ is skipped (it was a quarter of the
        # tracker's time with 50 people), the four fields written into each bare
        # instance's own __dict__ (cheaper than building a dict and setting it)
        out = [object.__new__(TrackEstimate) for _ in range(conf.size)]
        # Python ints and floats in one call each, rows by iteration (the same
        # read-only views as mean[k]): per-track scalar indexing was most of this
        for est, i, mk, ck, e in zip(out, tracks.ids[conf].tolist(), mean, cov, ex.tolist(),
                                     strict=True):
            fields = est.__dict__
            fields["id"] = i
            fields["state"] = mk
            fields["cov"] = ck
            fields["existence"] = e
        return tuple(out)

    def tracks(self) -> list[Track]:
        """The live tracks (tentative and confirmed) as :class:`~crowdscan.types.Track`."""
        s = self.store
        out: list[Track] = []
        for j in range(len(s)):
            status: TrackStatus = "confirmed" if s.status[j] == CONFIRMED else "tentative"
            out.append(Track(int(s.ids[j]), s.mean[j].copy(), s.cov[j].copy(),
                             float(_sigmoid(s.score[j:j + 1])[0]), status,
                             int(s.born_ns[j]), int(s.last_hit_ns[j]), int(s.hits[j])))
        return out
