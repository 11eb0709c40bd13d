"""Cui's stance-foot detector: accumulated distribution, Parzen window, new maxima.

A foot that stands still (the stance foot of a walking person) piles up laser
points in a few cells of a world-frame image accumulated over a short sliding
window of frames; a swinging foot smears its points along its path.  The
Parzen density of the accumulated counts therefore has a local maximum at
every stance foot, and a maximum that appears and stays put for a short dwell
time is a foot that has just landed: [C]'s measurement (SPEC.md §4.2–§4.4;
[C] takes a maximum absent from the previous frame, which means something
else at every frame rate — :meth:`Accumulator.step`).

Sparse by construction
----------------------
The image is never allocated.  Each frame's points are turned into integer
cell keys; the window's counts are a sorted array of occupied cells and their
counts, recounted every frame from the window's points by one sort.  The
density is evaluated exactly, but only at the candidate cells of the maximum
search (those hit in the latest frame, see :meth:`Accumulator.maxima`), from
the occupied cells within the kernel's support — found as contiguous runs of
the sorted keys (:func:`key_pairs`), no tree and no image — so the cost grows
with the number of points, not with the floor area (a table of each row's
first cell is used only while the rows span a few times the cells).  There
is no floor to configure: points anywhere within 2³⁰ cells of the origin
(10⁷ m at 1 cm) are accepted, beyond that →
:class:`~crowdscan.errors.InputError`.

Units of the density
--------------------
[C] eq. 1 normalises the Parzen density by the number of samples ``n``; that
makes a foot's peak depend on how many *other* people are in view.  Here the
density is ``D(x) = (1/F) Σ_c n_c k(x − x_c)`` with the un-normalised kernel
``k(z) = exp(−|z|²/2h²)`` (so ``D = 2πh² n p̂ / F``, a monotone rescaling of
eq. 1 for one image) and ``F`` the number of frames in a full window: *kernel-
weighted points per frame*.  A foot seen by one scanner with three beams per
frame that stands still for the whole window peaks near 3, whatever the crowd
(and whatever the frame rate).
The kernel is truncated to the square ``|Δx|, |Δy| ≤ r`` cells with
``r = int(truncate · h / cell + 0.5)`` — exactly what
:func:`scipy.ndimage.gaussian_filter` does, so :func:`dense_density` is an exact
oracle.

The normalised intensity used by the tracker's coherency likelihood
(SPEC.md §5.2) is ``clip(D / saturation, floor, 1)``: a fixed scale rather than
the image maximum, so that one person's intensity does not change when
another person stands still somewhere else.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter
from scipy.spatial import cKDTree

from crowdscan.errors import ConfigError, InputError
from crowdscan.legs.cells import (
    MASK,
    OFFSET,
    SHIFT,
    band_pairs,
    cell_indices,
    cell_keys,
    decode_keys,
    distinct_sorted,
    key_pairs,
    row_pairs,
    run_bounds,
    run_counts,
)
from crowdscan.legs.dwell import DwellTest
from crowdscan.params import check
from crowdscan.types import NS_PER_S, BoolArray, Detections, FloatArray, IntArray, Points

#: the accumulator finds bands by a table of each row's first cell (one gather
#: per band end, no binary search) while the window's rows span at most this
#: many times its cells (plus a few thousand): the table costs O(span) a frame
_ROW_TABLE_LIMIT = 8
#: frame intervals whose median is the frame period when it is not configured
_PERIOD_FRAMES = 4


@dataclass(frozen=True)
class AccumulationParams:
    """Parameters of the accumulated-distribution detector ([C] §4.2).

    Parameters
    ----------
    window : float
        Length of the sliding window, seconds (default 0.2 s: a third of a
        ~0.6 s stance phase, so a landed foot is found within a few frames,
        and several times what a swing foot needs to cross a foot's width).
        The window holds the latest ``round(window / period)`` frames; a
        window shorter than one frame period is a ConfigError.
    cell : float
        Cell size of the accumulated image, metres (default 0.02).
    h : float
        Parzen kernel width (Gaussian σ), metres, ≈ foot size (default 0.04).
    truncate : float
        The kernel is cut at ``truncate · h`` along each axis (default 3).
    min_density : float
        Minimum density of a maximum, kernel-weighted points per frame
        (default 0.6: a foot seen with one return per frame over 60 % of the
        window; a swing foot at ≥ 1 m/s stays well below).
    peak_radius : float
        A maximum is the highest density within this radius, metres (default
        0.12: a leg seen from several sides leaves arcs up to ~14 cm apart
        that must give one maximum, while two feet 15 cm apart must stay
        two).
    new_radius : float
        While a reported maximum was seen within this radius in the last
        ``memory`` seconds, no other maximum there is reported new (default
        0.12 m, as ``peak_radius``: one foot is reported once).
    saturation : float
        Density mapped to intensity 1 (default 2 points per frame).
    floor : float
        Intensity of empty floor, > 0 so that ``ln`` is finite (default 1e-3).
    sigma : float
        Standard deviation of a foot measurement, metres, for the detections'
        covariance (default 0.05); in (0, 10].
    frame_period : float
        Nominal frame period, seconds; 0 (default) = the median of the first
        four frame intervals (no detections before the fifth frame).
    recent : int
        Maxima are searched among cells hit in the latest ``recent`` frames
        (default 1; 0 = every cell of the window, [C]'s plain search).  See
        :meth:`Accumulator.maxima`.  With more than one, a maximum whose cell
        was not hit in the latest frame keeps its foot alive (a persisting
        maximum) but is never reported new: a swing foot's trail stays put in
        the window and would pass the dwell test.
    recent_time : float
        The same in seconds, for every frame rate: the latest ``max(1,
        round(recent_time / period))`` frames (default 0 = ``recent`` frames).
        0.1 s found more of the sparse people (1–30 returns in 0.5 s) of the
        randomised family's tuning seeds, but cost ``corridor`` IDF1
        (``docs/results.md`` §9.5): not the default.
    memory : float
        A reported (or waiting) maximum not seen for longer than this is
        forgotten, seconds (default 0.1 s, at least one frame period): a
        stance foot missed for a frame or two (occlusion, a scanner's scan
        missing from a frame) is not reported as landing again, nor does it
        restart its dwell.
    dwell : float
        A maximum is a measurement (*new*) once it has stayed within
        ``still_radius`` of where it first appeared for this long, seconds,
        each frame counting for one frame period (default 0.05 s: at once at
        10 Hz — [C]'s rule —, on the 2nd frame at 30 and 40 Hz).  Seconds,
        not frames, so that the test means the same at every frame rate.  A
        longer dwell rejects swing feet at low rates too (0.15 s: 2 frames at
        10 Hz) but reports landings later, which the tracker pays for (see
        ``docs/results.md``); 0 = new on the frame a maximum appears.  See
        :meth:`Accumulator.step`.
    still_radius : float
        A maximum that stays within this radius of its first position stays
        put, metres (default 0.04: a stance foot's maximum wanders by 1–2 cm).
        A swinging foot (≥ 1.5 m/s) leaves it within a frame at ≥ 40 Hz and
        always before ``dwell`` has passed (``still_radius / dwell`` =
        0.8 m/s), whatever the frame rate; 0.05 let a 40 Hz swing foot,
        whose window-smeared maximum trails it, through now and then.
    rate_weighted : bool
        Scanners of different rates: each return of a scanner ``k`` times
        slower than the fastest (``scan_time``, rounded) counts ``k`` times,
        so the density is returns per *scan* of whichever scanner sees a foot,
        not per frame (default true; no effect when all scanners have one rate;
        :func:`crowdscan.pipeline.rate_weights`).
    """

    window: float = 0.2
    cell: float = 0.02
    h: float = 0.04
    truncate: float = 3.0
    min_density: float = 0.6
    peak_radius: float = 0.12
    new_radius: float = 0.12
    saturation: float = 2.0
    floor: float = 1e-3
    sigma: float = 0.05
    frame_period: float = 0.0
    recent: int = 1
    recent_time: float = 0.0
    memory: float = 0.1
    dwell: float = 0.05
    still_radius: float = 0.04
    rate_weighted: bool = True

    def __post_init__(self) -> None:
        for name in ("window", "cell", "h", "truncate", "peak_radius", "new_radius",
                     "saturation", "sigma"):
            value = getattr(self, name)
            check(np.isfinite(value) and value > 0, f"{name} = {value} must be > 0")
        check(self.sigma <= 10.0, f"sigma = {self.sigma} must be <= 10 m: the filter diverges")
        check(np.isfinite(self.min_density) and self.min_density > 0,
              f"min_density = {self.min_density} must be > 0")
        check(0 < self.floor <= 1, f"floor = {self.floor} must be in (0, 1]")
        check(self.cell <= self.h, f"cell = {self.cell} must not exceed h = {self.h}")
        check(self.frame_period >= 0, f"frame_period = {self.frame_period} must be >= 0")
        check(self.recent >= 0, f"recent = {self.recent} must be >= 0")
        check(np.isfinite(self.recent_time) and self.recent_time >= 0,
              f"recent_time = {self.recent_time} must be >= 0")
        check(np.isfinite(self.memory) and self.memory >= 0,
              f"memory = {self.memory} must be >= 0")
        check(np.isfinite(self.dwell) and self.dwell >= 0,
              f"dwell = {self.dwell} must be >= 0")
        check(np.isfinite(self.still_radius) and self.still_radius > 0,
              f"still_radius = {self.still_radius} must be > 0")
        if self.frame_period > 0:
            _check_window(self.window, self.frame_period)

    @property
    def radius_cells(self) -> int:
        """Kernel half-width ``r`` in cells (as :func:`scipy.ndimage.gaussian_filter`)."""
        return int(self.truncate * self.h / self.cell + 0.5)


def _check_window(window: float, period: float) -> None:
    # 5 % slack: a measured period carries stamp jitter (a "10 Hz" scanner measures
    # 0.10003 s), and a window of one nominal period still holds one frame
    if window < period * 0.95:
        raise ConfigError(
            f"window = {window} s is shorter than one frame period ({period:.6g} s)")



def _recent_frames(params: AccumulationParams, period: float) -> int:
    """Frames whose cells are searched for maxima at this frame period (``recent_time``
    in frames, else ``recent``)."""
    if params.recent_time > 0:
        return max(1, round(params.recent_time / period))
    return params.recent


def dense_density(xy: FloatArray, params: AccumulationParams, n_frames: float,
                  ) -> tuple[FloatArray, IntArray]:
    """Dense oracle of the windowed density on the bounding box of ``xy``.

    Builds the full count image and filters it with
    :func:`scipy.ndimage.gaussian_filter` — for tests on small scenes only.

    Parameters
    ----------
    xy : (N, 2) ndarray
        All points in the window.
    params : AccumulationParams
    n_frames : float
        ``F``, the number of frames in a full window.

    Returns
    -------
    density : (W, H) ndarray
        ``D`` at the cell centres (units as :class:`Accumulator`).
    origin : (2,) ndarray of int64
        Cell index of ``density[0, 0]``.
    """
    ij = np.floor(np.asarray(xy, dtype=np.float64) / params.cell).astype(np.int64)
    r = params.radius_cells
    origin = ij.min(axis=0) - r
    shape = ij.max(axis=0) - origin + r + 1
    counts = np.zeros(tuple(int(s) for s in shape))
    np.add.at(counts, (ij[:, 0] - origin[0], ij[:, 1] - origin[1]), 1.0)
    s = params.h / params.cell
    # gaussian_filter normalises its 1-D kernel; undo that to get Σ n_c k(Δ)
    k1 = np.exp(-0.5 * (np.arange(-r, r + 1) / s) ** 2).sum()
    out = gaussian_filter(counts, sigma=s, truncate=params.truncate, mode="constant")
    density: FloatArray = out * k1**2 / n_frames
    return density, origin


class Accumulator:
    """Sliding-window accumulated image with sparse Parzen density and maxima.

    Parameters
    ----------
    params : AccumulationParams

    Notes
    -----
    [C] §4.2: accumulation, Parzen window (eq. 1–2, isotropic Gaussian of width
    ``h``), local maximum search, newly appeared maxima as measurements.
    One instance holds the state of one recording; feed it frames in time
    order.
    """

    def __init__(self, params: AccumulationParams | None = None) -> None:
        self.params = params or AccumulationParams()
        p = self.params
        self._period_ns = round(p.frame_period * NS_PER_S) if p.frame_period > 0 else 0
        self._n_frames = (max(1, round(p.window / p.frame_period))
                          if p.frame_period > 0 else 0)
        # frames whose cells are the maxima's candidates (recent, or recent_time)
        self._recent = _recent_frames(p, p.frame_period) if p.frame_period > 0 else p.recent
        # per frame in the window: its distinct cells and all its points' cells, sorted
        self._frames: deque[tuple[IntArray, IntArray]] = deque()
        self._keys: IntArray = np.zeros(0, np.int64)
        self._counts: IntArray = np.zeros(0, np.int64)
        self._window_arrays()
        self._last_stamp: int | None = None
        self._stamps: list[int] = []
        # the maxima followed for the dwell test (see step)
        self._dwell = DwellTest(p.memory, p.dwell, p.still_radius, p.new_radius)
        self._tree: cKDTree | None = None
        self._cells: FloatArray = np.zeros((0, 2))
        # the kernel's half-width, once (a property computed on every access)
        self._r = r = p.radius_cells
        # squared cell distance → kernel weight, over the truncated square kernel
        w_table = np.exp(-0.5 * np.arange(2 * r * r + 1) * (p.cell / p.h) ** 2)
        # the same weights (and whether within peak_radius) by a pair's offset index
        # dx · (2r + 1) + (dy + r) of _pairs: one gather per pair, no d2 to compute.
        # The index lies in [−r(2r + 1), (r + 1)(2r + 1)); negative ones wrap
        # around, onto the table's end, which the non-negative ones do not reach
        dx, dyr = np.divmod(np.arange((2 * r + 1) ** 2) - r * (2 * r + 1), 2 * r + 1)
        d2 = dx * dx + (dyr - r) ** 2
        slot = dx * (2 * r + 1) + dyr
        self._w_offset = np.empty(slot.size)
        self._w_offset[slot] = w_table[d2]
        rp = p.peak_radius / p.cell
        self._near_offset = np.empty(slot.size, bool)
        self._near_offset[slot] = d2 <= rp * rp

    # ------------------------------------------------------------------ state
    @property
    def n_frames(self) -> int:
        """``F``: frames in a full window (0 until the frame period is known)."""
        return self._n_frames

    @property
    def occupied(self) -> tuple[IntArray, IntArray]:
        """The window's occupied cells: ``(M, 2)`` cell indices and ``(M,)`` counts."""
        return decode_keys(self._keys), self._counts.copy()

    def _update(self, points: Points, stamp_ns: int) -> None:
        if self._last_stamp is not None and stamp_ns <= self._last_stamp:
            raise InputError(f"frame at t={stamp_ns / NS_PER_S:.6f} s is not after the "
                             f"previous frame (t={self._last_stamp / NS_PER_S:.6f} s)")
        self._last_stamp = stamp_ns
        if self._n_frames == 0:
            # the period is the median of the first intervals: one short or long
            # first interval (a scanner's scan missing from a frame) cannot skew it
            self._stamps.append(stamp_ns)
            if len(self._stamps) > _PERIOD_FRAMES:
                self._period_ns = int(np.median(np.diff(self._stamps)))
                period = self._period_ns / NS_PER_S
                _check_window(self.params.window, period)
                self._n_frames = max(1, round(self.params.window / period))
                self._recent = _recent_frames(self.params, period)
        cells = cell_keys(points.xy, self.params.cell)
        cells.sort()  # a fresh array
        self._frames.append((distinct_sorted(cells), cells))
        limit = self._n_frames or _PERIOD_FRAMES + 1
        while len(self._frames) > limit:
            self._frames.popleft()
        # the window's counts from its frames' points by one sort (integer counts:
        # exact whichever way); numpy's SIMD sort of ~1500 keys cost less than
        # merging the new frame and subtracting the old one
        cells = np.concatenate([cells for _, cells in self._frames])
        cells.sort()
        self._keys, self._counts = run_counts(cells)
        self._window_arrays()
        self._tree = None

    def _window_arrays(self) -> None:
        """Per-window arrays that every density evaluation of the frame reads.

        The occupied cells' rows and columns (offset, as packed) and the table
        of each row's first cell (the band search of :func:`band_pairs`), their
        counts as floats and their cell coordinates as floats (the mean-shift
        step of :meth:`maxima`): made once per window, not converted per pair.
        """
        self._rows = self._keys >> SHIFT
        self._cols = self._keys & MASK
        self._fcounts = self._counts.astype(np.float64)
        self._fx = (self._rows - OFFSET).astype(np.float64)
        self._fy = (self._cols - OFFSET).astype(np.float64)
        self._row_start: tuple[IntArray, int] | None = None
        rows = self._rows
        if rows.size:
            base = int(rows[0])
            span = int(rows[-1]) - base + 1
            if span <= _ROW_TABLE_LIMIT * rows.size + 4096:
                # start[t] is the first cell of the first row at or above base + t:
                # each distinct row's first cell, repeated over the rows from the
                # previous distinct row (exclusive) up to it (a bincount's cumsum
                # costs ~2.5 ns a row, 4 µs over the ~1700 rows of hall's window)
                first = run_bounds(rows)
                upto = rows.take(first[1:], mode="clip")
                upto[-1] = base + span  # the row past the last: all cells below it
                gap = np.empty(first.size, np.int64)
                gap[0] = 1
                np.subtract(upto, rows.take(first[:-1]), out=gap[1:])
                self._row_start = first.repeat(gap), base

    def _pairs(self, qx: IntArray, qy: IntArray) -> tuple[IntArray, IntArray, IntArray]:
        """:func:`key_pairs` of the query cells ``qx, qy`` (offset, as packed) and the
        window, with offset indices, not d2.

        Returns ``qi, cj`` and each pair's ``dx · (2r + 1) + dy + r``, the index
        of the ``_w_offset`` and ``_near_offset`` tables (``r`` for a cell's
        pair with itself, ``< r`` when the occupied cell's key is the lower).
        """
        r = self._r
        pairs = band_pairs(qx, qy, self._rows, self._cols, r, self._row_start)
        if pairs is None:
            qi, cj, _ = row_pairs((qx << SHIFT) + qy, self._keys, r)
            dx = self._rows[cj] - qx[qi]
            dyr = self._cols[cj] - (qy - r)[qi]
        else:
            qi, cj, dx, dyr = pairs
        offset: IntArray = dx * (2 * r + 1) + dyr
        return qi, cj, offset

    def _cell_tree(self) -> cKDTree:
        if self._tree is None:
            self._cells = decode_keys(self._keys).astype(np.float64)
            self._tree = cKDTree(self._cells)
        return self._tree

    # --------------------------------------------------------------- density
    def density_at(self, xy: FloatArray) -> FloatArray:
        """Windowed density ``D`` at arbitrary points.

        Parameters
        ----------
        xy : (K, 2) ndarray
            World-frame query points.

        Returns
        -------
        (K,) ndarray
            Kernel-weighted points per frame (see the module docstring); 0 where
            no occupied cell lies within the kernel's support.
        """
        q = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        out = np.zeros(q.shape[0])
        if q.shape[0] == 0 or self._keys.size == 0 or self._n_frames == 0:
            return out
        p = self.params
        r = p.radius_cells
        tree = self._cell_tree()
        # query in cell units relative to cell centres (cell (i, j) is centred at i + 0.5)
        qc = q / p.cell - 0.5
        qtree = cKDTree(qc)
        pairs = qtree.sparse_distance_matrix(tree, r + 0.5, p=np.inf, output_type="ndarray")
        if pairs.size == 0:
            return out
        qi = pairs["i"].astype(np.int64)
        cj = pairs["j"].astype(np.int64)
        d = qc[qi] - self._cells[cj]
        w = np.exp(-0.5 * (d * d).sum(axis=1) * (p.cell / p.h) ** 2) * self._counts[cj]
        raw = np.bincount(qi, weights=w, minlength=q.shape[0])
        result: FloatArray = raw / self._n_frames
        return result

    def intensity_at(self, xy: FloatArray) -> FloatArray:
        """Normalised accumulated-image intensity in ``(0, 1]``.

        Parameters
        ----------
        xy : (K, 2) ndarray
            World-frame query points.

        Returns
        -------
        (K,) ndarray
            ``clip(D / saturation, floor, 1)``; ``floor`` > 0 on empty floor so
            that its logarithm is finite.
        """
        return self._intensity(self.density_at(xy))

    def _intensity(self, density: FloatArray) -> FloatArray:
        """``clip(D / saturation, floor, 1)``."""
        p = self.params
        # min(max(·)): np.clip's checks cost more than the two calls
        out: FloatArray = np.minimum(np.maximum(density / p.saturation, p.floor), 1.0)
        return out

    def coherency(self, start: FloatArray, end: FloatArray) -> FloatArray:
        """Region coherency of ``K`` segments: geometric mean intensity along each.

        Parameters
        ----------
        start, end : (K, 2) ndarray
            Segment end points (e.g. a track's last foot and a measurement).

        Returns
        -------
        (K,) ndarray
            ``exp(mean ln intensity(p))`` over the cells ``p`` of points sampled
            along each segment at about one cell spacing, both ends included
            (:meth:`pixel_intensity`).

        Notes
        -----
        SPEC.md §5.2, [C] eq. 16 (``Z_coherency``).  All segments are sampled at
        once: each gets ``n_k = ceil(length / cell) + 1`` samples, padded to the
        longest with a mask.
        """
        a = np.asarray(start, dtype=np.float64).reshape(-1, 2)
        b = np.asarray(end, dtype=np.float64).reshape(-1, 2)
        if a.shape != b.shape:
            raise InputError(f"coherency: start {a.shape} and end {b.shape} differ in shape")
        k = a.shape[0]
        if k == 0:
            return np.zeros(0)
        d = b - a
        length = np.hypot(d[:, 0], d[:, 1])
        gaps = np.ceil(length / self.params.cell).astype(np.int64)
        n = gaps + 1
        m = int(n.max())
        steps = np.arange(m)
        valid = steps < n[:, None]
        # steps past a segment's end are sampled too, and dropped by valid
        t = steps / np.maximum(gaps, 1)[:, None]
        # samples laid out (K, 2, m), viewed as (K, m, 2): the long axis innermost
        # (a (K, m, 2) broadcast loops over two elements at a time)
        samples = (a[:, :, None] + t[:, None, :] * d[:, :, None]).transpose(0, 2, 1)
        logi = np.zeros((k, m))
        logi[valid] = np.log(self.pixel_intensity(samples[valid]))
        out: FloatArray = np.exp(logi.sum(axis=1) / n)
        return out

    def pixel_intensity(self, xy: FloatArray) -> FloatArray:
        """Normalised intensity of the *cells* holding ``xy`` (their centres' density).

        Parameters
        ----------
        xy : (K, 2) ndarray
            World-frame points.

        Returns
        -------
        (K,) ndarray
            ``intensity_at`` of the centre of each point's cell, in
            ``[floor, 1]``.

        Notes
        -----
        The pixels of [C] eq. 16, evaluated exactly by :func:`key_pairs`, once
        per point: a cell hit twice sums the same pairs in the same order,
        bit for bit (finding the distinct cells first, or looking cells up
        among those :meth:`maxima` evaluated, cost more than the few repeats
        they spared).  A cell with no occupied cell within the kernel's
        support sums no pair and is ``floor``.  (A pre-test against the
        occupied blocks' neighbourhood cost more, rebuilt every frame, than
        the few empty cells it spared: the lines of [C] eq. 16 run between
        feet, over occupied floor.)
        """
        p = self.params
        q = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if q.shape[0] == 0 or self._keys.size == 0 or self._n_frames == 0:
            return np.full(q.shape[0], p.floor)
        # the cells' rows and columns offset as packed, never packed: the band
        # search would only split the keys again
        ij = cell_indices(q, p.cell)
        qi, cj, offset = self._pairs(ij[:, 0] + OFFSET, ij[:, 1] + OFFSET)
        raw = np.bincount(qi, weights=self._w_offset[offset] * self._fcounts[cj],
                          minlength=q.shape[0])
        return self._intensity(raw / self._n_frames)

    # ---------------------------------------------------------------- maxima
    def _recent_keys(self) -> IntArray:
        """(Q,) sorted keys of the cells hit in the latest ``recent`` frames (all when 0)."""
        k = self._recent
        if k <= 0 or k >= len(self._frames):
            return self._keys
        if k == 1:
            return self._frames[-1][0]
        parts = np.concatenate([keys for keys, _ in list(self._frames)[-k:]])
        parts.sort()
        return distinct_sorted(parts)

    def maxima(self) -> tuple[FloatArray, FloatArray]:
        """Every local maximum of the current density above ``min_density``.

        Returns
        -------
        xy : (M, 2) ndarray
            Positions: one mean-shift step from the maximal cell's centre.
        density : (M,) ndarray
            ``D`` at the maximal cell.

        Notes
        -----
        [C] §4.2 uses "a simple local search".  Here the search runs over the
        *candidate* cells — those holding points of the latest ``recent``
        frames (all cells of the window when ``recent`` = 0): a maximum is a
        candidate whose exact density is ≥ ``min_density`` and which no
        higher such candidate within ``peak_radius`` suppresses (ties: the
        lower cell key wins, so a plateau yields one maximum).

        Restricting the candidates to recently hit cells has two reasons.  The
        density peak of a foot that stands still lies among its current
        returns, so nothing is lost while the foot is seen; a foot that has
        lifted off leaves its old pile of points in the window for up to
        ``window`` seconds, and that stale maximum — behind the walker by a
        step — is dropped as soon as no recent return supports it.  And the
        cost is ``O(Q · k)`` for ``Q`` candidates with ``k`` occupied cells
        within the kernel's support each (found by binary searches on the
        sorted keys, as in :func:`key_pairs`): it follows the number of
        points, whatever the floor's area.  An occlusion shorter than
        ``recent`` keeps a stance foot's maximum alive.
        """
        xy, density, _ = self._search()
        return xy, density

    def _search(self) -> tuple[FloatArray, FloatArray, IntArray]:
        """:meth:`maxima`, and the key of each maximum's cell."""
        p = self.params
        none = np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64)
        if self._keys.size == 0 or self._n_frames == 0:
            return none
        threshold_raw = p.min_density * self._n_frames
        qkeys = self._recent_keys()
        if qkeys.size == 0:
            return none
        qi, cj, offset = self._pairs(qkeys >> SHIFT, qkeys & MASK)
        w = self._w_offset[offset] * self._fcounts[cj]
        raw: FloatArray = np.bincount(qi, weights=w, minlength=qkeys.size)  # type: ignore[assignment]
        above = raw >= threshold_raw
        if not above.any():
            return none
        above[self._suppressed(qkeys, qi, cj, offset, raw, above)] = False
        win = above.nonzero()[0]
        xy, density = self._mean_shift(qkeys.size, qi, cj, w, raw, win)
        return xy, density, qkeys[win]

    def _suppressed(self, qkeys: IntArray, qi: IntArray, cj: IntArray, offset: IntArray,
                    raw: FloatArray, above: BoolArray) -> IntArray:
        """The candidates that a higher one within ``peak_radius`` suppresses.

        A candidate loses to a higher one, on a tie to the lower key
        (candidates are in key order), so that exactly one cell of a plateau
        survives.
        """
        p = self.params
        r = self._r
        rp = p.peak_radius / p.cell
        if int(rp) <= r:
            # every pair within peak_radius is among the density's pairs: no second
            # search.  Each candidate is an occupied cell, whose pair with itself
            # (offset r) is its one pair in row dx = 0, ordered by query whichever
            # search found the pairs: so its cell in the window.  Window cells that
            # are no query get −inf and never win; a query below the threshold keeps
            # its raw value, and one that beats a candidate above the threshold is
            # above it too.
            pos = cj[(offset == r).nonzero()[0]]
            value = np.full(self._keys.size, -np.inf)
            value[pos] = raw
            other, own = value[cj], raw[qi]
            # offset < r: the other cell's key is the lower one, which wins a tie
            # (as boolean operators: np.where over booleans cost 3x these five)
            beaten = (other > own) | ((other == own) & (offset < r))
            beaten &= self._near_offset[offset]
            loser: IntArray = qi[beaten]
            return loser
        cand = np.flatnonzero(above)
        v = raw[cand]
        ai, aj, ad2 = key_pairs(qkeys[cand], qkeys[cand], int(rp))
        beaten = (ad2 <= rp * rp) & ((v[aj] > v[ai]) | ((v[aj] == v[ai]) & (aj < ai)))
        out: IntArray = cand[ai[beaten]]
        return out

    def _mean_shift(self, n_queries: int, qi: IntArray, cj: IntArray, w: FloatArray,
                    raw: FloatArray, win: IntArray) -> tuple[FloatArray, FloatArray]:
        """The maxima ``win``'s positions, one mean-shift step from their cells, and densities.

        The kernel-weighted mean of the cells around each maximum, summed over
        every candidate's pairs (the winners' sums are the same additions in
        the same order: bincount adds a bin's terms in array order), which
        costs less than cutting out the winners' pairs; the weights' sum is
        the density's raw sum.
        """
        wsum = raw[win]
        xy = np.empty((win.size, 2))
        # divided column by column: dividing (M, 2) by wsum[:, None] is a
        # broadcast loop of two elements per maximum
        np.divide(np.bincount(qi, weights=w * self._fx[cj], minlength=n_queries)[win], wsum,
                  out=xy[:, 0])
        np.divide(np.bincount(qi, weights=w * self._fy[cj], minlength=n_queries)[win], wsum,
                  out=xy[:, 1])
        xy += 0.5
        xy *= self.params.cell
        density: FloatArray = wsum / self._n_frames
        return xy, density

    # ------------------------------------------------------------------ step
    def step(self, points: Points, stamp_ns: int) -> Detections:
        """Add one frame's foreground points and return every current maximum.

        Parameters
        ----------
        points : Points
            The frame's world-frame foreground points (any number, also none).
        stamp_ns : int
            The frame's time; must increase from call to call.

        Returns
        -------
        Detections
            ``kind="foot"``; ``new`` marks the stance feet reported this frame
            — [C]'s measurements, see Notes; ``intensity`` is the normalised
            density in (0, 1].
            Empty until the frame period is known (the first four frames,
            unless ``frame_period`` is set).

        Raises
        ------
        InputError
            When ``stamp_ns`` does not increase.
        ConfigError
            When the window is shorter than the observed frame period.

        Notes
        -----
        [C] §4.2 (Fig. 9) reports a maximum that was not there in the previous
        frame.  That test depends on the frame rate: at 40 Hz a dense swing
        foot's maximum moves only ~6 cm a frame, continues from frame to
        frame and carries on into the landed foot, which is then never new;
        at 10 Hz the same swing jumps 24 cm a frame.  Here the test follows
        [C]'s reason instead — a stance foot is a maximum that *stays put*:

        * every maximum is matched to the nearest followed maximum
          ("anchor") within ``still_radius`` of the anchor's *first*
          position; an unmatched maximum starts a new anchor where it is (a
          moving maximum keeps starting new ones);
        * a maximum whose anchor has been seen for ``dwell`` seconds —
          ``t_now − t_first + T ≥ dwell`` with ``T`` the frame period (each
          frame stands for one period), less a quarter frame for stamp
          jitter — is reported new, once: its anchor is marked reported;
        * it is not reported when a reported anchor within ``new_radius`` was
          seen in the last ``memory`` seconds (the same foot, its maximum
          shifted by an occlusion) — the anchor is then marked reported too;
        * anchors not seen for ``memory`` seconds are forgotten.

        Persisting maxima (matched to a reported anchor, or still dwelling)
        have ``new`` = 0.  All bookkeeping is array operations over the few
        dozen maxima and anchors of a frame.
        """
        p = self.params
        now = int(stamp_ns)
        self._update(points, now)
        xy, density, keys = self._search()
        if self._recent <= 1:
            new = self._dwell.update(xy, now, self._period_ns)
        else:
            # a maximum found only among older frames' cells keeps its foot alive
            # but is no landing (a swing foot's trail stays put in the window and
            # would pass the dwell): only a cell hit in this frame is reported new
            hit = np.isin(keys, self._frames[-1][0], assume_unique=True)
            new = self._dwell.update(xy, now, self._period_ns, hit)
        intensity = self._intensity(density)
        # the arrays are fresh and of the right dtypes: no copies, no checks
        return Detections.adopt(now, xy, p.sigma, new, intensity, "foot")

