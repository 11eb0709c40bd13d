"""Small containers the figures draw from: stacked trajectories and per-frame series.

They hold what a results folder holds (``tracks.csv``, ``gt.csv``), as plain
arrays, so that every figure can be drawn from files without re-running a stage.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from crowdscan.errors import InputError
from crowdscan.io.groundtruth import GroundTruthTable
from crowdscan.io.results import TrackTable
from crowdscan.types import FloatArray, IntArray


def _readonly(array: np.ndarray, dtype: type, name: str, ndim: int) -> np.ndarray:
    out: np.ndarray = np.array(array, dtype=dtype, copy=True)
    if out.ndim != ndim:
        raise InputError(f"{name}: expected {ndim}-D array, got shape {out.shape}")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Trajectories:
    """Positions of many people (or tracks) over time, one row per id per time.

    Parameters
    ----------
    time : (K,) ndarray of float64
        Seconds of the recording's clock.
    ids : (K,) ndarray of int64
        Track id or ground-truth person id.
    xy : (K, 2) ndarray of float64
        World-frame position.
    velocity : (K, 2) ndarray of float64
        World-frame velocity (zeros when unknown, e.g. for ground truth without it).
    """

    time: FloatArray
    ids: IntArray
    xy: FloatArray
    velocity: FloatArray

    def __post_init__(self) -> None:
        time = _readonly(self.time, np.float64, "trajectories.time", 1)
        k = time.shape[0]
        ids = _readonly(self.ids, np.int64, "trajectories.ids", 1)
        xy = _readonly(np.reshape(self.xy, (-1, 2)) if np.size(self.xy) == 0 else self.xy,
                       np.float64, "trajectories.xy", 2)
        vel = _readonly(np.reshape(self.velocity, (-1, 2)) if np.size(self.velocity) == 0
                        else self.velocity, np.float64, "trajectories.velocity", 2)
        if ids.shape != (k,) or xy.shape != (k, 2) or vel.shape != (k, 2):
            raise InputError(
                f"trajectories: inconsistent shapes time {time.shape}, ids {ids.shape}, "
                f"xy {xy.shape}, velocity {vel.shape}"
            )
        object.__setattr__(self, "time", time)
        object.__setattr__(self, "ids", ids)
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "velocity", vel)

    @staticmethod
    def build(time: np.ndarray, ids: np.ndarray, xy: np.ndarray,
              velocity: np.ndarray | None = None) -> Trajectories:
        """Trajectories with zero velocity when none is given."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        vel = np.zeros_like(xy) if velocity is None else np.asarray(velocity, np.float64)
        return Trajectories(np.asarray(time, np.float64), np.asarray(ids, np.int64), xy, vel)

    @staticmethod
    def empty() -> Trajectories:
        """No rows."""
        return Trajectories.build(np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 2)))

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def unique_ids(self) -> IntArray:
        """(P,) the distinct ids, sorted."""
        return np.unique(self.ids)

    @property
    def times(self) -> FloatArray:
        """(T,) the distinct times, sorted."""
        return np.unique(self.time)

    def at(self, time: float, tolerance: float = 1e-6) -> Trajectories:
        """The rows whose time is within ``tolerance`` of ``time``."""
        keep = np.abs(self.time - time) <= tolerance
        return self.select(keep)

    def until(self, time: float) -> Trajectories:
        """The rows up to and including ``time`` (for animation tails)."""
        return self.select(self.time <= time + 1e-9)

    def between(self, start: float, stop: float) -> Trajectories:
        """The rows with ``start <= time <= stop``."""
        return self.select((self.time >= start - 1e-9) & (self.time <= stop + 1e-9))

    def select(self, mask: np.ndarray) -> Trajectories:
        """The rows where ``mask`` holds."""
        return Trajectories(self.time[mask], self.ids[mask], self.xy[mask], self.velocity[mask])

    def count_per_time(self, times: np.ndarray) -> IntArray:
        """(T,) number of rows at each of ``times`` (exact match within 1 µs)."""
        t = np.asarray(times, np.float64)
        own, counts = np.unique(np.round(self.time, 6), return_counts=True)
        idx = np.searchsorted(own, np.round(t, 6))
        idx_c = np.clip(idx, 0, max(len(own) - 1, 0))
        hit = (idx < len(own)) & (own[idx_c] == np.round(t, 6)) if len(own) else np.zeros(
            t.shape, bool)
        out = np.where(hit, counts[idx_c] if len(own) else 0, 0)
        return np.asarray(out, np.int64)


