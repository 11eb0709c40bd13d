"""What one simulated scanner measures: when it sweeps, and the noise of its ranges.

The geometry (which surface each beam hits, :mod:`~crowdscan.simulation.raycast`)
is exact; this adds what a SICK-type scanner does to it: Gaussian range
noise, quantisation, float32 storage, dropouts, range limits and mixed pixels
at depth edges.  Each beam is labelled with what it hit (a person's column,
:data:`STATIC`, :data:`NO_RETURN` or :data:`MIXED`).
"""

from __future__ import annotations

import math

import numpy as np

from crowdscan.simulation.scene import SensorParams
from crowdscan.types import NS_PER_S, FloatArray, IntArray

NO_RETURN = -2
"""``hit_id`` of a beam without a valid return (beyond max range, dropout, too close)."""
STATIC = -1
"""``hit_id`` of a beam that hit the static scene."""
MIXED = -3
"""``hit_id`` of a mixed pixel: a phantom return between a near and a far surface."""


def scan_stamps(sensor: SensorParams, duration: float) -> IntArray:
    """(n,) stamps in ns of a scanner's sweeps in ``[0, duration)``."""
    n = max(math.ceil((duration - sensor.phase) * sensor.rate - 1e-9), 0)
    k = np.arange(n, dtype=np.float64)
    out: IntArray = np.round((sensor.phase + k / sensor.rate) * NS_PER_S).astype(np.int64)
    return out[out < round(duration * NS_PER_S)]


def mixed_pixels(true_range: FloatArray, hit: IntArray, sensor: SensorParams,
                 rng: np.random.Generator) -> tuple[FloatArray, IntArray]:
    """Mixed pixels at depth edges (the beam spot straddles a near and a far surface).

    At each jump of more than ``mixed_jump`` between neighbouring beams with
    a finite far side, with probability ``mixed_pixel`` the far beam returns
    a range uniformly between 10 % and 90 % of the way from the near surface
    to the far one; it is labelled :data:`MIXED`.  This is the "veiling"
    artefact of SICK-type scanners at object edges (e.g. Ye & Borenstein,
    ICRA 2002, on the LMS200).
    """
    if sensor.mixed_pixel <= 0.0 or true_range.shape[0] < 2:
        return true_range, hit
    draw = rng.random(true_range.shape[0] - 1)
    frac = rng.uniform(0.1, 0.9, true_range.shape[0] - 1)
    a, b = true_range[:-1], true_range[1:]
    with np.errstate(invalid="ignore"):
        jump = np.isfinite(a) & np.isfinite(b) & (np.abs(a - b) > sensor.mixed_jump)
    pick = np.flatnonzero(jump & (draw < sensor.mixed_pixel))
    if pick.size == 0:
        return true_range, hit
    near, far = np.minimum(a[pick], b[pick]), np.maximum(a[pick], b[pick])
    beam = np.where(a[pick] > b[pick], pick, pick + 1)
    r, h = true_range.copy(), hit.copy()
    r[beam] = near + frac[pick] * (far - near)
    h[beam] = MIXED
    return r, h


def measure(true_range: FloatArray, hit: IntArray, sensor: SensorParams,
            rng: np.random.Generator) -> tuple[FloatArray, IntArray]:
    """Noise, quantisation, dropouts and range limits of one sweep.

    Ranges are Gaussian-noised, rounded to ``quantum`` and stored as float32
    (what a LaserScan carries); beyond ``range_max`` → +Inf, below
    ``range_min`` or dropped out → NaN; neither counts as a hit.
    """
    n = true_range.shape[0]
    noise = rng.standard_normal(n) * sensor.noise_sigma
    drop = rng.random(n) < sensor.dropout
    r = true_range + noise
    if sensor.quantum > 0:
        with np.errstate(invalid="ignore"):
            r = np.round(r / sensor.quantum) * sensor.quantum
    r = r.astype(np.float32).astype(np.float64)
    far = ~(r < sensor.range_max)            # also the +Inf of no hit
    near = r < sensor.range_min
    r = np.where(far, np.inf, r)
    r = np.where(near | drop, np.nan, r)
    out_hit = np.where(far | near | drop, NO_RETURN, hit).astype(np.int64)
    return r, out_hit
