"""Line crossings: who passed through a directed segment, when, which way, how fast.

A person's side of the line ``a → b`` is the sign of their signed distance
``s = n · (p − a)`` with ``n`` the left normal of ``a → b`` (positive =
left).  With the hysteresis ``h`` (``[analysis] hysteresis``) a person is
*left* once ``s > h``, *right* once ``s < −h``, and keeps the side they had
while ``|s| ≤ h``.  A crossing is a change of side between two of the
person's rows whose path in between (consecutive rows joined by straight
steps) passes through the segment itself — walking around its end is not a
crossing.  Right → left is *forward*, left → right *backward*.  Each is
counted once per person per change of side, at the time the path last
passed the segment before it (linear interpolation of the step), with the
speed interpolated there from the rows' velocities.

Everything is vectorised over the rows; the only loop is over the lines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdscan.analytics.samples import Bins, Samples
from crowdscan.analytics.zones import Line
from crowdscan.types import BoolArray, FloatArray, IntArray


@dataclass(frozen=True, eq=False)
class Crossings:
    """Every crossing of every line, in line then time order.

    Parameters
    ----------
    line : (E,) int64
        Index of the line (order of the zones file).
    time : (E,) float64
        When the path passed the segment, seconds.
    person : (E,) int64
    forward : (E,) bool
        Right → left of ``a → b``.
    speed : (E,) float64
        |v| at the crossing, m/s.
    """

    line: IntArray
    time: FloatArray
    person: IntArray
    forward: BoolArray
    speed: FloatArray

    def __len__(self) -> int:
        return int(self.line.shape[0])

    def binned(self, n_lines: int, bins: Bins) -> IntArray:
        """(L, B, 2) crossings per line, bin and direction (``[..., 0]`` forward)."""
        out = np.zeros((n_lines, len(bins), 2), np.int64)
        np.add.at(out, (self.line, bins.index(self.time), (~self.forward).astype(np.int64)), 1)
        return out

    def binned_speed(self, n_lines: int, bins: Bins) -> FloatArray:
        """(L, B, 2) mean speed of the crossings per line, bin and direction (NaN: none)."""
        total = np.zeros((n_lines, len(bins), 2))
        where = (self.line, bins.index(self.time), (~self.forward).astype(np.int64))
        np.add.at(total, where, self.speed)
        n = self.binned(n_lines, bins)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > 0, total / np.maximum(n, 1), np.nan)


def line_crossings(samples: Samples, line: Line, hysteresis: float) -> tuple[
        FloatArray, IntArray, BoolArray, FloatArray]:
    """The crossings of one line: ``(time, person, forward, speed)``, each (E,), by person, time.

    Parameters
    ----------
    samples : Samples
    line : Line
    hysteresis : float
        ``h`` of the module docstring, metres.
    """
    xy = samples.xy
    d = (line.b - line.a) / line.length
    rel = xy - line.a
    s = rel @ np.array([-d[1], d[0]])            # signed distance, positive = left
    u = rel @ d                                   # position along a → b
    n = len(samples)
    empty = (np.zeros(0), np.zeros(0, np.int64), np.zeros(0, bool), np.zeros(0))
    if n < 2:
        return empty
    same = samples.same_next()
    # steps i → i+1 of one person that pass through the segment
    left = s >= 0
    flip = same & (left[1:] != left[:-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(flip, s[:-1] / (s[:-1] - s[1:]), 0.0)
    u_at = u[:-1] + f * (u[1:] - u[:-1])
    through = flip & (u_at >= 0.0) & (u_at <= line.length)
    # sides with hysteresis: rows clearly on one side, and where the side changes
    side = np.where(s > hysteresis, 1, np.where(s < -hysteresis, -1, 0))
    k = np.flatnonzero(side != 0)
    change = (samples.person[k[1:]] == samples.person[k[:-1]]) & (side[k[1:]] != side[k[:-1]])
    i0, i1 = k[:-1][change], k[1:][change]
    # the last step through the segment before the row that reached the other side
    steps = np.arange(n - 1)
    last = np.maximum.accumulate(np.where(through, steps, -1))
    j = last[i1 - 1]
    ok = j >= i0
    if not ok.any():
        return empty
    i0, i1, j = i0[ok], i1[ok], j[ok]
    fj = f[j]
    time = samples.time[j] + fj * (samples.time[j + 1] - samples.time[j])
    speed = samples.speed
    return (time, samples.person[i1], side[i1] > 0,
            speed[j] + fj * (speed[j + 1] - speed[j]))


def crossings(samples: Samples, lines: tuple[Line, ...], hysteresis: float) -> Crossings:
    """Every line's crossings (see :func:`line_crossings`), sorted by line, then time."""
    parts = [line_crossings(samples, ln, hysteresis) for ln in lines]
    line = np.concatenate([np.full(p[0].shape[0], k, np.int64) for k, p in enumerate(parts)]
                          or [np.zeros(0, np.int64)])
    cols = [np.concatenate([p[c] for p in parts]) if parts else np.zeros(0) for c in range(4)]
    order = np.lexsort((cols[0], line))
    return Crossings(line[order], cols[0][order].astype(np.float64),
                     cols[1][order].astype(np.int64), cols[2][order].astype(bool),
                     cols[3][order].astype(np.float64))