def trajectories_from_tracks(table: TrackTable) -> Trajectories:
    """The rows of a ``tracks.csv`` (:class:`~crowdscan.io.results.TrackTable`)."""
    return Trajectories.build(table.time, table.track_id, np.stack((table.x, table.y), axis=1),
                              np.stack((table.vx, table.vy), axis=1))


def trajectories_from_truth(table: GroundTruthTable) -> Trajectories:
    """The rows of a ``gt.csv`` (:class:`~crowdscan.io.groundtruth.GroundTruthTable`)."""
    return Trajectories.build(table.time, table.person_id,
                              np.stack((table.x, table.y), axis=1),
                              np.stack((table.vx, table.vy), axis=1))


def nearest_times(query: np.ndarray, times: np.ndarray) -> IntArray:
    """(Q,) index into sorted ``times`` of the nearest time to each query (−1 if none)."""
    q = np.asarray(query, np.float64)
    t = np.asarray(times, np.float64)
    if t.size == 0:
        return np.full(q.shape, -1, np.int64)
    i = np.clip(np.searchsorted(t, q), 1, max(t.size - 1, 1))
    lo = np.clip(i - 1, 0, t.size - 1)
    hi = np.clip(i, 0, t.size - 1)
    pick = np.where(np.abs(t[lo] - q) <= np.abs(t[hi] - q), lo, hi)
    return np.asarray(pick, np.int64)


def count_series(tracks: Trajectories, truth: Trajectories, *, every: int = 50,
                 max_dist: float = 0.5) -> tuple[IntArray, IntArray, IntArray, IntArray]:
    """True, estimated and correctly matched counts on ground-truth frames sampled every ``every``.

    Parameters
    ----------
    tracks : Trajectories
        The tracker's rows (``tracks.csv``) — or detections, one id per row.
    truth : Trajectories
        Ground truth (``gt.csv``).
    every : int
        Sample every ``every``-th ground-truth frame ([C] samples every 50).
    max_dist : float
        A true person is correctly tracked in a frame when one-to-one matched
        (Hungarian, on distance) to an estimate within ``max_dist`` metres.

    Returns
    -------
    frames : (F,) ndarray of int64
        Ground-truth frame indices of the samples.
    true, estimated, correct : (F,) ndarray of int64

    Notes
    -----
    Each sampled ground-truth time takes the rows of the nearest time of
    ``tracks`` (as ``crowdscan evaluate`` does); this is a per-frame match
    for [C] Fig. 11/20, not [C]'s whole-life success criterion.
    """
    gt_times = truth.times
    frames = np.arange(0, gt_times.size, max(1, every), dtype=np.int64)
    tr_times = tracks.times
    near = nearest_times(gt_times[frames], tr_times)
    true = np.zeros(frames.size, np.int64)
    est = np.zeros(frames.size, np.int64)
    cor = np.zeros(frames.size, np.int64)
    period = float(np.median(np.diff(tr_times))) if tr_times.size > 1 else 0.1
    for k, f in enumerate(frames):
        g = truth.at(float(gt_times[f]))
        true[k] = len(g)
        if near[k] < 0 or abs(tr_times[near[k]] - gt_times[f]) > period:
            continue
        e = tracks.at(float(tr_times[near[k]]))
        est[k] = len(e)
        if len(g) and len(e):
            d = cdist(g.xy, e.xy)
            r, c = linear_sum_assignment(d)
            cor[k] = int(np.count_nonzero(d[r, c] <= max_dist))
    return frames, true, est, cor
