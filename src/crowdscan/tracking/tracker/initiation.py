"""Step 6: births from the new measurements no track took.

A new measurement near a track's position or last foot is the other foot of
a tracked person, not a new person: nearer than ``birth_exclusion``, or, for
a foot (legs mode), inside an ellipse aligned with the track's heading —
``birth_exclusion`` along it, ``birth_exclusion_across`` across it (a
person's own feet lie along their path, a neighbour walking beside them
lies to the side).  New measurements closer than ``birth_exclusion`` to each
other (two feet seen at once) give one birth at their mean.  A new track
starts tentative with the score ``birth_score + ln e`` (``e``: the
measurement's existence).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from crowdscan.params import check
from crowdscan.tracking import kalman
from crowdscan.tracking.tracker.checks import (
    MAX_VELOCITY_VAR,
    bounded,
    fraction,
    non_negative,
)
from crowdscan.tracking.tracker.detection import NewMeasurements
from crowdscan.tracking.tracker.neighbours import nearest_within
from crowdscan.tracking.tracker.store import TrackStore
from crowdscan.types import BoolArray, FloatArray, IntArray


@dataclass(frozen=True)
class InitiationParams:
    """Births (``[tracker.initiation]``).

    Parameters
    ----------
    velocity_var : float
        Prior velocity variance of a new track, (m/s)² (default 1.0); in (0, 100].
    birth_score : float
        Log-likelihood-ratio score of a new track (default 0; between
        ``[tracker.deletion] tentative_delete_score`` and
        ``[tracker.confirmation] confirm_score``).
    birth_exclusion : float
        No birth within this distance of an existing track's position or last
        foot, metres (default 0.5: a step width plus half a step); in legs
        mode along the track's heading only (``birth_exclusion_across``).
    birth_exclusion_across : float
        Legs mode: across a walking track's heading the exclusion reaches this
        far, metres (default 0.2; 0 = a circle of ``birth_exclusion``).  A
        person's own unassigned foot lies within 0.12–0.14 m of the track
        across its heading in 9 of 10 cases (median 0.05), a neighbour's at
        0.2–0.3 m (median; the family's tuning seeds): a circle of 0.5 m
        keeps a person walking or standing beside a tracked one from ever
        getting a track.  Below ``[tracker.detection] heading_speed`` the
        heading is unknown and the ellipse blends into a circle of this
        radius (a standing person's feet are within ~0.15 m of them).
    min_birth_existence : float
        Measurements less likely than this to be real give no birth (default 0.3).
    """

    velocity_var: float = 1.0
    birth_score: float = 0.0
    birth_exclusion: float = 0.5
    birth_exclusion_across: float = 0.0
    min_birth_existence: float = 0.3

    def __post_init__(self) -> None:
        bounded(self, MAX_VELOCITY_VAR, "m² s⁻²", "velocity_var")
        non_negative(self, "birth_exclusion", "birth_exclusion_across")
        check(self.birth_exclusion_across <= self.birth_exclusion,
              f"birth_exclusion_across = {self.birth_exclusion_across} must not exceed "
              f"birth_exclusion = {self.birth_exclusion}")
        fraction(self, "min_birth_existence", "[0, 1]")


class Initiator:
    """Gives birth to tracks and numbers them.

    Parameters
    ----------
    params : InitiationParams
    foot_sigma : float
        Legs mode: how far a foot lies from its person along the heading
        (``[tracker.detection] sigma_along``); a birth from a foot is that
        much less sure of the person's position.
    heading_speed : float
        Legs mode: the speed above which a track's heading orients the birth
        exclusion (``[tracker.detection] heading_speed``).

    Attributes
    ----------
    next_id : int
        The id of the next track born (ids are never reused, not even after
        a reset).
    """

    def __init__(self, params: InitiationParams, foot_sigma: float,
                 heading_speed: float = 0.3) -> None:
        self.params = params
        self.foot_sigma = foot_sigma
        self.heading_speed = heading_speed
        self.next_id = 1

    def birth(self, tracks: TrackStore, new: NewMeasurements, assigned: IntArray, now: int,
              foot: bool) -> None:
        """Append to ``tracks`` the births of ``new`` (``assigned (N,)``: what each track took)."""
        p = self.params
        z, R, existence = new
        m = z.shape[0]
        if m == 0:
            return
        free = np.ones(m, bool)
        free[assigned[assigned >= 0]] = False
        free &= existence >= p.min_birth_existence
        if len(tracks) and np.count_nonzero(free) and p.birth_exclusion > 0:
            # near a track's position or its last foot: the other foot, not a person
            # (one search over both: near either is near the nearest of the union)
            ref = np.concatenate([tracks.mean[:, 0:2], tracks.anchor])
            near = nearest_within(z, ref, p.birth_exclusion)[1]
            if foot and p.birth_exclusion_across > 0:
                cand = (free & near).nonzero()[0]
                near[cand] = self._in_heading_ellipse(z[cand], ref, tracks.mean[:, 2:4])
            free &= ~near
        idx = free.nonzero()[0]
        if idx.size == 0:
            return
        seeds, members = _cluster_seeds(z[idx], existence[idx], p.birth_exclusion)
        xy = np.stack([z[idx[g]].mean(axis=0) for g in members]) if seeds.size else z[:0]
        anchor = z[idx[seeds]]
        # a foot is up to half a step from the person: widen the birth position
        cov = R[idx[seeds]] + (np.eye(2) * self.foot_sigma**2 if foot else 0.0)
        score = p.birth_score + np.log(np.minimum(np.maximum(existence[idx[seeds]], 1e-9), 1.0))
        k = xy.shape[0]
        if k == 0:
            return
        ids = np.arange(self.next_id, self.next_id + k, dtype=np.int64)
        self.next_id += k
        tracks.append(TrackStore.born(ids, xy, kalman.initial_covariance(cov, p.velocity_var),
                                      anchor, score, now))


    def _in_heading_ellipse(self, z: FloatArray, ref: FloatArray, velocity: FloatArray
                            ) -> BoolArray:
        """Which of ``z (K, 2)`` lie in the exclusion ellipse of a reference point.

        ``ref (2N, 2)``: the tracks' positions, then their last feet; ``velocity
        (N, 2)``: the tracks' (both points of a track share its heading).  The
        ellipse has semi-axes ``birth_exclusion`` along the heading and
        ``birth_exclusion_across`` across it; below ``heading_speed`` the along
        axis shrinks linearly to the across one (a circle when standing).
        """
        p = self.params
        v = np.concatenate([velocity, velocity])
        speed = np.hypot(v[:, 0], v[:, 1])
        w = np.minimum(speed / max(self.heading_speed, 1e-9), 1.0)
        along_axis = w * p.birth_exclusion + (1.0 - w) * p.birth_exclusion_across
        # the heading (cos, sin); (1, 0) when standing (the ellipse is a circle then)
        u = np.where(speed[:, None] > 1e-12, v / np.maximum(speed, 1e-12)[:, None],
                     np.array([1.0, 0.0]))
        # (K, 2N) offsets in each track's heading frame (a few unassigned feet
        # against a few dozen tracks)
        d = z[:, None, :] - ref[None, :, :]
        along = d[..., 0] * u[:, 0] + d[..., 1] * u[:, 1]
        across = d[..., 1] * u[:, 0] - d[..., 0] * u[:, 1]
        inside = ((along / along_axis) ** 2
                  + (across / p.birth_exclusion_across) ** 2) < 1.0
        out: BoolArray = inside.any(axis=1)
        return out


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
