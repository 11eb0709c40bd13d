"""Walking gait at ankle height: stance foot fixed, swing foot passing it.

Cadence and step length follow walking speed through the *walk ratio*
(step length / step rate), which is nearly constant across speeds for a
given adult: W ≈ 0.0064 m/(steps/min) for young adults (Sekiya & Nagasaki,
"Reproducibility of the walking patterns of normal young adults: test-retest
reliability of the walk ratio (step-length/step-rate)", Gait & Posture 7,
225–227, 1998; Sekiya et al., J. Orthop. Sports Phys. Ther. 26, 1997).  With
``v = L · C / 60`` and ``L = W · C`` (``C`` in steps/min)::

    C(v) = sqrt(60 v / W)  [steps/min],   L(v) = W · C(v) = v / (C/60)  [m]

so 1.3 m/s gives 110 steps/min and 0.71 m steps.

Where a foot lands relative to the body is ``pass_phase``: the fraction of a
foot's stance at which the body passes over (beside) its footprint.  A foot
lands ``pass_phase · L`` ahead of the body and lifts off ``(1 − pass_phase) · L``
behind it: 0.5 (the default) is the symmetric mid-stance passage; 1.0 lands
a whole step ahead (the body reaches the footprint only at lift-off); 0.0
lands beside the body.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdscan.params import check
from crowdscan.types import FloatArray, IntArray


@dataclass(frozen=True)
class GaitParams:
    """Gait model parameters.

    Parameters
    ----------
    walk_ratio_mean, walk_ratio_sd : float
        Per-person walk ratio W, m/(steps/min) (Sekiya & Nagasaki 1998:
        0.0064 ± 0.0005 for young adults).
    min_cadence : float
        Slowest stepping, steps/s: a (nearly) standing person keeps "stepping"
        on the spot at this rate, which leaves both feet where they are.
    max_cadence : float
        Fastest walking cadence, steps/s (≈ 150 steps/min at the walk–run transition).
    half_width_min, half_width_max : float
        Per-person lateral distance of each foot from the line of progress, m.
    placement_sd : float
        Step-to-step scatter of foot placement (stride variability), m.
    pass_phase : float
        Fraction of the stance, in [0, 1], at which the body passes beside the
        stance footprint (module docstring; default 0.5, mid-stance).
    """

    walk_ratio_mean: float = 0.0064
    walk_ratio_sd: float = 0.0005
    min_cadence: float = 0.5
    max_cadence: float = 2.5
    half_width_min: float = 0.07
    half_width_max: float = 0.10
    placement_sd: float = 0.01
    pass_phase: float = 0.5

    def __post_init__(self) -> None:
        check(self.walk_ratio_mean > 0, f"gait: walk_ratio_mean = {self.walk_ratio_mean} "
              "must be > 0")
        check(0 <= self.walk_ratio_sd < self.walk_ratio_mean / 3,
              f"gait: walk_ratio_sd = {self.walk_ratio_sd} must be in [0, mean/3)")
        check(0 < self.min_cadence < self.max_cadence,
              f"gait: min_cadence = {self.min_cadence}, max_cadence = {self.max_cadence} "
              "must satisfy 0 < min < max")
        check(0 <= self.half_width_min <= self.half_width_max,
              f"gait: half width range [{self.half_width_min}, {self.half_width_max}] is empty")
        check(self.placement_sd >= 0, f"gait: placement_sd = {self.placement_sd} must be >= 0")
        check(0.0 <= self.pass_phase <= 1.0,
              f"gait: pass_phase = {self.pass_phase} must be in [0, 1]")


def cadence(speed: FloatArray, walk_ratio: FloatArray | float, params: GaitParams) -> FloatArray:
    """Steps per second at ``speed`` (m/s) for walk ratio ``W`` (m per step/min).

    Notes
    -----
    ``C = sqrt(60 v / W)`` steps/min (Sekiya & Nagasaki 1998), i.e.
    ``f = sqrt(v / (60 W))`` steps/s, clipped to ``[min_cadence, max_cadence]``.
    """
    f = np.sqrt(np.maximum(speed, 0.0) / (60.0 * np.asarray(walk_ratio)))
    out: FloatArray = np.clip(f, params.min_cadence, params.max_cadence)
    return out


@dataclass(frozen=True, eq=False)
class Feet:
    """Foot centres of ``N`` people at ``T`` times.

    Parameters
    ----------
    left, right : (T, N, 2) ndarray
    phase : (T, N) ndarray
        Gait phase in steps: during ``[k, k+1)`` the stance foot is the left
        one for even ``k`` and the right one for odd ``k``.
    walk_ratio : (N,) ndarray
    """

    left: FloatArray
    right: FloatArray
    phase: FloatArray
    walk_ratio: FloatArray

    def stance(self) -> IntArray:
        """(T, N) 0 where the left foot is the stance foot, 1 where the right one is."""
        out: IntArray = (np.floor(self.phase).astype(np.int64) % 2)
        return out


def feet(times: FloatArray, pos: FloatArray, vel: FloatArray, heading: FloatArray,
         rng: np.random.Generator, params: GaitParams | None = None) -> Feet:
    """Where each person's two feet are.

    Parameters
    ----------
    times : (T,) ndarray
    pos, vel : (T, N, 2) ndarray
        Body centre and velocity.
    heading : (T, N) ndarray
        Walking direction (held while standing).
    rng : numpy.random.Generator
        Per-person walk ratio, stance width, initial phase, placement scatter.
    params : GaitParams, optional

    Returns
    -------
    Feet

    Notes
    -----
    The phase ``φ(t) = φ₀ + ∫ f(v) dt`` counts steps.  Step ``k`` (the time
    where ``φ ∈ [k, k+1)``) has one foot in stance on footprint ``F_k`` and the
    other swinging from ``F_{k−1}`` to ``F_{k+1}`` along
    ``F_{k−1} + ½(1 − cos πu)(F_{k+1} − F_{k−1})``, ``u = φ − k``, so it
    leaves and lands at rest and passes the stance foot mid-swing.
    Footprint ``F_k`` lies beside the body position at ``φ = k + c`` with
    ``c = pass_phase`` (½, mid-stance, by default), ``±`` the half stance
    width across the heading, so the body passes over the stance foot and a
    standing body leaves both feet still.  Step length is ``v / f(v)``; on a
    straight walk at constant speed the foot lands ``c·L`` ahead of the body.
    """
    p = params or GaitParams()
    n_t, n = pos.shape[0], pos.shape[1]
    W: FloatArray = np.maximum(rng.normal(p.walk_ratio_mean, p.walk_ratio_sd, n),
                               p.walk_ratio_mean / 2)
    half: FloatArray = np.asarray(rng.uniform(p.half_width_min, p.half_width_max, n))
    phi0: FloatArray = np.asarray(rng.uniform(0.0, 2.0, n))
    speed = np.hypot(vel[..., 0], vel[..., 1])
    f = cadence(speed, W[None, :], p)
    dt = np.diff(times)[:, None]
    phase = phi0[None, :] + np.vstack((np.zeros((1, n)),
                                       np.cumsum(0.5 * (f[1:] + f[:-1]) * dt, axis=0)))
    left = np.zeros((n_t, n, 2))
    right = np.zeros((n_t, n, 2))
    hc, hs = np.cos(heading), np.sin(heading)
    # one pass per person (vectorised over time); footprints are few per person
    for i in range(n):
        ph = phase[:, i]
        k = np.floor(ph).astype(np.int64)
        ks = np.arange(k[0] - 1, k[-1] + 2)
        tm = np.interp(ks + p.pass_phase, ph, times)
        cx = np.interp(tm, times, pos[:, i, 0])
        cy = np.interp(tm, times, pos[:, i, 1])
        ch = np.interp(tm, times, hc[:, i])
        sh = np.interp(tm, times, hs[:, i])
        norm = np.maximum(np.hypot(ch, sh), 1e-9)
        side = np.where(ks % 2 == 0, 1.0, -1.0) * half[i]     # left foot on even steps
        scatter = rng.normal(0.0, p.placement_sd, (ks.shape[0], 2)) if p.placement_sd else 0.0
        F = np.column_stack((cx - side * sh / norm, cy + side * ch / norm)) + scatter
        j = k - ks[0]                     # index of F_k in F
        u = ph - k
        s = 0.5 * (1.0 - np.cos(np.pi * u))
        stance_xy = F[j]
        swing_xy = F[j - 1] + s[:, None] * (F[j + 1] - F[j - 1])
        even = (k % 2 == 0)[:, None]
        left[:, i] = np.where(even, stance_xy, swing_xy)
        right[:, i] = np.where(even, swing_xy, stance_xy)
    return Feet(left, right, phase, W)
