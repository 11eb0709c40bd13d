"""What the measures read: people's positions over time, the frames, and the time bins.

:class:`Samples` holds one row per person per frame (a track of
``tracks.csv`` or a person of ``gt.csv``), sorted by person and time, so
that one person's consecutive rows are neighbours and every measure is a
few array operations over all rows.  :class:`Timeline` holds the frames
(every output frame, also those without anybody) and the time each one
stands for; :class:`Bins` the time bins of ``[analysis] bin`` seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crowdscan.errors import InputError
from crowdscan.types import BoolArray, FloatArray, IntArray

GAP_FACTOR = 2.0
"""A frame stands for the time to the next frame, at most this many median periods."""


@dataclass(frozen=True, eq=False)
class Samples:
    """Rows of people over time, sorted by ``(person, time)``.

    Parameters
    ----------
    person : (N,) int64
        Track id or ground-truth person id.
    time : (N,) float64
        Seconds, the recording's clock.
    x, y, vx, vy : (N,) float64
        Position (m) and velocity (m/s) in the fixed frame.
    """

    person: IntArray
    time: FloatArray
    x: FloatArray
    y: FloatArray
    vx: FloatArray
    vy: FloatArray

    @staticmethod
    def of(person: np.ndarray, time: np.ndarray, x: np.ndarray, y: np.ndarray,
           vx: np.ndarray, vy: np.ndarray) -> Samples:
        """Sort the rows by person, then time (stable)."""
        order = np.lexsort((time, person))
        cols = [np.asarray(c)[order] for c in (person, time, x, y, vx, vy)]
        return Samples(cols[0].astype(np.int64), *(c.astype(np.float64) for c in cols[1:]))

    def __len__(self) -> int:
        return int(self.person.shape[0])

    @property
    def xy(self) -> FloatArray:
        """(N, 2) positions."""
        return np.column_stack((self.x, self.y))

    @property
    def speed(self) -> FloatArray:
        """(N,) |v|, m/s."""
        return np.hypot(self.vx, self.vy)

    def same_next(self) -> BoolArray:
        """(N−1,) whether row i+1 is the same person as row i."""
        return np.asarray(self.person[1:] == self.person[:-1])

    def select(self, keep: BoolArray) -> Samples:
        """The rows where ``keep`` (still sorted)."""
        return Samples(self.person[keep], self.time[keep], self.x[keep], self.y[keep],
                       self.vx[keep], self.vy[keep])


@dataclass(frozen=True, eq=False)
class Timeline:
    """The frames of a recording.

    Parameters
    ----------
    times : (F,) float64
        Sorted, distinct frame times (seconds).
    dt : (F,) float64
        The time each frame stands for: to the next frame, at most
        :data:`GAP_FACTOR` median periods (the last frame: one median period).
    """

    times: FloatArray
    dt: FloatArray

    @staticmethod
    def of(times: np.ndarray) -> Timeline:
        """The timeline of these frame times (sorted and made distinct here)."""
        t = np.unique(np.asarray(times, np.float64))
        if t.size == 0:
            raise InputError("no frames: the results hold no frame times")
        step = np.diff(t)
        period = float(np.median(step)) if step.size else 0.0
        dt = np.minimum(np.r_[step, period], GAP_FACTOR * period)
        return Timeline(t, dt)

    def __len__(self) -> int:
        return int(self.times.shape[0])

    @property
    def start(self) -> float:
        """First frame time."""
        return float(self.times[0])

    @property
    def end(self) -> float:
        """Last frame time plus the time it stands for."""
        return float(self.times[-1] + self.dt[-1])

    def frame_of(self, time: FloatArray) -> IntArray:
        """(N,) index of the frame each time belongs to (the last frame at or before it)."""
        return np.clip(np.searchsorted(self.times, time, side="right") - 1, 0, len(self) - 1)


@dataclass(frozen=True, eq=False)
class Bins:
    """Time bins aligned to multiples of ``width`` seconds, clipped to the timeline's span.

    Parameters
    ----------
    first : int
        Index ``k`` of the first bin, ``[k·width, (k+1)·width)``.
    start, end : (B,) float64
        Each bin's edges, clipped to ``[timeline.start, timeline.end]``.
    width : float
    """

    first: int
    start: FloatArray
    end: FloatArray
    width: float

    @staticmethod
    def of(timeline: Timeline, width: float) -> Bins:
        """The bins that cover the timeline."""
        k0 = math.floor(timeline.start / width)
        # the last bin is the last frame's (not the one its period reaches into)
        k1 = max(k0, math.floor(float(timeline.times[-1]) / width))
        k = np.arange(k0, k1 + 1, dtype=np.float64)
        start = np.maximum(k * width, timeline.start)
        end = np.minimum((k + 1) * width, timeline.end)
        return Bins(k0, start, end, width)

    def __len__(self) -> int:
        return int(self.start.shape[0])

    @property
    def seconds(self) -> FloatArray:
        """(B,) observed length of each bin."""
        return self.end - self.start

    def index(self, time: FloatArray) -> IntArray:
        """(N,) bin of each time (times beyond the span go to the first / last bin)."""
        k = np.floor(np.asarray(time, np.float64) / self.width).astype(np.int64) - self.first
        return np.clip(k, 0, len(self) - 1)
