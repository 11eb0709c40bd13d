"""Step 5 (beyond [C]): the frame's points measure each track's body centre.

A stance foot comes about twice a second; between them the person's legs are
in every frame.  After the association each foreground point of the frame
within ``body_radius`` of a track's body position goes to the *nearest*
track, and the centroid of a track's points is a measurement of its body
centre (``body_sigma``).  The split by nearest track keeps people who walk
side by side apart, and the frame-rate measurements keep the velocity right
between the feet.  The association strategy makes the update
(:meth:`~crowdscan.tracking.association.AssociationStrategy.observe`: a
stateful one conditions its own beliefs on the same measurements).
In bodies mode (``objects``) the points are the torsos' returns at waist
height, and the same split keeps the tracks of a close pair apart where the
fused objects merge or vanish.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from crowdscan.params import check
from crowdscan.tracking.association import AssociationStrategy
from crowdscan.tracking.tracker.checks import MAX_SIGMA, bounded, non_negative
from crowdscan.tracking.tracker.neighbours import centroids, isotropic, nearest_within
from crowdscan.tracking.tracker.store import TrackStore
from crowdscan.types import FloatArray, IntArray


@dataclass(frozen=True)
class BodyParams:
    """Body-centre measurements from the frame's points (``[tracker.body]``).

    Parameters
    ----------
    body_radius : float
        Every foreground point of the frame within this distance of a
        track's body position goes to the nearest such track, metres
        (default 0.6: half the spacing of people walking side by side plus a
        leg; the nearest-track split, not the radius, keeps neighbours apart,
        and a smaller radius cuts a walker's trailing leg off).  0 disables.
    body_sigma : float
        Standard deviation of that measurement, metres (default 0.15: the
        visible legs' centroid wanders by up to half a step as one leg hides
        the other; 0.10 over-trusted it); in (0, 10].
    body_min_points : int
        Fewest points for a body-centre measurement (default 3).
    objects : bool
        Bodies mode too: the frame's waist-height points measure each track's
        body centre, as the feet's tracks are measured in legs mode.  Default
        True: two people standing or walking shoulder to shoulder are one
        segment to a scanner that sees them from the side (wider than one
        person, so no object of either), and the nearest-track split of
        their returns keeps each of their tracks on its own half.  Chosen on
        the randomised family's tuning seeds and *pairs* seeds 2 and 3
        (docs/results.md §9.3).
    min_separation : float
        Bodies mode: tracks whose body positions are closer than this are
        taken for one person and share one measurement, the centroid of all
        their points, metres (default 0.35: two torsos' centres are farther
        apart; the nearest-track split would otherwise keep two tracks of
        one person on its two halves, out of the merger's reach).  0 splits
        always.
    """

    body_radius: float = 0.6
    body_sigma: float = 0.15
    body_min_points: int = 3
    objects: bool = True
    min_separation: float = 0.35

    def __post_init__(self) -> None:
        bounded(self, MAX_SIGMA, "m", "body_sigma")
        non_negative(self, "body_radius", "min_separation")
        check(self.body_min_points >= 1,
              f"body_min_points = {self.body_min_points} must be >= 1")


class BodyCentre:
    """Measures each track's body centre by the centroid of the points nearest to it.

    Parameters
    ----------
    params : BodyParams
    q : float
        The motion model's process noise (for a stateful strategy's beliefs).
    """

    def __init__(self, params: BodyParams, q: float) -> None:
        self.params = params
        self.q = q

    def update(self, tracks: TrackStore, xy: FloatArray, lead: float,
               association: AssociationStrategy, *, objects: bool = False) -> None:
        """Update ``tracks`` in place with the body centres measured by ``xy (P, 2)``.

        ``xy`` are the frame's foreground points (world frame); ``lead``
        (``τ``) the seconds by which each state leads the body; ``objects``:
        bodies mode (tracks closer than ``min_separation`` share their points).

        Notes
        -----
        The body is ``F(−τ) x``, so the update is done on ``F(−τ) x,
        F(−τ) P F(−τ)ᵀ`` with ``H = [I 0]`` and mapped back by ``F(τ)`` —
        no process noise, exact.
        """
        p = self.params
        n = len(tracks)
        if n == 0 or xy.shape[0] == 0 or p.body_radius <= 0:
            return
        body = tracks.mean[:, 0:2] - lead * tracks.mean[:, 2:4]
        owner, ok = nearest_within(xy, body, p.body_radius)
        owner = owner[ok]
        # bodies mode: tracks too close to be two people share their points
        group = (_one_person(body, p.min_separation)
                 if objects and p.min_separation > 0 and n > 1 else None)
        if group is not None:
            owner = group[owner]
        pts = xy.compress(ok, axis=0)
        cnt = np.bincount(owner, minlength=n)
        # every member of a group is measured at the group's centroid
        rows = np.flatnonzero((cnt if group is None else cnt[group]) >= p.body_min_points)
        if rows.size == 0:
            return
        centre = centroids(owner, pts, cnt, rows if group is None else group[rows])
        R = isotropic(rows.size, p.body_sigma)
        # the strategy updates the tracks (RBMC-DAF its groups' particles too, in
        # the same batch of Kalman updates)
        tracks.mean[rows], tracks.cov[rows] = association.observe(
            tracks.ids.take(rows), centre, R, lead=lead, q=self.q,
            mean=tracks.mean.take(rows, axis=0), cov=tracks.cov.take(rows, axis=0))


def _one_person(body: FloatArray, separation: float) -> IntArray:
    """Each track's group: tracks closer than ``separation`` (transitively) are one,
    labelled by its lowest track row."""
    d2 = ((body[:, None, :] - body[None, :, :]) ** 2).sum(axis=-1)
    _, label = connected_components(csr_matrix(d2 < separation * separation), directed=False)
    first = np.full(body.shape[0], body.shape[0], dtype=np.int64)
    np.minimum.at(first, label, np.arange(body.shape[0]))
    out: IntArray = first[label]
    return out
