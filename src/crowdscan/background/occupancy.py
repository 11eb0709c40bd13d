"""[R] §3's adaptive polar occupancy grid (SPEC.md §2.2).

Per scanner a polar grid with one column per beam and range bins of
``bin_size``.  Each scan is a measurement grid: the cells at the return are
occupied, the cells between the scanner and the return are free, the cells
behind it are unknown (no update).  The binary Bayes filter of [R] eq. 1–2 is
run in log-odds form, ``L_t = L_{t−1} + log(p(c|z_t) / (1 − p(c|z_t)))``,
clamped to ``[0, L_max]``, and a return is static iff its cell has
``p > p_static``.

The increments are derived from **times**, so one configuration serves 10 Hz
and 30 Hz scanners:

- ``n_s = round(time_to_static / period)`` consecutive hits take a cell from
  ``p = 0.5`` to ``p > p_static``: the occupied increment is
  ``l_occ = logit(p_static) / (n_s − ½)`` (the half keeps the crossing on the
  ``n_s``-th hit against rounding);
- the clamp ``L_max = 2 logit(p_static)`` leaves a static cell room to survive
  a few stray free passes, and ``n_r = round(time_to_release / period)`` free
  passes take a cell from ``L_max`` down to ``p = 0.5``: ``l_free = L_max / n_r``
  (it stops being static after about half of that).

The lower clamp is ``p = 0.5`` rather than "surely free" so that *any* cell,
also one that was free for a long time, turns static after ``n_s`` hits.

A cell that has never been observed (never seen free, never hit) starts its
first hit from a higher prior, so that it turns static after
``time_to_static_unseen`` (default 1 s) of hits: walls that people hid since
the start are learnt as soon as they show, whereas the floor, which the
scanner has seen free, still needs the full ``time_to_static`` — so people
standing there stay dynamic.  (An addition to [R]; with
``time_to_static_unseen = time_to_static`` it is [R]'s grid.)

Log-odds are stored as ``int16`` multiples of ``δ = l_occ / 2`` (so every
increment is an exact integer and a grid pass touches half the memory of
``float32``): hit ``+2``, threshold ``2 n_s − 1``, clamp ``4 n_s − 2``.

Range noise (σ ≈ 1–2 cm) spreads the returns of one surface over neighbouring
bins.  A hit therefore raises the return bin and its ``tolerance_bins``
neighbours on either side, the free pass stops ``2 · tolerance_bins`` bins
before the return bin, and a return is judged by the largest log-odds within
``± tolerance_bins`` of its bin.  With 5 cm bins a surface is then stable even
when its returns straddle three bins.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from crowdscan.background.states import scanner_state
from crowdscan.errors import ConfigError, InputError, where
from crowdscan.params import check
from crowdscan.types import NS_PER_S, BoolArray, FloatArray, IntArray, Scan, Scanner

Int16Array = NDArray[np.int16]


@dataclass(frozen=True)
class OccupancyParams:
    """Parameters of the adaptive polar occupancy grid.

    Parameters
    ----------
    time_to_static : float
        Seconds of continuous hits that turn a cell static (default 10 s, [R]
        chooses small increments so standing people stay dynamic).
    time_to_static_unseen : float
        Seconds of continuous hits that turn static a cell that has never been
        observed before (never seen free, never hit; default 1 s).  Structure
        that people hid since the start (a wall behind a standing group) is
        then learnt as soon as it shows, while the floor people walk on, which
        the scanner has seen free, still takes ``time_to_static``.
    time_to_release : float
        Seconds of continuous free space that take a cell from the upper clamp
        back to ``p = 0.5`` (default 1 s); a static cell stops being static
        after roughly half of it.
    p_static : float
        A return is static iff its cell's probability exceeds this (default
        0.999, [R] §3).
    bin_size : float
        Range bin size in metres (default 0.05, a few times the range noise).
    tolerance_bins : int
        Neighbouring bins on either side that share a hit and are consulted
        when judging a return (default 1), see the module notes.
    max_range : float
        Grid extent in metres; 0 (default) = the scanner's ``range_max``.
        Returns beyond it are never foreground (nothing is known there) and
        clear their whole column.
    learn_time : float
        Seconds after a scanner's first scan before it is ``ready`` and
        :meth:`OccupancyBackground.foreground` reports anything (default 15 s).
        At least ``time_to_static``, and somewhat more: walls that people
        occlude part of the time need longer than ``time_to_static`` to
        collect their hits.
    inf_free_fraction : float
        A ``+inf`` (no return) frees its column only up to this fraction of
        the grid extent (default 0.9): near the range limit a missing return
        is no evidence of free space (dark or grazing surfaces there come and
        go), and clearing it would keep such walls dynamic for ever.
    rate_scans : int
        When a scanner's ``scan_time`` is 0, its period is the median stamp
        difference of its first ``rate_scans`` scans (default 5), which are
        then replayed into the grid.
    """

    time_to_static: float = 10.0
    time_to_static_unseen: float = 1.0
    time_to_release: float = 1.0
    p_static: float = 0.999
    bin_size: float = 0.05
    tolerance_bins: int = 1
    max_range: float = 0.0
    learn_time: float = 15.0
    inf_free_fraction: float = 0.9
    rate_scans: int = 5

    def __post_init__(self) -> None:
        check(self.time_to_static > 0.0, f"time_to_static = {self.time_to_static} must be > 0")
        check(0.0 < self.time_to_static_unseen <= self.time_to_static,
              f"time_to_static_unseen = {self.time_to_static_unseen} must be in "
              f"(0, time_to_static = {self.time_to_static}]")
        check(self.time_to_release > 0.0,
              f"time_to_release = {self.time_to_release} must be > 0")
        check(0.5 < self.p_static < 1.0, f"p_static = {self.p_static} must be in (0.5, 1)")
        check(self.bin_size > 0.0, f"bin_size = {self.bin_size} must be > 0")
        check(0 <= self.tolerance_bins <= 5,
              f"tolerance_bins = {self.tolerance_bins} must be in [0, 5]")
        check(self.max_range >= 0.0, f"max_range = {self.max_range} must be >= 0")
        check(self.learn_time >= self.time_to_static,
              f"learn_time = {self.learn_time} must be >= time_to_static = {self.time_to_static}")
        check(0.0 <= self.inf_free_fraction <= 1.0,
              f"inf_free_fraction = {self.inf_free_fraction} must be in [0, 1]")
        check(self.rate_scans >= 2, f"rate_scans = {self.rate_scans} must be >= 2")


@dataclass
class _Grid:
    """Everything one scanner's grid needs, fixed once its period is known."""

    scanner: Scanner
    period: float = 0.0
    first_ns: int | None = None
    pending: list[Scan] = field(default_factory=list)
    grid: Int16Array | None = None
    n_bins: int = 0
    n_static: int = 0
    inf_limit: int = 0
    unseen_start: int = 0
    # per beam, the padded column up to which the beam has ever been seen free: free
    # regions are prefixes, so their union is one number per beam
    seen_free: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    threshold: int = 0
    cap: int = 0
    free: int = 0
    width: int = 0
    offsets: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    row_start: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    # cells above the lower clamp (flat indices, their beam and padded column) and a flag
    # per cell: the free pass only needs to visit these
    active: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    active_beam: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    active_col: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    flag: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=np.bool_))
    n_active: int = 0
    is_ready: bool = False


