"""Step 6: births from the new measurements no track took.

A new measurement nearer than ``birth_exclusion`` to a track's position or
last foot is the other foot of a tracked person, not a new person; new
measurements closer than that to each other (two feet seen at once) give one
birth at their mean.  A new track starts tentative with the score
``birth_score + ln e`` (``e``: the measurement's existence).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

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
from crowdscan.types import FloatArray, IntArray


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
        foot, metres (default 0.5: a step width plus half a step).
    min_birth_existence : float
        Measurements less likely than this to be real give no birth (default 0.3).
    """

    velocity_var: float = 1.0
    birth_score: float = 0.0
    birth_exclusion: float = 0.5
    min_birth_existence: float = 0.3

    def __post_init__(self) -> None:
        bounded(self, MAX_VELOCITY_VAR, "m² s⁻²", "velocity_var")
        non_negative(self, "birth_exclusion")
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

    Attributes
    ----------
    next_id : int
        The id of the next track born (ids are never reused, not even after
        a reset).
    """

    def __init__(self, params: InitiationParams, foot_sigma: float) -> None:
        self.params = params
        self.foot_sigma = foot_sigma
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
            free &= ~nearest_within(z, np.concatenate([tracks.mean[:, 0:2], tracks.anchor]),
                                    p.birth_exclusion)[1]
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
