"""Step 1: the frame's time and the constant-velocity prediction to it (SPEC.md §5.1).

A stamp *forward* by any amount is just a long prediction: tracks without
support for longer than ``max_coast`` end before it (the deleter), so after a
jump of many seconds the tracker starts afresh.  A stamp *backward* by at
most ``backward_tolerance`` (unsynchronised scanners) is processed at the
tracker's current time, without prediction; a larger backward jump restarts
the tracker (a recording that restarts or loops cannot be continued).
"""

from __future__ import annotations

from dataclasses import dataclass

from crowdscan.tracking import kalman
from crowdscan.tracking.tracker.checks import MAX_Q, bounded, non_negative
from crowdscan.tracking.tracker.store import TrackStore
from crowdscan.types import NS_PER_S, FloatArray


@dataclass(frozen=True)
class MotionParams:
    """The motion model and the tracker's clock (``[tracker.motion]``).

    Parameters
    ----------
    q : float
        Process noise spectral density of the constant-velocity model,
        m² s⁻³ (default 0.1: people walk steadily, and the sparse, ±10 cm
        alternating foot measurements must not shake the velocity); in (0, 100]
        (``checks.MAX_Q``: beyond it the model no longer describes walking and
        the filter diverges).
    backward_tolerance : float
        A stamp at most this far back is processed without prediction; further
        back restarts the tracker, seconds (default 0.1).
    """

    q: float = 0.1
    backward_tolerance: float = 0.1

    def __post_init__(self) -> None:
        bounded(self, MAX_Q, "m² s⁻³", "q")
        non_negative(self, "backward_tolerance")


class Clock:
    """Where each frame's stamp lands on the tracker's time line.

    Parameters
    ----------
    params : MotionParams

    Attributes
    ----------
    time_ns : int or None
        The stamp of the last frame (``None``: none yet, or just reset).
    first_ns : int
        The stamp of the first frame since the start or the last reset.
    """

    def __init__(self, params: MotionParams) -> None:
        self.params = params
        self.time_ns: int | None = None
        self.first_ns = 0

    def jumps_back(self, stamp_ns: int) -> bool:
        """Whether ``stamp_ns`` lies more than ``backward_tolerance`` before the last frame."""
        return (self.time_ns is not None
                and self.time_ns - stamp_ns > self.params.backward_tolerance * NS_PER_S)

    def advance(self, stamp_ns: int) -> tuple[int, float]:
        """Move to the frame at ``stamp_ns``: ``(now, dt)``, its time and seconds since the last.

        A stamp a little back (see :meth:`jumps_back`) is processed at the
        current time, ``dt = 0``; so is the first frame.
        """
        now = stamp_ns
        if self.time_ns is not None and now < self.time_ns:
            now = self.time_ns
        dt = 0.0 if self.time_ns is None else (now - self.time_ns) / NS_PER_S
        if self.time_ns is None:
            self.first_ns = now
        self.time_ns = now
        return now, dt

    def reset(self) -> None:
        """Forget the time: the next frame is a first one."""
        self.time_ns = None


def predict(tracks: TrackStore, dt: float, q: float) -> tuple[FloatArray, FloatArray]:
    """Predict every track ``dt`` seconds ahead, in place; returns the priors ``(mean, cov)``."""
    prior_mean, prior_cov = tracks.mean, tracks.cov
    if len(tracks):
        tracks.mean, tracks.cov = kalman.predict(prior_mean, prior_cov, dt, q)
    return prior_mean, prior_cov
