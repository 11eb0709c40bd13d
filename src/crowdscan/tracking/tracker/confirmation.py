"""Steps 3, 4 and 6: the sequential test that confirms a track — score, hits, support.

Each track carries a log-likelihood-ratio score (sequential probability
ratio test): a hit adds the pair's log posterior odds (capped at
``hit_score_cap``), so a foot that lies in one *coherent* region of the
accumulated image with the previous one counts and one across empty floor
(``Z_coherency`` ≈ floor) subtracts; a frame without any support adds
``ln(1 − P_D)``.  A tentative track is confirmed when its score reaches
``confirm_score`` with at least ``min_confirm_hits`` steps — on coherent
support, not on a count (SPEC.md §5.6a) — or when it is
``confirm_stationary`` seconds old (``start_confirm`` for a person there
from the start or a track that has walked ``walk_distance``) and keep-alive
support (``support_rate`` per second) has brought the score to
``confirm_score``.  In bodies mode the measurements' existence (from [R]'s
segment / object probabilities) enters every hit through ``ln e``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdscan.params import check
from crowdscan.tracking.tracker.checks import non_negative, positive
from crowdscan.tracking.tracker.detection import NewMeasurements
from crowdscan.tracking.tracker.store import CONFIRMED, TENTATIVE, TrackStore
from crowdscan.types import NS_PER_S, BoolArray, FloatArray, IntArray


@dataclass(frozen=True)
class ConfirmationParams:
    """The score and the confirmation rules (``[tracker.confirmation]``).

    Parameters
    ----------
    confirm_score : float
        Score at which a tentative track is confirmed (default 4).
    hit_score_cap : float
        Largest score gain from one hit (default 3: one very sharp foot
        cannot confirm a track alone).
    score_max : float
        Scores are capped here, so existence can drop again (default 10).
    min_confirm_hits : int
        Steps needed (birth included) for confirmation by score (default 2:
        two successive coherent feet).
    min_step_length : float
        Legs mode: a hit closer than this to the track's last foot, or to the
        foot before it, adds no score and is no step, metres (default 0.15: a
        step moves the foot and a stride moves it further; flickering static
        clutter re-appears in place, or alternates between two spots — two
        legs of a chair).  0 disables.
    support_rate : float
        Score gained per second of keep-alive support by persisting maxima
        (a stance foot that stays where the track's foot landed is evidence of
        a person, not of clutter that flickers); default 1.5 per second.
    stand_feet : int
        A track that has never walked (fewer than ``min_confirm_hits``
        steps) gains keep-alive score only in frames in which at least this
        many persisting maxima support it (default 1 = any support; 2 asks
        for both feet of a person standing still, which also loses people
        whose two feet give one maximum).
    confirm_stationary : float
        A tentative track this old (seconds) whose score has reached
        ``confirm_score`` on keep-alive support is confirmed without a second
        foot (a person standing from the start); 0 disables (default 3.0).
    start_window, start_confirm : float
        A track born within ``start_window`` seconds of the tracker's first
        frame (default 0.5; after a reset too) is someone who was there when
        the recording began: it is confirmed standing after ``start_confirm``
        seconds (default 1.5) instead of ``confirm_stationary``, its
        keep-alive score gain scaled by ``confirm_stationary /
        start_confirm`` — the same evidence, gathered faster.  A leftover of
        the background that appears later, out of nothing and without
        walking in, still needs the full ``confirm_stationary``.
        ``start_confirm`` 0 disables.
    walk_distance : float
        A tentative track now farther than this from where it was born is
        walking and gets the same fast confirmation on keep-alive support,
        metres (default 0.5): with one sparse scanner a walker's feet often
        do not make two coherent steps; support that moves along with the
        track is a person, a leftover stays put.
    """

    confirm_score: float = 4.0
    hit_score_cap: float = 3.0
    score_max: float = 10.0
    min_confirm_hits: int = 2
    min_step_length: float = 0.15
    support_rate: float = 1.5
    stand_feet: int = 1
    confirm_stationary: float = 3.0
    start_window: float = 0.5
    start_confirm: float = 1.5
    walk_distance: float = 0.5

    def __post_init__(self) -> None:
        positive(self, "hit_score_cap")
        non_negative(self, "min_step_length", "support_rate", "confirm_stationary",
                     "start_window", "start_confirm")
        check(self.confirm_score <= self.score_max,
              f"need confirm_score <= score_max, got {self.confirm_score}, {self.score_max}")
        check(self.min_confirm_hits >= 1,
              f"min_confirm_hits = {self.min_confirm_hits} must be >= 1")
        check(self.stand_feet >= 1, f"stand_feet = {self.stand_feet} must be >= 1")


class Confirmation:
    """Keeps every track's score and confirms tentative tracks on it.

    Parameters
    ----------
    params : ConfirmationParams
    """

    def __init__(self, params: ConfirmationParams) -> None:
        self.params = params
        p = params
        # the same keep-alive evidence, gathered faster by the tracks confirmed after
        # start_confirm instead of confirm_stationary
        self.speedup = (max(p.confirm_stationary / p.start_confirm, 1.0) if p.start_confirm > 0
                        else 1.0)

    def score_hits(self, tracks: TrackStore, rows: IntArray, new: NewMeasurements,
                   cols: IntArray, log_ratio: FloatArray, now: int, foot: bool) -> None:
        """Tracks ``rows`` took the new measurements ``cols`` (``log_ratio``: the pairs' odds).

        Records the hits and adds their score; in legs mode a hit whose foot
        did not move by ``min_step_length`` from the last two is no step and
        adds no score.
        """
        p = self.params
        tracks.hits[rows] += 1
        tracks.last_hit_ns[rows] = now
        zh = new.z.take(cols, axis=0)
        last = tracks.anchor.take(rows, axis=0)
        d = zh - last
        step = np.hypot(d[:, 0], d[:, 1])
        # a stride (this foot against the one before last) must move too:
        # static clutter that flickers between two spots alternates A, B, A
        d = zh - tracks.anchor2.take(rows, axis=0)
        stride = np.hypot(d[:, 0], d[:, 1])
        tracks.anchor2[rows] = last
        tracks.anchor[rows] = zh
        # the cap bounds the kinematic evidence of one hit; the measurement's
        # own existence ([R] probabilities in bodies mode) always counts
        log_e = np.log(np.minimum(np.maximum(new.existence[cols], 1e-9), 1.0))
        gain = np.minimum(log_ratio - log_e, p.hit_score_cap)
        if foot and p.min_step_length > 0:
            # a foot that lands where the last one was is not a step: flickering
            # static clutter re-appears in place, a walking person moves on
            moved = (step >= p.min_step_length) & (stride >= p.min_step_length)
            gain = np.where(moved, gain, np.minimum(gain, 0.0))
            tracks.steps[rows[moved]] += 1
        else:
            tracks.steps[rows] += 1
        tracks.score[rows] += gain + log_e

    def score_support(self, tracks: TrackStore, hit: BoolArray, kept: BoolArray,
                      feet: IntArray, p_detect: FloatArray, now: int, dt: float,
                      first_ns: int) -> None:
        """The frame's evidence besides the hits: keep-alive gains and misses.

        Parameters
        ----------
        tracks : TrackStore
        hit, kept : (N,) ndarray of bool
            Which tracks took a new measurement / have keep-alive support.
        feet : (N,) ndarray of int
            Persisting maxima supporting each track.
        p_detect : (N,) ndarray
            This frame's ``P_D``: a track without support adds ``ln(1 − P_D)``.
        now : int
        dt : float
            Seconds since the last frame (the keep-alive gain is a rate).
        first_ns : int
            The tracker's first frame (tracks born near it confirm faster).
        """
        p = self.params
        supported = hit | kept
        if p.support_rate > 0:
            # optionally, a track that never walked is a person standing still
            # only if both feet are seen: a static leftover maximum is one spot
            # (with stand_feet 1, the default, every kept track has its one foot)
            gain = kept & ~hit
            if p.stand_feet > 1:
                gain &= (feet >= p.stand_feet) | (tracks.steps >= p.min_confirm_hits)
            gains = gain.nonzero()[0]
            if gains.size:
                rate = np.where(self._fast(tracks, gains, first_ns),
                                p.support_rate * self.speedup, p.support_rate)
                tracks.score[gains] += rate * dt
        tracks.last_support_ns[supported] = now
        unsupported = (~supported).nonzero()[0]
        tracks.score[unsupported] += np.log1p(-p_detect[unsupported])
        np.minimum(tracks.score, p.score_max, out=tracks.score)

    def confirm(self, tracks: TrackStore, now: int, first_ns: int) -> None:
        """Confirm the tentative tracks whose score and history pass (module docstring)."""
        p = self.params
        # the few tentative rows only (every test below is per track)
        tent = (tracks.status == TENTATIVE).nonzero()[0]
        if not tent.size:
            return
        score = tracks.score.take(tent)
        scored = score >= p.confirm_score
        by_score = scored & (tracks.steps.take(tent) >= p.min_confirm_hits)
        if p.confirm_stationary > 0:
            # a person standing from the start lands no second foot: a track that has
            # lived long enough on keep-alive support with a confirming score
            wait = np.where(self._fast(tracks, tent, first_ns),
                            p.confirm_stationary / self.speedup, p.confirm_stationary)
            by_score |= (now - tracks.born_ns.take(tent) >= wait * NS_PER_S) & scored
        tracks.status[tent.compress(by_score)] = CONFIRMED

    def _fast(self, tracks: TrackStore, rows: IntArray, first_ns: int) -> BoolArray:
        """Which tracks of ``rows`` are confirmed on support after ``start_confirm``: there
        when the recording began (born within ``start_window`` of the first frame) or walking."""
        p = self.params
        if p.start_confirm <= 0:
            return np.zeros(rows.size, bool)
        out: BoolArray = tracks.born_ns.take(rows) - first_ns <= p.start_window * NS_PER_S
        # or walking: it has moved from where it was born (a leftover of the
        # background stays put)
        d = tracks.mean.take(rows, axis=0)[:, 0:2] - tracks.origin.take(rows, axis=0)
        out |= np.hypot(d[:, 0], d[:, 1]) >= p.walk_distance
        return out