class OccupancyBackground:
    """Adaptive polar occupancy grids of several scanners ([R] §3, SPEC.md §2.2).

    Parameters
    ----------
    scanners : sequence of Scanner
    params : OccupancyParams, optional

    Notes
    -----
    [R] eq. 1–2 in log-odds form; see the module docstring for how the
    increments follow from the configured times.  ``foreground`` updates the
    grid and then judges the scan (so a newly appeared object is static from
    its ``n_s``-th scan on).  ``ready`` is False for the first
    ``learn_time`` seconds of each scanner, during which ``foreground``
    reports nothing.
    """

    def __init__(self, scanners: Sequence[Scanner], params: OccupancyParams | None = None):
        self.params = params if params is not None else OccupancyParams()
        self._grids: dict[str, _Grid] = {}
        for scanner in scanners:
            if scanner.name in self._grids:
                raise InputError(f"{where(topic=scanner.name)}duplicate scanner name")
            g = _Grid(scanner)
            if scanner.scan_time > 0.0:
                self._setup(g, scanner.scan_time)
            self._grids[scanner.name] = g

    @property
    def scanners(self) -> tuple[Scanner, ...]:
        """The scanners of the grids, in the order given."""
        return tuple(g.scanner for g in self._grids.values())

    # -- set-up -----------------------------------------------------------
    def _setup(self, g: _Grid, period: float) -> None:
        p = self.params
        extent = p.max_range if p.max_range > 0.0 else g.scanner.range_max
        g.period = period
        g.n_bins = max(1, math.ceil(extent / p.bin_size))
        g.n_static = max(1, round(p.time_to_static / period))
        g.inf_limit = math.floor(p.inf_free_fraction * g.n_bins)
        n_release = max(1, round(p.time_to_release / period))
        g.threshold = 2 * g.n_static - 1
        n_unseen = max(1, min(g.n_static, round(p.time_to_static_unseen / period)))
        g.unseen_start = g.threshold - 2 * n_unseen + 1
        g.cap = 2 * g.threshold
        g.free = max(1, math.ceil(g.cap / n_release))
        if g.cap > np.iinfo(np.int16).max - 4:
            raise ConfigError(f"time_to_static = {p.time_to_static} s is {g.n_static} scans of "
                              f"{g.scanner.name}; at most 8000 scans are supported")
        # flat grid, each beam's row padded by tolerance_bins on both sides so the hit
        # kernel never needs clipping
        tol = p.tolerance_bins
        g.width = g.n_bins + 2 * tol
        g.grid = np.zeros(g.scanner.n_beams * g.width, dtype=np.int16)
        g.flag = np.zeros(g.grid.shape[0], dtype=np.bool_)
        g.offsets = np.arange(-tol, tol + 1, dtype=np.int64)
        g.row_start = np.arange(g.scanner.n_beams, dtype=np.int64) * g.width
        g.seen_free = np.zeros(g.scanner.n_beams, dtype=np.int64)

    def _grid(self, scan: Scan) -> _Grid:
        return scanner_state(self._grids, scan)

    def _estimate_period(self, g: _Grid, scan: Scan) -> bool:
        g.pending.append(scan)
        if len(g.pending) < self.params.rate_scans:
            return False
        stamps = np.array([s.stamp_ns for s in g.pending], dtype=np.int64)
        diffs = np.diff(stamps)
        diffs = diffs[diffs > 0]
        if diffs.size == 0:
            raise InputError(f"{where(topic=scan.scanner.name, index=scan.index)}cannot "
                             f"estimate the scan rate: the first {len(g.pending)} stamps are equal")
        self._setup(g, float(np.median(diffs)) / NS_PER_S)
        pending, g.pending = g.pending, []
        for s in pending[:-1]:
            self._update(g, s.ranges)
        return True

    # -- the filter -------------------------------------------------------
    def _bins(self, g: _Grid, ranges: NDArray[np.float64]) -> tuple[IntArray, BoolArray]:
        """Return bin of every beam (``n_bins`` for none) and where a hit lies in the grid."""
        b = np.floor(ranges * (1.0 / self.params.bin_size))    # NaN/inf stay, no warning
        hit = b < g.n_bins                                      # False for NaN and +inf
        return np.where(hit, b, g.n_bins).astype(np.int64), hit

    def _update(self, g: _Grid, ranges: NDArray[np.float64]) -> tuple[IntArray, BoolArray]:
        assert g.grid is not None
        tol = self.params.tolerance_bins
        b, hit = self._bins(g, ranges)
        # free cells: before the return (minus the noise gap); returns beyond the grid
        # clear the whole column, +inf clears it up to inf_free_fraction; NaN clears
        # nothing (nothing is known).  In padded column units a cell is free iff col < limit.
        limit = np.where(hit, b - tol, np.where(ranges == np.inf, g.inf_limit + tol,
                                                np.where(ranges >= 0.0, g.n_bins + tol, 0)))
        grid = g.grid
        n = g.n_active
        if n:
            # only cells above the lower clamp can change under a free pass; cells that
            # reached it stay listed (harmless: 0 stays 0) until they are half the list
            act, beam, colx = g.active[:n], g.active_beam[:n], g.active_col[:n]
            fr = colx < limit[beam]
            v = grid[act]
            v = np.where(fr, np.maximum(v - np.int16(g.free), np.int16(0)), v)
            grid[act] = v
            zero = v == 0
            if 2 * int(np.count_nonzero(zero)) > n:
                keep = ~zero
                g.flag[act[zero]] = False
                m = n - int(np.count_nonzero(zero))
                g.active[:m], g.active_beam[:m], g.active_col[:m] = (
                    act[keep], beam[keep], colx[keep])
                g.n_active = m
        np.maximum(g.seen_free, limit, out=g.seen_free)
        rows = np.flatnonzero(hit)
        if rows.size:
            # padded columns b .. b + 2 tol = bins b − tol .. b + tol: never out of bounds
            col = b[rows, None] + g.offsets[None, :] + tol
            cells = (rows[:, None] * g.width + col).ravel()
            v = grid[cells]
            # a cell never seen free keeps every hit it got, so value 0 there = never observed
            unseen = (v == 0) & (col >= g.seen_free[rows, None]).ravel()
            v = np.where(unseen, np.int16(g.unseen_start), v)
            grid[cells] = np.minimum(v + np.int16(2), np.int16(g.cap))
            new = ~g.flag[cells]
            if new.any():
                fresh = cells[new]
                g.flag[fresh] = True
                self._append(g, fresh)
        return b, hit

    @staticmethod
    def _append(g: _Grid, fresh: IntArray) -> None:
        """Append cells to the active list (amortised: the buffers double when full)."""
        n, k = g.n_active, fresh.shape[0]
        if n + k > g.active.shape[0]:
            size = max(2 * (n + k), 1024)
            for name in ("active", "active_beam", "active_col"):
                old = getattr(g, name)
                buf = np.zeros(size, dtype=np.int64)
                buf[:n] = old[:n]
                setattr(g, name, buf)
        g.active[n:n + k] = fresh
        g.active_beam[n:n + k] = fresh // g.width
        g.active_col[n:n + k] = fresh % g.width
        g.n_active = n + k

    def _judge(self, g: _Grid, b: IntArray, hit: BoolArray) -> BoolArray:
        """(n_beams,) static flag of each in-grid return (max over ± tolerance bins)."""
        assert g.grid is not None
        tol = self.params.tolerance_bins
        base = g.row_start + np.minimum(b, g.n_bins - 1) + tol
        grid = g.grid
        # a loop over the 2·tol + 1 kernel offsets (not over beams): 1-D gathers beat a
        # (beams × kernel) gather and a max over its short axis
        value = grid[base - tol]
        for k in range(1 - tol, tol + 1):
            np.maximum(value, grid[base + k], out=value)
        out: BoolArray = hit & (value > g.threshold)
        return out

    def _ready(self, g: _Grid, scan: Scan) -> bool:
        if g.first_ns is None:
            g.first_ns = scan.stamp_ns
        if not g.is_ready:
            elapsed = (scan.stamp_ns - g.first_ns) / NS_PER_S
            g.is_ready = elapsed >= self.params.learn_time - 1e-9
        return g.is_ready

    def foreground(self, scan: Scan) -> BoolArray:
        """(n_beams,) True for in-grid returns whose cell is not static; updates the grid.

        All False while the scanner is learning (its first ``learn_time``
        seconds) or while its scan rate is being estimated.
        """
        g = self._grid(scan)
        ready = self._ready(g, scan)
        if g.grid is None and not self._estimate_period(g, scan):
            return np.zeros(scan.ranges.shape[0], dtype=np.bool_)
        b, hit = self._update(g, scan.ranges)
        if not ready:
            return np.zeros(scan.ranges.shape[0], dtype=np.bool_)
        out: BoolArray = hit & ~self._judge(g, b, hit)
        return out

    def static(self, scan: Scan) -> BoolArray:
        """(n_beams,) True for returns on static cells; does not update the grid."""
        g = self._grid(scan)
        if g.grid is None:
            return np.zeros(scan.ranges.shape[0], dtype=np.bool_)
        b, hit = self._bins(g, scan.ranges)
        return self._judge(g, b, hit)

    def prime(self, scanner: str, background: FloatArray, period: float) -> None:
        """Start ``scanner``'s grid from a known background (the first pass over a file).

        Parameters
        ----------
        scanner : str
        background : (n_beams,) ndarray
            Per beam the static range (``+inf``: none), e.g.
            :meth:`ReferenceBackground.learn_whole`'s.
        period : float
            The scanner's period, seconds (used when its ``scan_time`` is 0).

        Notes
        -----
        The cells at each background range are set to the upper clamp
        (static, as after a long time of hits) and the column before them is
        marked seen free, so that a person standing there from the first scan
        still needs ``time_to_static`` to turn static; the grid is ready at
        once.  Then it adapts as always.
        """
        g = self._grids.get(scanner)
        if g is None or background.shape != (g.scanner.n_beams,):
            raise InputError(f"{where(topic=scanner)}cannot prime the occupancy grid: "
                             f"unknown scanner or wrong beam count")
        if g.grid is None:
            self._setup(g, g.scanner.scan_time if g.scanner.scan_time > 0 else period)
            g.pending = []
        assert g.grid is not None
        tol = self.params.tolerance_bins
        b, hit = self._bins(g, background)
        rows = np.flatnonzero(hit)
        cells = (rows[:, None] * g.width + b[rows, None] + g.offsets[None, :] + tol).ravel()
        g.grid[cells] = np.int16(g.cap)
        fresh = cells[~g.flag[cells]]
        g.flag[fresh] = True
        self._append(g, fresh)
        seen = np.where(hit, b - tol, np.where(background == np.inf, g.inf_limit + tol, 0))
        np.maximum(g.seen_free, seen, out=g.seen_free)
        g.is_ready = True

    def ready(self, scanner: str) -> bool:
        """True once ``scanner`` has seen ``learn_time`` seconds of scans."""
        g = self._grids.get(scanner)
        return g is not None and g.grid is not None and g.is_ready

    def probability(self, scanner: str) -> NDArray[np.float64]:
        """(n_beams, n_bins) occupancy probability of every cell of ``scanner``'s grid."""
        g = self._grids.get(scanner)
        if g is None or g.grid is None:
            raise InputError(f"{where(topic=scanner)}no occupancy grid yet")
        tol = self.params.tolerance_bins
        cells = g.grid.reshape(g.scanner.n_beams, g.width)[:, tol:tol + g.n_bins]
        logodds = cells.astype(np.float64) * (math.log(self.params.p_static
                                                         / (1 - self.params.p_static))
                                               / (g.threshold))
        out: NDArray[np.float64] = 1.0 / (1.0 + np.exp(-logodds))
        return out
