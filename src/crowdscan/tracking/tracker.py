"""Track management around a pluggable association: birth, confirmation, keep-alive, deletion.

One :class:`Tracker` follows every person of a recording.  Its state is held
as stacked arrays (structure of arrays: means ``(N, 4)``, covariances
``(N, 4, 4)``, scores, times), so a step costs a handful of vectorised
operations whatever the number of people; :class:`~crowdscan.types.Track`
objects are only built on request (:meth:`Tracker.tracks`).

A step (:meth:`Tracker.step`)
-----------------------------
1. **Time.**  All tracks are predicted to the detections' stamp with the
   constant-velocity model (SPEC.md §5.1).  A stamp *forward* by any amount
   is just a long prediction: tracks without support for longer than
   ``max_coast`` are deleted before association, so after a jump of many
   seconds the tracker starts afresh.  A stamp *backward* by at most
   ``backward_tolerance`` (unsynchronised scanners) is processed at the
   tracker's current time (no prediction); a larger backward jump
   **resets** the tracker — all tracks end, ids keep counting up (never
   reused) — because a recording that restarts or loops cannot be
   continued.
2. **Association.**  Only measurements flagged ``new`` (legs: [C]'s newly
   appeared maxima, one per landed foot; bodies: every fused object) may
   update a track or give birth.  The strategy (default
   :class:`~crowdscan.tracking.association.IndependentMAP`, [C] §6.2; RBMC-DAF
   plugs in the same way) gets gated pairs scored by
   ``P_D · e · Z_position · Z_coherency / (λ (1 − P_D))`` ([C] eq. 14–16).
3. **The measurement is a foot, not the person** (legs mode,
   ``detections.kind == "foot"``).  A stance foot lies up to half a step ahead
   of or behind the body centre and half a step width to the side, and left
   and right feet alternate.  Each pair's measurement noise is therefore the
   detector's covariance plus a foot-offset covariance aligned with the
   track's heading (``sigma_along`` along, ``sigma_across`` across; isotropic
   below ``heading_speed``) — see :func:`~crowdscan.tracking.likelihood.foot_noise`.
   The Kalman mean then averages successive left/right feet, and it is the
   mean that is reported: **the person's position is the filtered centre of
   their stance feet**, not the last foot.  Bodies-mode measurements are body
   centres and get no extra noise.
4. **Body centres** (legs mode, beyond [C]).  A stance foot comes about
   twice a second; between them the person's legs are in every frame.  After
   the association each foreground point of the frame within ``body_radius``
   of a track's body position goes to the *nearest* track, and the centroid
   of a track's points is a measurement of its body centre (``body_sigma``),
   the state moved back by ``foot_lead`` (a linear map: exact).  The split by
   nearest track keeps people who walk side by side apart, and the frame-rate
   measurements keep the velocity right between the feet.  Measured on
   ``hall`` (60 s, seed 1, RBMC-DAF), with the rules below: MOTP 0.140 →
   0.064 m, ID switches 54 → 10, [C] success ratio 61 → 89 %.  The stateful
   association conditions its own beliefs on the same measurements
   (:meth:`AssociationStrategy.observe`).
   Two tracks on one walker's two legs — a newborn one on a tracked person's
   other leg — would each keep their leg's points; they lie one behind the
   other on the common heading and merge (``inline_*``).
5. **Keep-alive of standing people.**  A standing person yields no new
   maxima, only persisting ones (``new == False``).  Each persisting maximum
   supports the nearest track (by its position or its last foot) within
   ``keepalive_radius`` (one track per
   maximum, so a coasting track cannot live off a neighbour's feet).  Support
   resets the deletion clock; it is not a motion update — except when a
   track has had no new foot for ``stand_after`` seconds (longer than a slow
   step): then the centroid of its supporting maxima is a weak position
   measurement (``stand_sigma``), which brings a person who stopped to rest
   and their velocity to zero.
6. **Score, confirmation, existence.**  Each track carries a log-likelihood
   ratio score (sequential probability ratio test): birth at ``birth_score
   + ln e``; a hit adds the pair's log posterior odds (capped at
   ``hit_score_cap``), so a foot that lies in one *coherent* region of the
   accumulated image with the previous one counts and one across empty floor
   (``Z_coherency`` ≈ floor) subtracts; a frame without any support adds
   ``ln(1 − P_D)``.  A tentative track is confirmed when its score reaches
   ``confirm_score`` with at least ``min_confirm_hits`` measurements — i.e.
   on coherent support, not on a count (SPEC.md §5.6a) — or when it is
   ``confirm_stationary`` seconds old (``start_confirm`` for a person there
   from the start or a track that has walked ``walk_distance``) and
   keep-alive support (``support_rate`` per second, optionally only in frames
   that show both feet, ``stand_feet``) has brought the score to
   ``confirm_score``.  The
   reported existence is ``1/(1 + e^{−score})``; in bodies mode the
   measurements' existence (from [R]'s segment / object probabilities)
   enters every hit through ``ln e``.
7. **Reporting and deletion.**  A confirmed track is reported while its
   last support is at most ``report_coast`` old; it ends after no support
   (hit or keep-alive) for ``max_coast`` seconds (longer than the slowest step).  Tentative: no hit
   for ``tentative_coast`` seconds or score below ``tentative_delete_score``.
   Duplicates: of two tracks closer than ``merge_distance`` for
   ``merge_time``, the younger ends; of two within ``duplicate_radius``, the
   one that has had no hit for ``duplicate_after`` while the other had one
   ends (a person's left and right feet must not feed two tracks) — for two
   confirmed tracks only if they move alike (``duplicate_speed``): a person
   standing still never has a hit, and a walker passing them is not their
   duplicate.
8. **Birth** from unassigned new measurements farther than
   ``birth_exclusion`` from every track's position and last foot (the other foot of a tracked person
   is not a new person); new measurements closer than that to each other
   (two feet seen at once) give one birth at their mean.

Per-frame probability of detection: in legs mode a walking person lands a new
foot ``step_rate`` times a second, so ``P_D = 1 − exp(−step_rate · dt)``;
otherwise ``P_D = p_detect``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from crowdscan.geometry import BRUTE_PAIRS, close_pairs, squared_distances
from crowdscan.params import check
from crowdscan.tracking import kalman
from crowdscan.tracking.association import (
    AssociationProblem,
    AssociationStrategy,
    IndependentMAP,
)
from crowdscan.tracking.likelihood import Coherency, clutter_density, foot_noise
from crowdscan.types import (
    NS_PER_S,
    BoolArray,
    Detections,
    FloatArray,
    IntArray,
    Track,
    TrackEstimate,
    TrackStatus,
    isotropic_covariances,
)

_TENTATIVE, _CONFIRMED = 0, 1


@dataclass(frozen=True)
class TrackerParams:
    """Parameters of track management and of the filters (SPEC.md §5.1–5.3, §5.6).

    Parameters
    ----------
    q : float
        Process noise spectral density of the constant-velocity model,
        m² s⁻³ (default 0.1: people walk steadily, and the sparse, ±10 cm
        alternating foot measurements must not shake the velocity).
    velocity_var : float
        Prior velocity variance of a new track, (m/s)² (default 1.0).
    gate_d2 : float
        Mahalanobis² gate (default 11.8, the 99.7 % point of χ²₂ — "3 σ").
    gate_distance : float
        Euclidean gate cap, metres (default 1.2: more than a long stride
        plus foot offsets at 2 steps per second).
    step_rate : float
        New stance feet per second of a walking person, legs mode (default 1.8).
    min_step_interval : float
        Legs mode: for this long after a hit a track expects no new foot
        (``P_D`` = 1e-6), seconds (default 0.1: the same landing reported
        twice as the maximum settles is not a step; a fast step takes 0.4 s).
        A frame counts as inside the interval only when it is earlier than
        ``min_step_interval − dt/2`` (``dt`` = this frame's interval), so that
        stamp jitter cannot make the interval swallow the next frame at a low
        scan rate: at 10 Hz the frame 0.1 s after a hit is open, at 30 Hz the
        two frames within 0.083 s are closed.
    min_step_length : float
        Legs mode: a hit closer than this to the track's last foot, or to the
        foot before it, adds no score and is no step, metres (default 0.15: a
        step moves the foot and a stride moves it further; flickering static
        clutter re-appears in place, or alternates between two spots — two
        legs of a chair).  0 disables.
    p_detect : float
        Per-frame detection probability of a person for non-foot measurements
        (default 0.9).
    sigma_along, sigma_across : float
        Foot offset from the body centre along / across the heading, metres
        (defaults 0.2 and 0.1; legs mode only).
    heading_speed : float
        Speed (m/s) above which the heading is trusted for the foot noise
        (default 0.3).
    foot_lead : float
        Seconds by which a newly reported stance foot leads the body (legs
        mode): a foot lands ahead of the body, which passes over it at
        mid-stance (≈ 0.3 s after landing); the detector reports it ≈ 0.1 s
        after landing, so the foot marks where the body will be ``foot_lead``
        later (default 0.2).  0 disables.
    clutter : float
        Clutter intensity λ in m⁻²; 0 = ``expected_clutter / area`` with the
        area given to the tracker (default 0).
    expected_clutter : float
        False new measurements per frame over the covered area (default 2.0).
    coherency_floor : float
        Smallest ``Z_coherency`` used (default 1e-3).
    clutter_coherency : float
        ``Z_coherency`` expected of a line to a clutter measurement (or to
        another person's foot); the cue enters as ``Z_coherency /
        clutter_coherency`` (default 0.01: a line over mostly empty floor.
        Between two feet of one person the line crosses the swing foot's
        path, which the accumulated image holds only at the frames' samples:
        at 10 Hz those are ~0.3 m apart, so a true line's ``Z_coherency`` is
        ≈ 0.02–0.1 where at 30 Hz it is ≈ 0.1; 0.05 vetoed a third of the true
        pairs at 10 Hz).
    birth_score, confirm_score, tentative_delete_score : float
        Log-likelihood-ratio score at birth, for confirmation, and below which
        a tentative track ends (defaults 0, 4, −3).
    hit_score_cap : float
        Largest score gain from one hit (default 3: one very sharp foot
        cannot confirm a track alone).
    score_max : float
        Scores are capped here, so existence can drop again (default 10).
    support_rate : float
        Score gained per second of keep-alive support by persisting maxima
        (a stance foot that stays where the track's foot landed is evidence of
        a person, not of clutter that flickers); default 1.5 per second.
    min_confirm_hits : int
        Measurements needed (birth included) for confirmation by score; in legs
        mode only hits that moved the foot by ``min_step_length`` count
        (default 2: two successive coherent feet).
    confirm_stationary : float
        A tentative track this old (seconds) whose score has reached
        ``confirm_score`` on keep-alive support (``support_rate``) is confirmed
        without a second foot (a person standing from the start); 0 disables
        (default 3.0).
    start_window, start_confirm : float
        A track born within ``start_window`` seconds of the tracker's first
        frame (default 0.5; after a reset too) is someone who was there when
        the recording began: it is confirmed standing after ``start_confirm``
        seconds (default 1.5) instead of ``confirm_stationary``, its
        keep-alive score gain scaled by ``confirm_stationary /
        start_confirm`` — the same evidence, gathered faster.  People
        standing at the start were otherwise reported only after 3.2 s
        (``hall``: 12 of 123 trajectories "missed" by [C]'s criterion); a
        leftover of the background that appears later, out of nothing and
        without walking in, still needs the full ``confirm_stationary`` (on
        the real demo bag one such leftover otherwise showed as a 4th track
        in 5 % of the frames).  ``start_confirm`` 0 disables.
    walk_distance : float
        A tentative track now farther than this from where it was born is
        walking and gets the same fast confirmation on keep-alive support,
        metres (default 0.5).  With one sparse scanner a walker's feet often
        do not make two coherent steps; support that moves along with the
        track is a person, a leftover stays put (robustness set-ups, one
        361-beam scanner at 15 / 30 / 40 Hz: MOTA +0.04 / +0.02 / +0.02).
    max_coast : float
        A confirmed track without any support for this long ends, seconds
        (default 1.5: longer than the slowest step).
    tentative_coast : float
        A tentative track without a hit for this long ends, seconds (default 1.0).
    report_coast : float
        A confirmed track is reported only while its last support (hit or
        keep-alive) is at most this old, seconds (default 0.3); it lives on
        unreported until ``max_coast`` to be picked up again.  On ``hall``
        99 % of the track-frames on a person had support within 0.3 s and
        two thirds of the false ones had not.
    keepalive_radius : float
        A persisting maximum within this distance of a track's position or of
        its last foot supports the nearest such track, metres (default 0.45:
        half a step plus a foot).
    stand_after : float
        Seconds without a new foot after which persisting maxima update the
        position (default 1.2: longer than a step, and longer than a walking
        person's last stance foot persists, so that a walker's old foot does
        not pull the track back).
    stand_sigma : float
        Standard deviation of that keep-alive position measurement, metres
        (default 0.15).
    birth_exclusion : float
        No birth within this distance of an existing track's position or last
        foot, metres (default 0.5: a step width plus half a step).
    min_birth_existence : float
        Measurements less likely than this to be real give no birth (default 0.3).
    merge_distance : float
        Tracks closer than this are duplicates, metres (default 0.25).
    merge_time : float
        …after being that close for this long, seconds (default 0.3).
    duplicate_radius, duplicate_after : float
        A track without a hit for ``duplicate_after`` seconds (default 1.0)
        within ``duplicate_radius`` metres (default 0.35) of a track that had a
        hit since is a duplicate of the same person and ends (one person's
        left and right feet must not feed two tracks); radius 0 disables.
        With the body-centre measurements a person's second track no longer
        drifts far; 0.5 also ended people standing 0.45 m from a neighbour
        who had just stepped (``hall``: 14 → 10 ID switches at 0.35,
        ``corridor`` 62 → 33).
    duplicate_speed : float
        Legs mode: two confirmed tracks are duplicates (``duplicate_radius``) or merge
        (``merge_distance``) only if their velocities differ by less than
        this, m/s (default 0.5): a duplicate on one person's second foot
        stream moves with the person, whereas a person standing still (who
        lands no new foot, so never has a hit) next to a walker passing by
        is a second person.  0 disables the condition.
    stand_feet : int
        A track that has never walked (fewer than ``min_confirm_hits``
        steps) gains keep-alive score (``support_rate``) only in frames in
        which at least this many persisting maxima support it (default 1 =
        any support).  2 asks for both feet of a person standing still: it
        halves the static tracks on one-spot leftovers of the background on
        the real demo bag (6 → 3) but also loses people whose two feet give
        one maximum (``hall``: MOTA 0.850 → 0.826).
    backward_tolerance : float
        A stamp at most this far back is processed without prediction; further
        back resets the tracker, seconds (default 0.1).
    body_radius : float
        Legs mode, body-centre measurement: every foreground point of the
        frame within this distance of a track's body position goes to the
        nearest such track, and the centroid of a track's points measures its
        body centre, metres (default 0.6: half the spacing of people walking
        side by side plus a leg; the nearest-track split, not the radius,
        keeps neighbours apart — 0.3–0.4 cut a walker's trailing leg off and
        lost 0.04 MOTA on ``hall``).  0 disables.
    body_sigma : float
        Standard deviation of that measurement, metres (default 0.15: the
        visible legs' centroid wanders by up to half a step as one leg hides
        the other; 0.10 over-trusted it, ``hall`` 30 vs 17 ID switches).
    body_min_points : int
        Fewest points for a body-centre measurement (default 3).
    inline_distance, inline_across, inline_age : float
        Legs mode: two tracks closer than ``inline_distance`` (default 0.5 m),
        less than ``inline_across`` apart across their common heading
        (default 0.3 m; headings within 45°, walking at least
        ``heading_speed``), the younger born less than ``inline_age`` ago
        (default 2 s), are one walker's two legs — a newborn track on a
        tracked person's other leg, which the body-points split would
        otherwise keep apart — and merge like ``merge_distance`` pairs.
        ``inline_distance`` ≤ ``merge_distance`` disables.
    """

    q: float = 0.1
    velocity_var: float = 1.0
    gate_d2: float = 11.8
    gate_distance: float = 1.2
    step_rate: float = 1.8
    min_step_interval: float = 0.1
    min_step_length: float = 0.15
    p_detect: float = 0.9
    sigma_along: float = 0.2
    sigma_across: float = 0.1
    heading_speed: float = 0.3
    foot_lead: float = 0.1
    clutter: float = 0.0
    expected_clutter: float = 2.0
    coherency_floor: float = 1e-3
    clutter_coherency: float = 0.01
    birth_score: float = 0.0
    confirm_score: float = 4.0
    tentative_delete_score: float = -3.0
    hit_score_cap: float = 3.0
    score_max: float = 10.0
    support_rate: float = 1.5
    min_confirm_hits: int = 2
    confirm_stationary: float = 3.0
    start_window: float = 0.5
    start_confirm: float = 1.5
    walk_distance: float = 0.5
    max_coast: float = 1.5
    tentative_coast: float = 1.0
    report_coast: float = 0.3
    keepalive_radius: float = 0.45
    stand_after: float = 1.2
    stand_sigma: float = 0.15
    birth_exclusion: float = 0.5
    min_birth_existence: float = 0.3
    merge_distance: float = 0.25
    merge_time: float = 0.3
    inline_distance: float = 0.5
    inline_across: float = 0.3
    inline_age: float = 2.0
    duplicate_radius: float = 0.35
    duplicate_after: float = 1.0
    duplicate_speed: float = 0.5
    stand_feet: int = 1
    backward_tolerance: float = 0.1
    body_radius: float = 0.6
    body_sigma: float = 0.15
    body_min_points: int = 3

    def __post_init__(self) -> None:
        positive = ("q", "velocity_var", "gate_d2", "gate_distance", "step_rate",
                    "sigma_along", "sigma_across", "heading_speed", "expected_clutter",
                    "max_coast", "tentative_coast", "report_coast", "stand_sigma", "hit_score_cap",
                    "body_sigma")
        for name in positive:
            value = getattr(self, name)
            check(math.isfinite(value) and value > 0, f"tracker.{name} = {value} must be > 0")
        non_negative = ("support_rate", "start_window", "start_confirm", "min_step_interval",
                        "min_step_length", "foot_lead", "clutter", "confirm_stationary",
                        "keepalive_radius", "stand_after", "birth_exclusion", "merge_distance",
                        "merge_time", "duplicate_radius", "duplicate_after", "duplicate_speed",
                        "backward_tolerance", "body_radius", "inline_distance",
                        "inline_across", "inline_age")
        for name in non_negative:
            value = getattr(self, name)
            check(math.isfinite(value) and value >= 0, f"tracker.{name} = {value} must be >= 0")
        check(0.0 < self.p_detect < 1.0, f"tracker.p_detect = {self.p_detect} must be in (0, 1)")
        check(0.0 < self.clutter_coherency <= 1.0,
              f"tracker.clutter_coherency = {self.clutter_coherency} must be in (0, 1]")
        check(0.0 < self.coherency_floor <= 1.0,
              f"tracker.coherency_floor = {self.coherency_floor} must be in (0, 1]")
        check(0.0 <= self.min_birth_existence <= 1.0,
              f"tracker.min_birth_existence = {self.min_birth_existence} must be in [0, 1]")
        check(self.tentative_delete_score < self.birth_score < self.confirm_score
              <= self.score_max,
              "tracker: need tentative_delete_score < birth_score < confirm_score <= score_max, "
              f"got {self.tentative_delete_score}, {self.birth_score}, {self.confirm_score}, "
              f"{self.score_max}")
        check(self.min_confirm_hits >= 1,
              f"tracker.min_confirm_hits = {self.min_confirm_hits} must be >= 1")
        check(self.stand_feet >= 1, f"tracker.stand_feet = {self.stand_feet} must be >= 1")
        check(self.body_min_points >= 1,
              f"tracker.body_min_points = {self.body_min_points} must be >= 1")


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
        ``params.clutter`` is 0 (see
        :func:`~crowdscan.tracking.likelihood.covered_area`); default 100 m².

    Notes
    -----
    The algorithm and every behaviour at the edges (time jumps, standing
    people, the foot-vs-person model) are described in the module docstring.
    """

    def __init__(self, params: TrackerParams | None = None,
                 association: AssociationStrategy | None = None, area: float = 100.0) -> None:
        self.params = params or TrackerParams()
        self.association: AssociationStrategy = association or IndependentMAP()
        self.clutter = (self.params.clutter if self.params.clutter > 0
                        else clutter_density(area, self.params.expected_clutter))
        self._next_id = 1
        self.time_ns: int | None = None
        self.resets = 0
        self._lead = 0.0
        self._foot = False
        self._first_ns = 0
        self._clear()

    # ----------------------------------------------------------------- state
    def _clear(self) -> None:
        self.ids: IntArray = np.zeros(0, np.int64)
        self.mean: FloatArray = np.zeros((0, 4))
        self.cov: FloatArray = np.zeros((0, 4, 4))
        self.anchor: FloatArray = np.zeros((0, 2))
        self.anchor2: FloatArray = np.zeros((0, 2))
        self.score: FloatArray = np.zeros(0)
        self.status: IntArray = np.zeros(0, np.int64)
        self.hits: IntArray = np.zeros(0, np.int64)
        self.steps: IntArray = np.zeros(0, np.int64)
        self.born_ns: IntArray = np.zeros(0, np.int64)
        self.last_hit_ns: IntArray = np.zeros(0, np.int64)
        self.last_support_ns: IntArray = np.zeros(0, np.int64)
        self.support_since_ns: IntArray = np.zeros(0, np.int64)
        self.close_since_ns: IntArray = np.zeros(0, np.int64)
        self.origin: FloatArray = np.zeros((0, 2))

    _FIELDS = ("ids", "mean", "cov", "anchor", "anchor2", "score", "status", "hits", "steps",
               "born_ns", "last_hit_ns", "last_support_ns", "support_since_ns", "close_since_ns",
               "origin")

    def _keep(self, keep: BoolArray) -> None:
        for name in self._FIELDS:
            setattr(self, name, getattr(self, name).compress(keep, axis=0))

    def _append(self, xy: FloatArray, R: FloatArray, anchor: FloatArray, score: FloatArray,
                now: int) -> None:
        k = xy.shape[0]
        if k == 0:
            return
        mean = np.zeros((k, 4))
        mean[:, 0:2] = xy
        new = {
            "ids": np.arange(self._next_id, self._next_id + k, dtype=np.int64),
            "mean": mean,
            "cov": kalman.initial_covariance(R, self.params.velocity_var),
            "anchor": anchor,
            "anchor2": anchor.copy(),
            "score": score,
            "status": np.full(k, _TENTATIVE, np.int64),
            "hits": np.ones(k, np.int64),
            "steps": np.ones(k, np.int64),
            "born_ns": np.full(k, now, np.int64),
            "last_hit_ns": np.full(k, now, np.int64),
            "last_support_ns": np.full(k, now, np.int64),
            "support_since_ns": np.full(k, now, np.int64),
            "close_since_ns": np.full(k, -1, np.int64),
            "origin": xy.copy(),
        }
        self._next_id += k
        for name in self._FIELDS:
            setattr(self, name, np.concatenate([getattr(self, name), new[name]]))

    def reset(self) -> None:
        """End every track (ids keep counting up) and forget the time."""
        self._clear()
        self.time_ns = None
        self.association.reset()
        self.resets += 1

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def tracks(self) -> list[Track]:
        """The live tracks (tentative and confirmed) as :class:`~crowdscan.types.Track`."""
        out: list[Track] = []
        for j in range(len(self)):
            status: TrackStatus = "confirmed" if self.status[j] == _CONFIRMED else "tentative"
            out.append(Track(int(self.ids[j]), self.mean[j].copy(), self.cov[j].copy(),
                             float(_sigmoid(self.score[j:j + 1])[0]), status,
                             int(self.born_ns[j]), int(self.last_hit_ns[j]), int(self.hits[j])))
        return out

    # ------------------------------------------------------------------ step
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
            Legs mode: the frame's foreground points (world frame), for the
            body-centre measurements (``body_radius``); without them only
            the feet update the tracks.

        Returns
        -------
        tuple of TrackEstimate
            Confirmed tracks, in id order: person position and velocity,
            covariance, existence probability.
        """
        p = self.params
        now = int(detections.stamp_ns)
        if self.time_ns is not None and now < self.time_ns:
            if self.time_ns - now <= p.backward_tolerance * NS_PER_S:
                now = self.time_ns
            else:
                self.reset()
        dt = 0.0 if self.time_ns is None else (now - self.time_ns) / NS_PER_S
        if self.time_ns is None:
            self._first_ns = now
        self.time_ns = now

        self._expire(now)
        if len(self):
            prior_mean, prior_cov = self.mean, self.cov
            self.mean, self.cov = kalman.predict(prior_mean, prior_cov, dt, p.q)
        else:
            prior_mean, prior_cov = self.mean, self.cov

        foot = detections.kind == "foot"
        self._lead = p.foot_lead if foot else 0.0
        self._foot = foot
        new_idx = detections.new.nonzero()[0]
        # take / compress along axis 0: numpy's fancy indexing of 2-D and 3-D arrays
        # costs several times more per call (the same copies)
        z = detections.xy.take(new_idx, axis=0)
        R_meas = detections.cov.take(new_idx, axis=0)
        existence = detections.existence[new_idx]
        n = len(self)
        # P_D is one value for every track (clipped to [1e-6, 1 − 1e-6] as a Python
        # float: the same comparisons as np.clip on the filled array) except 1e-6 on
        # the tracks inside their step interval
        pd = np.empty(n)
        if foot:
            # frames may be irregular; a long gap gives the person time to land a foot
            pd.fill(min(max(1.0 - math.exp(-p.step_rate * max(dt, 1e-3)), 1e-6), 1.0 - 1e-6))
            # nobody lands two feet within a fraction of a second: right after a
            # hit a new measurement near the track is almost surely someone else's
            # (less half a frame: the interval must not swallow the next frame of a
            # slow scanner through stamp jitter)
            closed = (p.min_step_interval - 0.5 * dt) * NS_PER_S
            pd[now - self.last_hit_ns < closed] = 1e-6
            R_target = foot_noise(self.mean[:, 2:4], p.sigma_along, p.sigma_across,
                                  p.heading_speed)
        else:
            pd.fill(min(max(p.p_detect, 1e-6), 1.0 - 1e-6))
            R_target = np.zeros((n, 2, 2))

        if n:
            dts = np.empty(n)
            dts.fill(dt)
            problem = AssociationProblem(
                ids=self.ids, prior_mean=prior_mean, prior_cov=prior_cov,
                dt=dts, q=p.q, mean=self.mean, cov=self.cov, anchor=self.anchor,
                z=z, R_meas=R_meas, R_target=R_target, existence=existence,
                coherency=coherency, p_detect=pd, clutter=self.clutter,
                gate_d2=p.gate_d2, gate_dist=p.gate_distance,
                coherency_floor=p.coherency_floor, clutter_coherency=p.clutter_coherency)
            result = self.association.associate(problem)
            assigned = result.assigned
            self.mean, self.cov = result.mean, result.cov
            hit = assigned >= 0
            # the few hit rows by index: one nonzero instead of a mask per array
            hr = hit.nonzero()[0]
            if hr.size:
                self._score_hits(hr, z, existence, assigned[hr], result.log_ratio[hr], now,
                                 foot)
        else:
            assigned = np.zeros(0, np.int64)
            hit = np.zeros(0, bool)

        kept, feet = self._keepalive(detections, now, hit)
        supported = hit | kept
        if p.support_rate > 0:
            # optionally, a track that never walked is a person standing still
            # only if both feet are seen: a static leftover maximum is one spot
            # (with stand_feet 1, the default, every kept track has its one foot)
            gain = kept & ~hit
            if p.stand_feet > 1:
                gain &= (feet >= p.stand_feet) | (self.steps >= p.min_confirm_hits)
            gains = gain.nonzero()[0]
            if gains.size:
                rate = np.where(self._fast_confirm(gains),
                                p.support_rate * self._start_speedup(), p.support_rate)
                self.score[gains] += rate * dt
        self.last_support_ns[supported] = now
        unsupported = (~supported).nonzero()[0]
        self.support_since_ns[unsupported] = now
        self.score[unsupported] += np.log1p(-pd[unsupported])
        np.minimum(self.score, p.score_max, out=self.score)
        if foot and points is not None and p.body_radius > 0:
            self._body_update(points)

        self._confirm(now)
        self._merge(now)
        self._delete_tentative()
        self._birth(z, R_meas, existence, assigned, now, foot)
        return self.estimates()

    def _score_hits(self, rows: IntArray, z: FloatArray, existence: FloatArray, cols: IntArray,
                    log_ratio: FloatArray, now: int, foot: bool) -> None:
        """Hit bookkeeping: tracks ``rows`` took measurements ``cols`` (module docstring, 6)."""
        p = self.params
        self.hits[rows] += 1
        self.last_hit_ns[rows] = now
        zh = z.take(cols, axis=0)
        last = self.anchor.take(rows, axis=0)
        d = zh - last
        step = np.hypot(d[:, 0], d[:, 1])
        # a stride (this foot against the one before last) must move too:
        # static clutter that flickers between two spots alternates A, B, A
        d = zh - self.anchor2.take(rows, axis=0)
        stride = np.hypot(d[:, 0], d[:, 1])
        self.anchor2[rows] = last
        self.anchor[rows] = zh
        # the cap bounds the kinematic evidence of one hit; the measurement's
        # own existence ([R] probabilities in bodies mode) always counts
        log_e = np.log(np.minimum(np.maximum(existence[cols], 1e-9), 1.0))
        gain = np.minimum(log_ratio - log_e, p.hit_score_cap)
        if foot and p.min_step_length > 0:
            # a foot that lands where the last one was is not a step: flickering
            # static clutter re-appears in place, a walking person moves on
            moved = (step >= p.min_step_length) & (stride >= p.min_step_length)
            gain = np.where(moved, gain, np.minimum(gain, 0.0))
            self.steps[rows[moved]] += 1
        else:
            self.steps[rows] += 1
        self.score[rows] += gain + log_e

    def estimates(self) -> tuple[TrackEstimate, ...]:
        """The confirmed tracks now (supported within ``report_coast``), as TrackEstimates."""
        shown = self.status == _CONFIRMED
        if self.time_ns is not None:
            # a track coasting without any support is kept for re-acquisition but not
            # shown: almost every track that is on a person had support just now
            shown &= self.time_ns - self.last_support_ns <= self.params.report_coast * NS_PER_S
        conf = shown.nonzero()[0]
        ex = _sigmoid(self.score[conf])
        mean, cov = self.mean.take(conf, axis=0), self.cov.take(conf, axis=0)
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
        for est, i, mk, ck, e in zip(out, self.ids[conf].tolist(), mean, cov, ex.tolist(),
                                     strict=True):
            fields = est.__dict__
            fields["id"] = i
            fields["state"] = mk
            fields["cov"] = ck
            fields["existence"] = e
        return tuple(out)

    # -------------------------------------------------------------- stages
    def _expire(self, now: int) -> None:
        """Delete tracks whose support is too old (before predicting them further)."""
        if not len(self):
            return
        p = self.params
        # a tentative track lives on hits, or on keep-alive support (a person
        # standing from the start has only persisting maxima); a hit is support
        # too (last_support_ns >= last_hit_ns), so one clock serves both, each
        # status with its own limit
        limit = np.where(self.status == _CONFIRMED, p.max_coast * NS_PER_S,
                         p.tentative_coast * NS_PER_S)
        stale = now - self.last_support_ns > limit
        if np.count_nonzero(stale):
            self._keep(~stale)

    def _keepalive(self, det: Detections, now: int, hit: BoolArray
                   ) -> tuple[BoolArray, IntArray]:
        """Persisting maxima support their nearest track; standing tracks get a weak update.

        Returns which tracks are supported and by how many maxima each.
        """
        p = self.params
        n = len(self)
        persist = ~det.new
        if n == 0 or not np.count_nonzero(persist) or p.keepalive_radius <= 0:
            return np.zeros(n, bool), np.zeros(n, np.int64)
        pts = det.xy.compress(persist, axis=0)
        r = p.keepalive_radius
        # near the track's position or its last foot: a person who stops has
        # their feet behind the coasting prediction
        # one search over positions and last feet: index k < n is track k's position,
        # k >= n its last foot (an exact tie goes to the lowest index)
        ref = np.concatenate([self.mean[:, 0:2], self.anchor])
        owner, ok = _nearest_within(pts, ref, r)
        if not np.count_nonzero(ok):
            return np.zeros(n, bool), np.zeros(n, np.int64)
        owner = owner[ok]
        # a last foot's index k + n to its track's k (one remainder, k < 2n)
        owner %= n
        pts = pts.compress(ok, axis=0)
        count = np.bincount(owner, minlength=n)
        supported = count > 0
        rows = (supported & ~hit & (now - self.last_hit_ns > p.stand_after * NS_PER_S)
                ).nonzero()[0]
        if rows.size:
            self.mean[rows], self.cov[rows] = kalman.update(
                self.mean.take(rows, axis=0), self.cov.take(rows, axis=0),
                _centroids(owner, pts, count, rows),
                _isotropic(rows.size, p.stand_sigma))
        return supported, count

    def _body_update(self, xy: FloatArray) -> None:
        """Body-centre measurements from this frame's foreground points (module docstring, 4).

        Parameters
        ----------
        xy : (N, 2) ndarray
            The frame's foreground points, world frame.

        Notes
        -----
        The state ``x`` leads the body by ``foot_lead`` (``τ``): the body is
        ``F(−τ) x``, so the update is done on ``F(−τ) x, F(−τ) P F(−τ)ᵀ`` with
        ``H = [I 0]`` and mapped back by ``F(τ)`` — no process noise, exact.
        """
        p = self.params
        n = len(self)
        if n == 0 or xy.shape[0] == 0:
            return
        lead = self._lead
        body = self.mean[:, 0:2] - lead * self.mean[:, 2:4]
        owner, ok = _nearest_within(xy, body, p.body_radius)
        owner = owner[ok]
        pts = xy.compress(ok, axis=0)
        cnt = np.bincount(owner, minlength=n)
        rows = (cnt >= p.body_min_points).nonzero()[0]
        if rows.size == 0:
            return
        centre = _centroids(owner, pts, cnt, rows)
        R = _isotropic(rows.size, p.body_sigma)
        # the strategy updates the tracks (RBMC-DAF its groups' particles too, in
        # the same batch of Kalman updates)
        self.mean[rows], self.cov[rows] = self.association.observe(
            self.ids.take(rows), centre, R, lead=lead, q=p.q,
            mean=self.mean.take(rows, axis=0), cov=self.cov.take(rows, axis=0))

    def _confirm(self, now: int) -> None:
        p = self.params
        # the few tentative rows only (every test below is per track)
        tent = (self.status == _TENTATIVE).nonzero()[0]
        if not tent.size:
            return
        score = self.score.take(tent)
        scored = score >= p.confirm_score
        by_score = scored & (self.steps.take(tent) >= p.min_confirm_hits)
        if p.confirm_stationary > 0:
            # a person standing from the start lands no second foot: a track that has
            # lived long enough on keep-alive support with a confirming score
            wait = np.where(self._fast_confirm(tent),
                            p.confirm_stationary / self._start_speedup(), p.confirm_stationary)
            by_score |= (now - self.born_ns.take(tent) >= wait * NS_PER_S) & scored
        self.status[tent.compress(by_score)] = _CONFIRMED

    def _fast_confirm(self, rows: IntArray) -> BoolArray:
        """Which tracks of ``rows`` are confirmed on support after ``start_confirm``: there
        when the recording began (born within ``start_window`` of the first frame) or walking."""
        p = self.params
        if p.start_confirm <= 0:
            return np.zeros(rows.size, bool)
        out: BoolArray = self.born_ns.take(rows) - self._first_ns <= p.start_window * NS_PER_S
        # or walking: it has moved from where it was born (a leftover of the
        # background stays put)
        d = self.mean.take(rows, axis=0)[:, 0:2] - self.origin.take(rows, axis=0)
        out |= np.hypot(d[:, 0], d[:, 1]) >= p.walk_distance
        return out

    def _start_speedup(self) -> float:
        p = self.params
        return max(p.confirm_stationary / p.start_confirm, 1.0) if p.start_confirm > 0 else 1.0

    def _merge(self, now: int) -> None:
        """End the younger of two tracks that stay closer than ``merge_distance``."""
        p = self.params
        n = len(self)
        if n < 2 or p.merge_distance <= 0:
            return
        # every use of the pairs below is symmetric in a pair's two tracks and
        # independent of the pairs' order
        reach = max(p.merge_distance, p.inline_distance, p.duplicate_radius)
        pairs_within = _pair_finder(self.mean[:, 0:2], reach)
        if not pairs_within(reach).size:
            # nobody within any of the radii (often): every closeness clock
            # stops and nothing ends
            self.close_since_ns.fill(-1)
            return
        pairs = self._comoving(pairs_within(p.merge_distance))
        if self._foot and p.inline_distance > p.merge_distance:
            pairs = np.concatenate([pairs, self._inline(pairs_within(p.inline_distance), now)])
        due = np.zeros(n, bool)
        if pairs.size:
            i, j = pairs[:, 0], pairs[:, 1]
            # the older (confirmed first, then earlier birth, then lower id) survives
            i_older = np.lexsort((-self.ids, -self.born_ns, self.status))
            rank = np.empty(n, np.int64)
            rank[i_older] = np.arange(n)
            close = np.zeros(n, bool)
            close[np.where(rank[i] < rank[j], i, j)] = True
            fresh = close & (self.close_since_ns < 0)
            self.close_since_ns[fresh] = now
            self.close_since_ns[~close] = -1
            # a tentative track on top of another one is a second foot: end it at once
            due = close & ((now - self.close_since_ns >= p.merge_time * NS_PER_S)
                           | (self.status == _TENTATIVE))
        else:
            # nobody close: every closeness clock stops
            self.close_since_ns.fill(-1)
        if p.duplicate_radius > 0:
            # one person, two tracks (one per foot stream): the one the feet stopped
            # going to is the duplicate
            near = self._comoving(pairs_within(p.duplicate_radius))
            if near.size:
                i, j = near[:, 0], near[:, 1]
                starved = now - self.last_hit_ns > p.duplicate_after * NS_PER_S
                hi, hj = self.last_hit_ns[i], self.last_hit_ns[j]
                due[i[starved[i] & (hj > hi)]] = True
                due[j[starved[j] & (hi > hj)]] = True
        if np.count_nonzero(due):
            self._keep(~due)

    def _inline(self, pairs: IntArray, now: int) -> IntArray:
        """The comoving pairs that lie one behind the other on their common heading.

        Two tracks on one walker's two legs (each holding the body points
        nearer to it) straddle the person along the heading: one leads, one
        trails, less than ``inline_across`` apart across it.  Two people side
        by side are apart across the heading.  Each of the two follows one
        leg, which stands still and swings past in turn, so their velocities
        differ by up to twice the walking speed: only their headings are
        asked to agree (within 45°).
        """
        if pairs.size == 0:
            return pairs
        i, j = pairs[:, 0], pairs[:, 1]
        # only a young track shadowing another is a leg: two people who have
        # walked as a close couple for long each have a history of their own
        age = now - np.maximum(self.born_ns[i], self.born_ns[j])
        young = age < self.params.inline_age * NS_PER_S
        if not np.count_nonzero(young):
            # close pairs of old tracks (most frames with any): nothing to test
            out: IntArray = pairs[:0]
            return out
        pairs, i, j = pairs.compress(young, axis=0), i.compress(young), j.compress(young)
        # each track's row by one take along axis 0 (2-D fancy indexing costs more)
        mi, mj = self.mean.take(i, axis=0), self.mean.take(j, axis=0)
        vi, vj = mi[:, 2:4], mj[:, 2:4]
        v = 0.5 * (vi + vj)
        speed = np.hypot(v[:, 0], v[:, 1])
        agree = np.einsum("ki,ki->k", vi, vj) > math.sqrt(0.5) * np.hypot(*vi.T) * np.hypot(*vj.T)
        d = mi[:, 0:2] - mj[:, 0:2]
        across = np.abs(d[:, 0] * v[:, 1] - d[:, 1] * v[:, 0]) / np.maximum(speed, 1e-9)
        inline: IntArray = pairs.compress(agree & (speed >= self.params.heading_speed)
                                          & (across < self.params.inline_across), axis=0)
        return inline

    def _comoving(self, pairs: IntArray) -> IntArray:
        """The ``(K, 2)`` track pairs that may be one person.

        A pair of confirmed tracks qualifies only if their velocities differ by
        less than ``duplicate_speed``; a pair with a tentative track always does
        (a newborn track's velocity is not known yet).
        """
        limit = self.params.duplicate_speed
        if limit <= 0 or pairs.size == 0 or not self._foot:
            # bodies mode: a person standing still is measured every frame, so
            # the hit-starved-duplicate rule cannot hit them
            return pairs
        i, j = pairs[:, 0], pairs[:, 1]
        dv = self.mean.take(i, axis=0)[:, 2:4] - self.mean.take(j, axis=0)[:, 2:4]
        both = (self.status[i] == _CONFIRMED) & (self.status[j] == _CONFIRMED)
        out: IntArray = pairs.compress(~both | (np.einsum("ki,ki->k", dv, dv) < limit * limit),
                                       axis=0)
        return out

    def _delete_tentative(self) -> None:
        bad = (self.status == _TENTATIVE) & (self.score < self.params.tentative_delete_score)
        if np.count_nonzero(bad):
            self._keep(~bad)

    def _birth(self, z: FloatArray, R: FloatArray, existence: FloatArray,
               assigned: IntArray, now: int, foot: bool) -> None:
        p = self.params
        m = z.shape[0]
        if m == 0:
            return
        free = np.ones(m, bool)
        free[assigned[assigned >= 0]] = False
        free &= existence >= p.min_birth_existence
        if len(self) and np.count_nonzero(free) and p.birth_exclusion > 0:
            # near a track's position or its last foot: the other foot, not a person
            # (one search over both: near either is near the nearest of the union)
            free &= ~_nearest_within(z, np.concatenate([self.mean[:, 0:2], self.anchor]),
                                     p.birth_exclusion)[1]
        idx = free.nonzero()[0]
        if idx.size == 0:
            return
        seeds, members = _cluster_seeds(z[idx], existence[idx], p.birth_exclusion)
        xy = np.stack([z[idx[g]].mean(axis=0) for g in members]) if seeds.size else z[:0]
        anchor = z[idx[seeds]]
        # a foot is up to half a step from the person: widen the birth position
        cov = R[idx[seeds]] + (np.eye(2) * p.sigma_along**2 if foot else 0.0)
        score = p.birth_score + np.log(np.minimum(np.maximum(existence[idx[seeds]], 1e-9), 1.0))
        self._append(xy, cov, anchor, score, now)


def _nearest_within(pts: FloatArray, ref: FloatArray, r: float) -> tuple[IntArray, BoolArray]:
    """Index of each point's nearest reference point and whether it is closer than ``r``.

    Parameters
    ----------
    pts : (P, 2) ndarray
    ref : (N, 2) ndarray, N ≥ 1
    r : float

    Returns
    -------
    owner : (P,) ndarray of int
        Nearest row of ``ref`` (meaningful where ``ok``).
    ok : (P,) ndarray of bool
        ``‖pts − ref[owner]‖ < r``.
    """
    if ref.shape[0] * pts.shape[0] <= BRUTE_PAIRS:
        # a few dozen tracks: the squared distances to all, as the tree sums them
        # (an exact tie goes to the lowest index) — a tree build and query cost more
        d2 = squared_distances(pts, ref)
        owner: IntArray = d2.argmin(axis=1)
        # each row's minimum by flat index (a take costs half the 2-D fancy index)
        ok: BoolArray = d2.take(np.arange(0, d2.size, d2.shape[1]) + owner) < r * r
        return owner, ok
    dist, owner = cKDTree(ref).query(pts, distance_upper_bound=r)
    return owner, np.isfinite(dist)


def _pair_finder(xy: FloatArray, max_radius: float) -> Callable[[float], IntArray]:
    """``query(r)``: the ``(K, 2)`` index pairs ``i < j`` of ``xy`` (``(N, 2)``) within ``r``.

    The pairs are those of ``cKDTree(xy).query_pairs(r)`` (distance ≤ ``r``),
    for any ``r ≤ max_radius``: the pairs within the largest radius are found
    once (:func:`~crowdscan.geometry.close_pairs`), a query only filters them.
    """
    within, pair_d2 = close_pairs(xy, max_radius)

    def query(radius: float) -> IntArray:
        if not pair_d2.size:
            # nobody within the largest radius (often): no filtering
            return within
        out: IntArray = within.compress(pair_d2 <= radius * radius, axis=0)
        return out

    return query


def _centroids(owner: IntArray, pts: FloatArray, count: IntArray, rows: IntArray
               ) -> FloatArray:
    """(K, 2) mean of the points ``pts`` owned by each track of ``rows`` (``count`` per track)."""
    n = count.size
    c = count[rows]
    out: FloatArray = np.empty((rows.size, 2))
    # each column's sums divided straight into the output (np.stack's wrapper cost more)
    np.divide(np.bincount(owner, weights=pts[:, 0], minlength=n)[rows], c, out=out[:, 0])
    np.divide(np.bincount(owner, weights=pts[:, 1], minlength=n)[rows], c, out=out[:, 1])
    return out


# (k, 2, 2) read-only covariances σ² I, built once per k and σ (the same few every frame)
_isotropic = functools.lru_cache(maxsize=512)(isotropic_covariances)


def _cluster_seeds(xy: FloatArray, weight: FloatArray, radius: float
                   ) -> tuple[IntArray, Sequence[IntArray]]:
    """Greedy non-maximum suppression: strongest first, each absorbs its free neighbours."""
    order = np.argsort(-weight, kind="stable")
    taken = np.zeros(xy.shape[0], bool)
    seeds: list[int] = []
    members: list[IntArray] = []
    tree = cKDTree(xy)
    # a loop over births of one frame (a handful), not over points
    for i in order:
        if taken[i]:
            continue
        near = np.asarray(tree.query_ball_point(xy[i], radius), dtype=np.int64)
        near = near[~taken[near]]
        taken[near] = True
        seeds.append(int(i))
        members.append(near)
    return np.asarray(seeds, dtype=np.int64), members
