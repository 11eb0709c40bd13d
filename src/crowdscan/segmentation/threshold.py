"""The baseline: threshold segmentation of one scan ([R] §4, SPEC §3.1).

Consecutive returns belong to one segment iff their Euclidean distance is at
most ``d_max`` and their angular gap at most ``φ_max``.  A segment counts as a
pedestrian when its width passes the size model, i.e. ``l_min ≤ w ≤ l_max``
(the inflection points of [R] eq. 18, where ``P_ped`` crosses 0.5): a hard
decision, as [R] compares it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from crowdscan.params import check
from crowdscan.segmentation.fuzzy import (
    ScanSegmentation,
    empty_segmentation,
    node_widths,
    pedestrian_probability,
    scan_returns,
)
from crowdscan.types import Scan, read_only


@dataclass(frozen=True)
class ThresholdParams:
    """Parameters of the threshold baseline.

    Parameters
    ----------
    d_max : float
        Largest distance (metres) between consecutive returns of one segment;
        [R] compares 0.35, 0.25 and 0.20.  Default 0.25 m.
    phi_max : float
        Largest angular gap (radians) between consecutive returns of one segment.
        Default 0.0175 rad (1°, four beams at 0.25°).
    l_min, l_max : float
        Size model: a segment is a pedestrian iff ``l_min ≤ w ≤ l_max``
        (same defaults as :class:`~crowdscan.segmentation.fuzzy.FuzzyParams`).
    delta_l : float
        Half-width of the soft size model reported as ``p_ped`` (not used for
        the count).
    beam_width : bool
        Add one beam's angle to ``δφ`` in the width, as the fuzzy segmentation.
    """

    d_max: float = 0.25
    phi_max: float = 0.0175
    l_min: float = 0.15
    l_max: float = 0.75
    delta_l: float = 0.08
    beam_width: bool = True

    def __post_init__(self) -> None:
        for name in ("d_max", "phi_max", "l_min", "l_max", "delta_l"):
            value = getattr(self, name)
            check(isinstance(value, int | float) and math.isfinite(value),
                  f"{name} = {value!r} must be a finite number")
        check(self.d_max > 0.0, f"d_max = {self.d_max} must be > 0")
        check(self.phi_max > 0.0, f"phi_max = {self.phi_max} must be > 0")
        check(self.delta_l > 0.0, f"delta_l = {self.delta_l} must be > 0")
        check(self.l_min >= 0.0, f"l_min = {self.l_min} must be >= 0")
        check(self.l_min < self.l_max,
              f"l_min = {self.l_min} must be < l_max = {self.l_max}")


def threshold_segmentation(ranges: ArrayLike, angles: ArrayLike, resolution: float,
                           params: ThresholdParams, *, beams: ArrayLike | None = None,
                           scanner_index: int = 0, stamp_ns: int = 0) -> ScanSegmentation:
    """Threshold-segment one scanner's dynamic returns and count pedestrians.

    Parameters
    ----------
    ranges, angles : (L,) array_like
        Finite ranges and beam angles of the returns, in angular order.
    resolution : float
        Angular resolution (for the width's beam term).
    params : ThresholdParams
    beams : (L,) array_like of int, optional
    scanner_index, stamp_ns : int

    Returns
    -------
    ScanSegmentation
        One root node per segment (strength 1, ``p_cv`` 1), ``probability`` 1
        when the size passes and 0 otherwise; ``count`` = number passing.

    Notes
    -----
    [R] §4 and §5.4 (SPEC §3.1, §3.8).
    """
    r = np.asarray(ranges, dtype=np.float64).reshape(-1)
    a = np.asarray(angles, dtype=np.float64).reshape(-1)
    L = r.shape[0]
    b = (np.arange(L, dtype=np.int64) if beams is None
         else np.asarray(beams, dtype=np.int64).reshape(-1))
    if L == 0:
        return empty_segmentation("threshold", scanner_index, stamp_ns)
    x, y = r * np.cos(a), r * np.sin(a)
    dist = np.hypot(np.diff(x), np.diff(y))
    gap = np.abs(np.diff(a))
    cut = np.flatnonzero((dist > params.d_max) | (gap > params.phi_max + 1e-9))
    start = np.concatenate(([0], cut + 1)).astype(np.int64)
    stop = np.concatenate((cut + 1, [L])).astype(np.int64)
    n = start.shape[0]
    width = node_widths(r, a, start, stop, resolution, params.beam_width)
    passes = ((width >= params.l_min) & (width <= params.l_max)).astype(np.float64)
    ones = np.ones(n)
    return ScanSegmentation(
        "threshold", scanner_index, int(stamp_ns), read_only(b.copy()), read_only(r.copy()),
        read_only(a.copy()), read_only(start), read_only(stop), read_only(ones), read_only(width),
        read_only(pedestrian_probability(width, params.l_min, params.l_max, params.delta_l)),
        read_only(ones.copy()), read_only(passes), read_only(np.full(n, -1, dtype=np.int64)),
        read_only(ones.copy()), read_only(passes.copy()), float(passes.sum()))


def segment_scan_threshold(scan: Scan, params: ThresholdParams, mask: ArrayLike | None = None,
                           scanner_index: int = 0) -> ScanSegmentation:
    """Threshold-segment the (dynamic) returns of one scan (see :func:`threshold_segmentation`)."""
    beams, r, a = scan_returns(scan, mask)
    seg = threshold_segmentation(r, a, scan.scanner.resolution, params, beams=beams,
                                 scanner_index=scanner_index, stamp_ns=scan.stamp_ns)
    return dataclasses.replace(seg, scan_ranges=scan.ranges, _world={})
