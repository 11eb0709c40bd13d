"""The people's trajectories on the simulation's time grid, whatever made them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from crowdscan.types import BoolArray, FloatArray, IntArray


@dataclass(frozen=True, eq=False)
class Motion:
    """Centres and velocities of ``N`` people at ``T`` times.

    Parameters
    ----------
    times : (T,) ndarray
        Seconds, ascending.
    ids : (N,) ndarray of int64
        Person ids (as in ``gt.csv``).
    pos, vel : (T, N, 2) ndarray
        Centre and velocity.  Outside a person's presence the values are
        held at the nearest present sample (finite, but not ground truth).
    present : (T, N) ndarray of bool
        The person is in the scene (on the floor, within their data span).
    """

    times: FloatArray
    ids: IntArray
    pos: FloatArray
    vel: FloatArray
    present: BoolArray

    @property
    def n_people(self) -> int:
        """Number of distinct people."""
        return int(self.ids.shape[0])

    def headings(self, min_speed: float = 0.1) -> FloatArray:
        """(T, N) walking direction, held while a person is (nearly) standing.

        Before a person first walks faster than ``min_speed`` the first
        walking heading is used (0 if they never walk).
        """
        speed = np.hypot(self.vel[..., 0], self.vel[..., 1])
        raw = np.arctan2(self.vel[..., 1], self.vel[..., 0])
        moving = speed >= min_speed
        t = np.arange(self.times.shape[0])[:, None]
        # index of the latest moving sample at or before each time (forward fill)
        last = np.maximum.accumulate(np.where(moving, t, -1), axis=0)
        ever: BoolArray = np.asarray(moving.any(axis=0))
        first = np.where(ever, np.argmax(moving, axis=0), 0)
        idx = np.where(last >= 0, last, first[None, :])
        out: FloatArray = np.take_along_axis(raw, idx, axis=0)
        out = np.where(ever[None, :], out, 0.0)
        return out


def resample(t_src: FloatArray, pos: FloatArray, t_dst: FloatArray
             ) -> tuple[FloatArray, FloatArray]:
    """Cubic-spline positions (T_src, N, 2) sampled at ``t_dst``; returns (pos, vel).

    Notes
    -----
    A C² cubic spline through every sample, so the resampled track passes
    exactly through the model's states and its velocity is continuous.
    """
    spline = CubicSpline(t_src, pos, axis=0)
    tq = np.clip(t_dst, t_src[0], t_src[-1])
    p: FloatArray = spline(tq)
    v: FloatArray = spline(tq, 1)
    return p, v
