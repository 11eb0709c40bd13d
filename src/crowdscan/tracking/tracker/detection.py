"""Step 2: what the tracker expects of the detector — per-target ``P_D`` and the foot model.

**The measurement is a foot, not the person** (legs mode,
``detections.kind == "foot"``).  A stance foot lies up to half a step ahead
of or behind the body centre and half a step width to the side, and left and
right feet alternate.  Each pair's measurement noise is therefore the
detector's covariance plus a foot-offset covariance aligned with the track's
heading (:func:`~crowdscan.tracking.likelihood.foot_noise`).  The Kalman mean
then averages successive left/right feet: the person's position is the
filtered centre of their stance feet, not the last foot.  Bodies-mode
measurements are body centres and get no extra noise.

Per-frame probability of detection: in legs mode a walking person lands a
new foot ``step_rate`` times a second, so ``P_D = 1 − exp(−step_rate · dt)``,
and nobody lands two feet within ``min_step_interval``; otherwise
``P_D = p_detect``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from crowdscan.tracking.likelihood import foot_noise
from crowdscan.tracking.tracker.checks import MAX_SIGMA, bounded, fraction, non_negative, positive
from crowdscan.types import NS_PER_S, Detections, FloatArray, IntArray


@dataclass(frozen=True)
class DetectionParams:
    """The detection model (``[tracker.detection]``).

    Parameters
    ----------
    step_rate : float
        New stance feet per second of a walking person, legs mode (default 1.8).
    min_step_interval : float
        Legs mode: for this long after a hit a track expects no new foot
        (``P_D`` = 1e-6), seconds (default 0.1: the same landing reported
        twice as the maximum settles is not a step; a fast step takes 0.4 s).
        A frame is inside only if earlier than ``min_step_interval − dt/2``
        (``dt``: this frame's interval), so that stamp jitter cannot close the
        next frame of a slow scanner: at 10 Hz the frame 0.1 s after a hit is
        open, at 30 Hz the two within 0.083 s are closed.
    p_detect : float
        Per-frame detection probability of a person for non-foot measurements
        (default 0.9).
    sigma_along, sigma_across : float
        Foot offset from the body centre along / across the heading, metres
        (defaults 0.2 and 0.1; legs mode only); in (0, 10].
    heading_speed : float
        Speed (m/s) above which the heading is trusted for the foot noise
        (default 0.3).
    foot_lead : float
        Seconds by which a newly reported stance foot leads the body (legs
        mode): a foot lands ahead of the body, which passes over it at
        mid-stance (≈ 0.3 s after landing), and the detector reports it
        ≈ 0.1 s after landing, so the foot marks where the body will be a
        little later (default 0.1, tuned on ``hall``).  The track's state is
        that leading body; the reported person is moved back.  0 disables.
    """

    step_rate: float = 1.8
    min_step_interval: float = 0.1
    p_detect: float = 0.9
    sigma_along: float = 0.2
    sigma_across: float = 0.1
    heading_speed: float = 0.3
    foot_lead: float = 0.1

    def __post_init__(self) -> None:
        positive(self, "step_rate", "heading_speed")
        bounded(self, MAX_SIGMA, "m", "sigma_along", "sigma_across")
        non_negative(self, "min_step_interval", "foot_lead")
        fraction(self, "p_detect", "(0, 1)")


class NewMeasurements(NamedTuple):
    """The frame's new measurements: the only ones that update a track or give birth.

    Legs mode: [C]'s newly appeared maxima, one per landed foot; bodies
    mode: every fused object.

    Attributes
    ----------
    z : (M, 2) ndarray
    R : (M, 2, 2) ndarray
        The detector's covariances.
    existence : (M,) ndarray
        Probability that each is real.
    """

    z: FloatArray
    R: FloatArray
    existence: FloatArray

    @staticmethod
    def of(detections: Detections) -> NewMeasurements:
        """The measurements of ``detections`` flagged ``new``."""
        new_idx = detections.new.nonzero()[0]
        # take along axis 0: numpy's fancy indexing of 2-D and 3-D arrays
        # costs several times more per call (the same copies)
        return NewMeasurements(detections.xy.take(new_idx, axis=0),
                               detections.cov.take(new_idx, axis=0),
                               detections.existence[new_idx])


class DetectionModel:
    """Per-target detection probability, foot-offset noise and lead of a frame's measurements.

    Parameters
    ----------
    params : DetectionParams
    """

    def __init__(self, params: DetectionParams) -> None:
        self.params = params

    def lead(self, foot: bool) -> float:
        """Seconds by which the measurements (feet: ``foot_lead``; bodies: 0) lead the body."""
        return self.params.foot_lead if foot else 0.0

    def p_detect(self, last_hit_ns: IntArray, now: int, dt: float, foot: bool) -> FloatArray:
        """``P_D (N,)`` of each track this frame (``dt`` seconds after the last).

        Parameters
        ----------
        last_hit_ns : (N,) ndarray of int64
            Each track's last hit.
        now : int
        dt : float
        foot : bool
            Legs mode.
        """
        p = self.params
        # P_D is one value for every track (clipped to [1e-6, 1 − 1e-6] as a Python
        # float: the same comparisons as np.clip on the filled array) except 1e-6 on
        # the tracks inside their step interval
        pd = np.empty(last_hit_ns.shape[0])
        if foot:
            # frames may be irregular; a long gap gives the person time to land a foot
            pd.fill(min(max(1.0 - math.exp(-p.step_rate * max(dt, 1e-3)), 1e-6), 1.0 - 1e-6))
            # nobody lands two feet within a fraction of a second: right after a
            # hit a new measurement near the track is almost surely someone else's
            # (less half a frame: the interval must not swallow the next frame of a
            # slow scanner through stamp jitter)
            closed = (p.min_step_interval - 0.5 * dt) * NS_PER_S
            pd[now - last_hit_ns < closed] = 1e-6
        else:
            pd.fill(min(max(p.p_detect, 1e-6), 1.0 - 1e-6))
        return pd

    def target_noise(self, velocity: FloatArray, foot: bool) -> FloatArray:
        """``(N, 2, 2)`` covariance each track adds to its measurements' (the foot offset).

        ``velocity (N, 2)``: each track's; below ``heading_speed`` the
        offset is isotropic.  Bodies mode: zeros.
        """
        p = self.params
        if foot:
            return foot_noise(velocity, p.sigma_along, p.sigma_across, p.heading_speed)
        out: FloatArray = np.zeros((velocity.shape[0], 2, 2))
        return out
