"""Per-beam background ranges of a stack of scans, and a scanner's period (reference model)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from crowdscan.types import NS_PER_S, FloatArray, IntArray, Scanner


class RangeRule(Protocol):
    """What :func:`background_ranges` reads of its parameters."""

    @property
    def margin(self) -> float: ...

    @property
    def support_fraction(self) -> float: ...

    @property
    def min_support(self) -> int: ...


def background_ranges(ranges: FloatArray, params: RangeRule,
                      support_fraction: float | None = None,
                      majority: float | None = None) -> FloatArray:
    """Per-beam background range of a stack of scans: the farthest consistent surface.

    Parameters
    ----------
    ranges : (n_scans, n_beams) ndarray
        REP 117 ranges (NaN invalid, +inf no return).
    params : RangeRule
        Its ``margin``, ``support_fraction`` and ``min_support`` (a
        :class:`~crowdscan.background.reference.ReferenceParams`).
    support_fraction : float, optional
        Instead of ``params.support_fraction``.
    majority : float, optional
        Where one range has the support of more than this fraction of the
        valid returns, it is the background instead of the farthest
        candidate (the first pass's ``whole_majority``).

    Returns
    -------
    (n_beams,) ndarray
        Per beam, the median of the returns within ``margin / 2`` of the
        farthest finite range that has the support of ``support_fraction`` of
        the beam's valid returns (and ``min_support`` returns); ``+inf`` where
        no range has that support (a beam into open space, or one that only
        saw people pass): any later return there is foreground.

    Notes
    -----
    [C] §3 (background subtraction of an empty-floor scan); SPEC.md §2.1
    leaves the robust statistic open ("a high percentile or the mode of a
    range histogram").  A high percentile fails where a dense crowd hides the
    wall most of the time; the farthest well-supported range is the mode of
    the *far* end of the histogram, and the median of its returns removes the
    bias a percentile would have (registration needs unbiased ranges).
    """
    r = np.asarray(ranges, dtype=np.float64)
    n_scans, n_beams = r.shape
    finite = np.isfinite(r)
    n_valid = (~np.isnan(r)).sum(axis=0)
    w = params.margin / 2
    if not finite.any():
        return np.full(n_beams, np.inf)
    # all columns in one sorted key array: column b occupies [b·K, b·K + K), non-finite
    # values sit at the column's top as a sentinel, so one searchsorted counts the
    # returns within ±w of every return of every column at once
    top = float(np.max(r[finite])) + 4 * w + 1.0
    ordered = np.sort(np.where(finite, r, top), axis=0)           # (S, B) ascending
    K = 2.0 * top
    keys = (ordered + K * np.arange(n_beams)[None, :]).T.ravel()   # column-major, sorted
    support = (np.searchsorted(keys, keys + w, side="right")
               - np.searchsorted(keys, keys - w, side="left")).reshape(n_beams, n_scans).T
    share = params.support_fraction if support_fraction is None else support_fraction
    need = np.maximum(params.min_support, np.ceil(share * n_valid))
    candidate = (ordered < top) & (support >= need[None, :])
    has = candidate.any(axis=0)
    # farthest candidate: the last True of each sorted column
    last = n_scans - 1 - np.argmax(candidate[::-1], axis=0)
    far = np.take_along_axis(ordered, last[None, :], axis=0)[0]
    if majority is not None:
        # the range the beam returns most of the time, where it is more than `majority`
        most = np.argmax(np.where(ordered < top, support, -1), axis=0)
        held = np.take_along_axis(support, most[None, :], axis=0)[0] > majority * n_valid
        far = np.where(held, np.take_along_axis(ordered, most[None, :], axis=0)[0], far)
        has |= held
    far = np.where(has, far, 0.0)
    near = finite & (np.abs(r - far[None, :]) <= w)
    count = near.sum(axis=0)
    ordered = np.sort(np.where(near, r, np.inf), axis=0)
    lo = np.take_along_axis(ordered, np.maximum((count - 1) // 2, 0)[None, :], axis=0)[0]
    hi = np.take_along_axis(ordered, np.maximum(count // 2, 0)[None, :], axis=0)[0]
    out: FloatArray = np.where(has & (count > 0), 0.5 * (lo + hi), np.inf)
    return out


def scan_period(scanner: Scanner, stamps: Sequence[int] | IntArray, stride: int = 1) -> float:
    """The scanner's period: its ``scan_time``, else from the stamps of every ``stride``-th scan.

    The median stamp difference over ``stride``; 0.1 s without two distinct stamps.
    """
    if scanner.scan_time > 0.0:
        return scanner.scan_time
    diffs = np.diff(np.sort(np.asarray(stamps, dtype=np.int64)))
    diffs = diffs[diffs > 0]
    if not diffs.size:
        return 0.1
    return float(np.median(diffs.astype(np.float64))) / NS_PER_S / stride
