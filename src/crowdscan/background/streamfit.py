"""A stream's learning scans kept for the refits: :func:`background_ranges` without re-sorting.

The stream background is fitted again every ``bootstrap_time`` to *all* its
scans so far (:meth:`ReferenceBackground.foreground`); each fit by
:func:`~crowdscan.background.ranges.background_ranges` sorts every beam's
returns and counts each return's support from scratch, O(scans · beams ·
log) and growing with the window.  :class:`StreamFit` keeps the beams'
finite returns sorted, with the support of each, and merges the scans that
came since the last fit into them (their supports added with a difference
array), so a fit costs a few passes over the returns.

The fit is the same: per beam, the farthest finite return with at least
``max(min_support, ceil(support_fraction · valid returns))`` returns within
``margin / 2`` of it, and the median of those.  Returns are compared as
``return + K · beam`` in one sorted array (as ``background_ranges`` does,
with ``K`` a power of two here, fixed until a larger return comes): for
ranges read as float32 — every recording's — these keys are exact and no two
returns are within rounding of ``margin / 2`` apart, so the fits are equal
bit for bit (``tests/background/test_background_streamfit.py``).
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from crowdscan.background.ranges import RangeRule
from crowdscan.types import BoolArray, FloatArray, IntArray

T = TypeVar("T", bound=np.generic)


class StreamFit:
    """The sorted finite returns of a stream's scans so far, per beam, and their support.

    Parameters
    ----------
    n_beams : int
    margin : float
        Returns within ``margin / 2`` of each other support each other.
    merge_every : int
        Merge the new scans every this many (0: only at a fit), at scans
        ``phase``, ``phase + merge_every``, …: a fit then merges the last few
        only, and several scanners (other phases) merge in other frames.
        When the merges happen changes nothing in the fits.
    phase : int
    """

    def __init__(self, n_beams: int, margin: float, merge_every: int = 0,
                 phase: int = 0) -> None:
        self.n_beams = n_beams
        self.w = margin / 2
        self.merge_every = merge_every
        self.phase = phase
        self.n_scans = 0
        self._rows: FloatArray = np.empty((16, n_beams))
        self._stamps: list[int] = []
        self._merged = 0                          # rows in the sorted arrays
        self._scale = 0.0                         # K; 0 before the first finite return
        self._keys: FloatArray = np.empty(0)      # value + K · beam, ascending
        self._values: FloatArray = np.empty(0)
        self._beam: IntArray = np.empty(0, dtype=np.int64)
        self._support: IntArray = np.empty(0, dtype=np.int64)
        self._valid: IntArray = np.zeros(n_beams, dtype=np.int64)
        self._any_valid = False

    def add(self, ranges: FloatArray, stamp_ns: int) -> None:
        """One scan (copied)."""
        if self.n_scans == self._rows.shape[0]:
            grown = np.empty((2 * self.n_scans, self.n_beams))
            grown[:self.n_scans] = self._rows
            self._rows = grown
        self._rows[self.n_scans] = ranges
        self._stamps.append(stamp_ns)
        self.n_scans += 1
        self._any_valid = self._any_valid or not np.isnan(ranges).all()
        if self.merge_every and (self.n_scans + self.phase) % self.merge_every == 0:
            self._merge()

    def all_nan(self) -> bool:
        """True while every return so far is invalid (NaN)."""
        return not self._any_valid

    def rows(self) -> FloatArray:
        """(n_scans, n_beams) every scan so far, oldest first (a view)."""
        return self._rows[:self.n_scans]

    def stamps(self) -> list[int]:
        """The scans' stamps, ns."""
        return self._stamps

    def _keyed(self, values: FloatArray, beams: IntArray) -> FloatArray:
        out: FloatArray = values + self._scale * beams
        return out

    def _merge(self) -> None:
        """Merge the scans since the last fit into the sorted returns and their supports."""
        new = self._rows[self._merged:self.n_scans]
        self._merged = self.n_scans
        self._valid += (~np.isnan(new)).sum(axis=0)
        fin = np.isfinite(new)
        if not fin.any():
            return
        beams = np.broadcast_to(np.arange(self.n_beams), new.shape)[fin]
        values = new[fin]
        # returns are positive (REP 117 decoding); K above four times the largest keeps
        # every beam's keys apart and, a power of two, exact for float32 ranges
        top = float(values.max())
        if 4.0 * top + 4.0 * self.w >= self._scale:
            self._scale = float(2.0 ** np.ceil(np.log2(4.0 * top + 4.0 * self.w + 1.0)))
            self._keys = self._keyed(self._values, self._beam)
        keys = self._keyed(values, beams)
        order = np.argsort(keys, kind="stable")
        keys, values, beams = keys[order], values[order], beams[order]
        w = self.w
        # each new return's neighbours among the old ones: a run [lo, hi) of the sorted keys
        lo = np.searchsorted(self._keys, keys - w, side="left")
        hi = np.searchsorted(self._keys, keys + w, side="right")
        support = (hi - lo) + (np.searchsorted(keys, keys + w, side="right")
                               - np.searchsorted(keys, keys - w, side="left"))
        n = self._keys.shape[0]
        gained = np.cumsum(np.bincount(lo, minlength=n + 1) - np.bincount(hi, minlength=n + 1))
        old_support = self._support + gained[:n]
        # where the new returns go in the merged arrays (np.insert's rule), found once
        at = np.searchsorted(self._keys, keys, side="right") + np.arange(keys.shape[0])
        old = np.ones(n + keys.shape[0], dtype=np.bool_)
        old[at] = False
        self._keys = _merged(self._keys, keys, at, old)
        self._values = _merged(self._values, values, at, old)
        self._beam = _merged(self._beam, beams, at, old)
        self._support = _merged(old_support, support, at, old)

    def fit(self, params: RangeRule) -> FloatArray:
        """(n_beams,) :func:`~crowdscan.background.ranges.background_ranges` of the scans so far."""
        self._merge()
        out = np.full(self.n_beams, np.inf)
        n = self._keys.shape[0]
        if not n:
            return out
        need = np.maximum(params.min_support, np.ceil(params.support_fraction * self._valid))
        candidate = self._support >= need[self._beam]
        # the farthest candidate of each beam: the last one before the beam's end
        ends = np.searchsorted(self._beam, np.arange(self.n_beams), side="right")
        starts = np.searchsorted(self._beam, np.arange(self.n_beams), side="left")
        last = np.maximum.accumulate(np.where(candidate, np.arange(n), -1))
        far = last[np.maximum(ends - 1, 0)]
        has = (ends > starts) & (far >= starts)
        b = np.flatnonzero(has)
        key = self._keys[far[b]]
        lo = np.searchsorted(self._keys, key - self.w, side="left")
        count = np.searchsorted(self._keys, key + self.w, side="right") - lo
        v = self._values
        out[b] = 0.5 * (v[lo + (count - 1) // 2] + v[lo + count // 2])
        return out


def _merged(old: NDArray[T], new: NDArray[T], at: IntArray, keep: BoolArray) -> NDArray[T]:
    """``old`` with ``new`` at the positions ``at`` of the result (``keep``: the others)."""
    out = np.empty(keep.shape[0], dtype=old.dtype)
    out[keep] = old
    out[at] = new
    return out
