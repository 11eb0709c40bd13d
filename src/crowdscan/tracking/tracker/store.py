"""The live tracks as stacked arrays: one row per track, one array per field.

A step costs a handful of vectorised operations whatever the number of
people because every component reads and writes whole columns of one
:class:`TrackStore` (structure of arrays).  A new field is one declaration
and its value at birth (:meth:`TrackStore.born`); :meth:`~TrackStore.keep`,
:meth:`~TrackStore.append` and :meth:`~TrackStore.take` go over every field.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from crowdscan.types import BoolArray, FloatArray, IntArray

TENTATIVE, CONFIRMED = 0, 1
"""The values of :attr:`TrackStore.status`."""


@dataclass(eq=False)
class TrackStore:
    """Every live track, ``N`` rows (ids in birth order).

    Parameters
    ----------
    ids : (N,) ndarray of int64
        Track ids, never reused (not even after a reset).
    mean, cov : (N, 4), (N, 4, 4) ndarray
        Kalman state ``[x, y, vx, vy]`` and its covariance (legs mode: the
        body ``foot_lead`` seconds ahead, where the reported foot is).
    anchor : (N, 2) ndarray
        The last measurement taken (legs: the last foot), where the
        coherency line of the next one starts.
    anchor2 : (N, 2) ndarray
        The measurement before it (a stride must move too).
    score : (N,) ndarray
        Log-likelihood-ratio score of the sequential test (existence
        ``1 / (1 + e^{−score})``).
    status : (N,) ndarray of int64
        :data:`TENTATIVE` or :data:`CONFIRMED`.
    hits : (N,) ndarray of int64
        Measurements taken, the birth included.
    steps : (N,) ndarray of int64
        Hits that count as steps (legs: that moved the foot), the birth included.
    born_ns, last_hit_ns, last_support_ns : (N,) ndarray of int64
        Stamp of the birth, of the last hit, of the last support (hit or
        keep-alive).
    close_since_ns : (N,) ndarray of int64
        Since when the track has been the younger one of a close pair (merging), −1: not close.
    origin : (N, 2) ndarray
        Position at birth (a track that moved away from it is walking).
    """

    ids: IntArray
    mean: FloatArray
    cov: FloatArray
    anchor: FloatArray
    anchor2: FloatArray
    score: FloatArray
    status: IntArray
    hits: IntArray
    steps: IntArray
    born_ns: IntArray
    last_hit_ns: IntArray
    last_support_ns: IntArray
    close_since_ns: IntArray
    origin: FloatArray

    @staticmethod
    def born(ids: IntArray, xy: FloatArray, cov: FloatArray, anchor: FloatArray,
             score: FloatArray, now: int) -> TrackStore:
        """New tentative tracks at ``xy (K, 2)``, standing still, one hit old.

        ``cov (K, 4, 4)`` is their state covariance, ``anchor (K, 2)`` the
        measurement each was born from, ``score (K,)`` its initial score.
        """
        k = xy.shape[0]
        mean = np.zeros((k, 4))
        mean[:, 0:2] = xy
        return TrackStore(
            ids=ids, mean=mean, cov=cov, anchor=anchor, anchor2=anchor.copy(), score=score,
            status=np.full(k, TENTATIVE, np.int64),
            hits=np.ones(k, np.int64),
            steps=np.ones(k, np.int64),
            born_ns=np.full(k, now, np.int64),
            last_hit_ns=np.full(k, now, np.int64),
            last_support_ns=np.full(k, now, np.int64),
            close_since_ns=np.full(k, -1, np.int64),
            origin=xy.copy())

    @staticmethod
    def empty() -> TrackStore:
        """No tracks (every field with its shape and dtype, zero rows)."""
        return TrackStore.born(np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 4, 4)),
                               np.zeros((0, 2)), np.zeros(0), 0)

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def keep(self, mask: BoolArray) -> None:
        """Keep the rows where ``mask (N,)`` holds, end the others."""
        # compress along axis 0: fancy indexing of 2-D and 3-D arrays costs more
        for name in FIELDS:
            setattr(self, name, getattr(self, name).compress(mask, axis=0))

    def append(self, new: TrackStore) -> None:
        """Add the rows of ``new`` after the existing ones."""
        for name in FIELDS:
            setattr(self, name, np.concatenate([getattr(self, name), getattr(new, name)]))

    def take(self, rows: IntArray) -> TrackStore:
        """A new store of the rows ``rows (K,)`` (copies)."""
        return TrackStore(**{name: getattr(self, name).take(rows, axis=0) for name in FIELDS})


FIELDS = tuple(f.name for f in dataclasses.fields(TrackStore))
"""The names of :class:`TrackStore`'s arrays, in declaration order."""
