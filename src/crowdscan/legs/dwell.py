"""[C]'s measurements: the maxima that appeared and stayed put for a dwell time.

The maxima of the accumulated density are followed from frame to frame as
*anchors* (first position, first and last time seen); a maximum whose anchor
has stayed put for ``dwell`` seconds is a stance foot that has just landed,
reported once (rules in :meth:`crowdscan.legs.Accumulator.step`).
"""

from __future__ import annotations

import numpy as np

from crowdscan.geometry import squared_distances_to
from crowdscan.types import NS_PER_S, BoolArray, FloatArray, IntArray

REPORTED = np.iinfo(np.int64).max
"""An anchor's first time once it has been reported: never ripe for the dwell test."""


class DwellTest:
    """The anchors followed for the dwell test, and the test itself.

    Parameters
    ----------
    memory, dwell, still_radius, new_radius : float
        As :class:`~crowdscan.legs.AccumulationParams` (seconds, metres).
    """

    def __init__(self, memory: float, dwell: float, still_radius: float,
                 new_radius: float) -> None:
        self.memory = memory
        self.dwell = dwell
        self.still_radius = still_radius
        self.new_radius = new_radius
        # first position, first time seen (REPORTED once reported), last time seen
        self._x: FloatArray = np.zeros(0)
        self._y: FloatArray = np.zeros(0)
        self._first: IntArray = np.zeros(0, np.int64)
        self._last: IntArray = np.zeros(0, np.int64)

    def update(self, xy: FloatArray, now: int, period_ns: int,
               may_report: BoolArray | None = None) -> BoolArray:
        """Which of the frame's (M, 2) maxima are reported new now.

        ``period_ns`` is the frame period (0 while unknown: ``memory`` stands in);
        ``may_report (M,)``: the maxima that may be reported (default all) — the
        others keep or start their anchors only, which stay ripe.
        """
        period = period_ns or round(self.memory * NS_PER_S) or 1
        memory_ns = max(round(self.memory * NS_PER_S), period)
        # forget anchors not seen for memory seconds
        keep = (self._last >= now - memory_ns - period // 4).nonzero()[0]
        ax, ay = self._x[keep], self._y[keep]
        first, last = self._first[keep], self._last[keep]
        m, a = xy.shape[0], ax.size
        # squared distance of every maximum to every anchor: a few dozen of each,
        # so one (M, A) array is cheaper than a KD-tree built every frame.  The
        # anchors' coordinates are kept as contiguous columns
        d2 = squared_distances_to(xy, ax, ay)
        if a:
            # the nearest anchor (on a tie the first), if closer than still_radius
            nearest = d2.argmin(axis=1)
            close = d2[np.arange(m), nearest] < self.still_radius * self.still_radius
            owner = np.where(close, nearest, -1)
        else:
            owner = np.full(m, -1, np.int64)
        fresh = (owner < 0).nonzero()[0]
        owner[fresh] = a + np.arange(fresh.size)
        stamp = np.full(fresh.size, now, np.int64)
        ax = np.concatenate((ax, xy[fresh, 0]))
        ay = np.concatenate((ay, xy[fresh, 1]))
        first = np.concatenate((first, stamp))
        last = np.concatenate((last, stamp))
        last[owner] = now
        # now − first + T ≥ dwell − T/4, in integers; a reported anchor's first
        # time is REPORTED, which is never ripe
        new: BoolArray = first[owner] <= now + period - round(self.dwell * NS_PER_S) + period // 4
        if may_report is not None:
            new &= may_report
        rows = new.nonzero()[0]
        if rows.size:
            reported = first[:a] == REPORTED
            if reported.any():
                # a reported anchor closer than new_radius, seen within memory: the
                # same foot (only old anchors can be reported: d2's columns)
                near = (d2[rows] < self.new_radius * self.new_radius) & reported
                new[rows] = ~near.any(axis=1)
            first[owner[rows]] = REPORTED
        self._x, self._y = ax, ay
        self._first, self._last = first, last
        return new
