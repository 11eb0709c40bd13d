"""People-count error against ground truth, as [R] Table 1 (SPEC §3.8).

For every row of ``counts.csv`` (one per scan of each scanner, plus ``fused``
rows per frame) the error is ``Δn = n̂ − n_true``; per scanner and for
``fused`` we report mean ``|Δn|``, the variance of ``Δn``, the mean ``Δn``
(bias) and the share of rows with ``|Δn| < 0.5``.

What is the truth
-----------------
A count row is matched to the ground-truth frame nearest in time (``gt.csv``
rows carry the frame's time).  For a scanner's row the true number is the
number of people with at least ``min_hits`` returns *from that scanner* in that
frame (the ``hits_<k>`` column of the scanner's topic); for a ``fused`` row,
the people with at least ``min_hits`` returns summed over all scanners (the
``hits`` column).  Default ``min_hits = 5``: five returns at 0.25° span 10 cm
at 4.5 m — less than that is a sliver no segmentation can call a person.

``min_hits`` is a count of beams *at the reference resolution* (0.25°): what
makes a sliver is the angle it spans, not the number of beams.  When the
scanners' resolutions are known (``resolutions``; ``evaluate-count
--recording``; always in ``benchmarks/count_comparison.py``), one return of a
scanner of resolution ``φ`` weighs ``w = φ / φ_ref`` reference beams and a
person is present with ``hits · w ≥ min_hits``: returns spanning at least
``min_hits · φ_ref`` = 1.25° (5 returns at 0.25°, 4 at 0.33°, 3 at 0.5°, 2 at
1°).  For ``fused`` the weighted hits of all scanners are summed.  At 0.25°
this is exactly ``min_hits`` returns.  With a fixed 5 returns a person at 14 m
seen at 0.5° (4 returns for a 48 cm torso; 2 returns there already span
24 cm) is "absent" while every segmentation counts them: what looked like
an over-count at coarse resolutions was that truth, not the segmentation.
The rule is an angle, the size model a width, so near the limit the truth
still depends on the range: at 1° a single return
is a 24 cm footprint at 14 m (counted, truth absent) but 9 cm at 5 m (not
counted); see docs/results.md.

``gt.csv`` has no row for a frame without people, so a row whose nearest
ground-truth frame is more than ``max_gap`` seconds away has the truth 0; rows
before ``start`` seconds (after the first ground-truth frame) are skipped, for
a background model that is still learning.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from crowdscan.errors import InputError
from crowdscan.io.groundtruth import GroundTruthTable
from crowdscan.io.results import CountTable
from crowdscan.params import check
from crowdscan.types import NS_PER_S, BoolArray, FloatArray, IntArray

FUSED = "fused"


@dataclass(frozen=True)
class CountEvalParams:
    """How counts are judged (see the module docstring).

    Parameters
    ----------
    min_hits : int
        A person counts as present for a scanner with at least this many of its
        returns (default 5), for ``fused`` with this many over all scanners.
    start : float
        Skip rows earlier than this many seconds after the first ground-truth
        frame (default 0).
    max_gap : float
        Largest time (seconds) between a row and its ground-truth frame; beyond
        it the truth is 0 people (default 0.25 s).
    reference_resolution : float
        Angular resolution (radians) at which ``min_hits`` is a count of returns
        (default 0.25°); used only when the scanners' resolutions are given.
    """

    min_hits: int = 5
    start: float = 0.0
    max_gap: float = 0.25
    reference_resolution: float = math.radians(0.25)

    def __post_init__(self) -> None:
        check(isinstance(self.min_hits, int) and self.min_hits >= 1,
              f"min_hits = {self.min_hits!r} must be an integer >= 1")
        check(math.isfinite(self.start) and self.start >= 0.0,
              f"start = {self.start} must be >= 0")
        check(math.isfinite(self.max_gap) and self.max_gap > 0.0,
              f"max_gap = {self.max_gap} must be > 0")
        check(math.isfinite(self.reference_resolution) and self.reference_resolution > 0.0,
              f"reference_resolution = {self.reference_resolution} must be > 0")


def beam_weights(resolutions: Sequence[float], reference: float) -> FloatArray:
    """Weight of one return of each scanner in reference beams, ``φ_k / φ_ref``.

    Parameters
    ----------
    resolutions : (K,) sequence of float
        Angular resolution of each scanner (radians, ``> 0``).
    reference : float
        Reference resolution (radians).

    Returns
    -------
    (K,) ndarray
        A person is present for scanner ``k`` when ``hits_k · w_k ≥ min_hits``
        (for ``fused``: ``Σ_k hits_k w_k ≥ min_hits``); see the module docstring.
    """
    w: FloatArray = np.abs(np.asarray(resolutions, dtype=np.float64)) / reference
    return w


@dataclass(frozen=True)
class CountStats:
    """Summary of the errors ``Δn`` of one scanner (or ``fused``)."""

    rows: int
    mean_abs: float
    var: float
    bias: float
    share_ok: float

    def as_dict(self) -> dict[str, float | int]:
        """Plain dict for JSON."""
        return {"rows": self.rows, "mean_abs": self.mean_abs, "var": self.var,
                "bias": self.bias, "share_ok": self.share_ok}


def count_stats(errors: Sequence[float] | FloatArray) -> CountStats:
    """Mean ``|Δn|``, variance and mean of ``Δn``, share of ``|Δn| < 0.5``.

    Parameters
    ----------
    errors : (n,) array_like
        ``Δn = n̂ − n_true`` per row.

    Notes
    -----
    [R] Table 1 reports mean ``|Δn|`` and ``var(Δn)`` (population variance).
    """
    e = np.asarray(errors, dtype=np.float64).reshape(-1)
    if e.size == 0:
        return CountStats(0, math.nan, math.nan, math.nan, math.nan)
    return CountStats(int(e.size), float(np.abs(e).mean()), float(e.var()), float(e.mean()),
                      float((np.abs(e) < 0.5).mean()))


@dataclass(frozen=True)
class CountReport:
    """Errors and summaries per scanner name (topic or ``fused``)."""

    stats: dict[str, CountStats]
    errors: dict[str, FloatArray] = field(repr=False)
    params: dict[str, Any]
    source: str = ""

    def as_dict(self) -> dict[str, Any]:
        """Plain dict for JSON (without the per-row errors)."""
        return {"source": self.source, "params": self.params,
                "scanners": {k: v.as_dict() for k, v in self.stats.items()}}


def present(gt: GroundTruthTable, column: int | None, min_hits: int,
            weights: FloatArray | None = None) -> BoolArray:
    """Is each ground-truth row's person present for scanner ``column`` (None: fused)?

    Parameters
    ----------
    gt : GroundTruthTable
    column : int or None
    min_hits : int
        In reference beams when ``weights`` are given (module docstring).
    weights : (K,) ndarray, optional
        :func:`beam_weights` of the ``hits_per_scanner`` columns.

    Returns
    -------
    (rows,) ndarray of bool
    """
    hits_k = gt.hits_per_scanner
    if weights is None or hits_k.shape[1] != np.asarray(weights).shape[0]:
        hits = gt.hits if column is None else hits_k[:, column]
        out: BoolArray = np.asarray(hits >= min_hits)
        return out
    w = np.asarray(weights, dtype=np.float64)
    extent = hits_k @ w if column is None else hits_k[:, column] * w[column]
    # relative slack: LaserScan stores angle_increment as float32 (0.25° is off by 1e-8)
    out = np.asarray(extent >= min_hits * (1.0 - 1e-6))
    return out


def true_counts(gt: GroundTruthTable, stamps_ns: IntArray, column: int | None,
                min_hits: int, max_gap: float, weights: FloatArray | None = None) -> IntArray:
    """True number of people at each stamp (nearest ground-truth frame).

    Parameters
    ----------
    gt : GroundTruthTable
    stamps_ns : (n,) ndarray of int64
    column : int or None
        Scanner column of ``hits_per_scanner``; None for all scanners (``hits``).
    min_hits : int
    max_gap : float
        Seconds; a stamp farther from every ground-truth frame has truth 0.
    weights : (K,) ndarray, optional
        :func:`beam_weights` of the scanners (``hits_per_scanner`` columns):
        hits count in reference beams; default one for one.

    Returns
    -------
    (n,) ndarray of int64
    """
    times = np.asarray(stamps_ns, dtype=np.int64) / NS_PER_S
    ft = gt.frame_times
    if ft.size == 0:
        return np.zeros(times.shape[0], dtype=np.int64)
    seen = present(gt, column, min_hits, weights).astype(np.int64)
    frame_start = np.searchsorted(gt.time, ft)
    per_frame = np.add.reduceat(seen, frame_start) if seen.size else np.zeros(0, np.int64)
    j = np.clip(np.searchsorted(ft, times), 1, ft.size - 1) if ft.size > 1 else \
        np.zeros(times.shape[0], dtype=np.int64)
    if ft.size > 1:
        j = np.where(np.abs(ft[j - 1] - times) <= np.abs(ft[j] - times), j - 1, j)
    near = np.abs(ft[j] - times) <= max_gap
    out: IntArray = np.where(near, per_frame[j], 0).astype(np.int64)
    return out


def evaluate_counts(counts: CountTable, gt: GroundTruthTable,
                    params: CountEvalParams | None = None, source: str = "",
                    resolutions: Mapping[str, float] | None = None) -> CountReport:
    """Judge every row of a count table against the ground truth.

    Parameters
    ----------
    counts : CountTable
        ``counts.csv`` rows (scanner topics and ``fused``).
    gt : GroundTruthTable
    params : CountEvalParams, optional
    source : str
        Name of the counts file, for messages.
    resolutions : mapping of str to float, optional
        Angular resolution (radians) of each scanner topic of the ground truth;
        then ``min_hits`` is counted in reference beams (module docstring).
        Without it every return counts as one.

    Returns
    -------
    CountReport
        One entry per scanner name in order of first appearance (``fused`` last).

    Raises
    ------
    InputError
        A scanner topic without a ``hits_<k>`` column in the ground truth, or
        counts that do not overlap the ground truth's time span.
    """
    p = params or CountEvalParams()
    prefix = f"{source}: " if source else ""
    if len(counts) == 0:
        raise InputError(f"{prefix}no count rows")
    ft = gt.frame_times
    if ft.size:
        t = counts.time
        if t.max() < ft[0] - p.max_gap or t.min() > ft[-1] + p.max_gap:
            raise InputError(
                f"{prefix}counts span {t.min():.3f}–{t.max():.3f} s, ground truth "
                f"{ft[0]:.3f}–{ft[-1]:.3f} s: not the same recording")
        t0 = float(ft[0])
    else:
        t0 = float(counts.time.min())
    names = list(dict.fromkeys(counts.scanner))
    names = [n for n in names if n != FUSED] + ([FUSED] if FUSED in names else [])
    column_of = {name: k for k, name in enumerate(gt.scanner_names)}
    scanner_arr = np.array(counts.scanner, dtype=object)
    keep_time = counts.time >= t0 + p.start
    weights = None
    if resolutions is not None and gt.scanner_names:
        missing = [n for n in gt.scanner_names if n not in resolutions]
        if missing:
            raise InputError(f"{prefix}no angular resolution for scanner(s) "
                             f"{', '.join(missing)}")
        weights = beam_weights([resolutions[n] for n in gt.scanner_names],
                               p.reference_resolution)
    stats: dict[str, CountStats] = {}
    errors: dict[str, FloatArray] = {}
    for name in names:
        if name != FUSED and name not in column_of:
            known = ", ".join(gt.scanner_names) or "none"
            raise InputError(f"{prefix}scanner {name}: no hits column in the ground truth "
                             f"(scanners there: {known})")
        rows = np.flatnonzero((scanner_arr == name) & keep_time)
        truth = true_counts(gt, counts.stamp_ns[rows], None if name == FUSED else column_of[name],
                            p.min_hits, p.max_gap, weights)
        e = counts.count[rows] - truth
        errors[name] = e
        stats[name] = count_stats(e)
    par: dict[str, Any] = {"min_hits": p.min_hits, "start": p.start, "max_gap": p.max_gap}
    if weights is not None:
        par["reference_resolution_deg"] = math.degrees(p.reference_resolution)
        par["min_hits_per_scanner"] = {
            n: max(1, math.ceil(p.min_hits * (1.0 - 1e-6) / w))
            for n, w in zip(gt.scanner_names, weights.tolist(), strict=True)}
    return CountReport(stats, errors, par, source)


def format_count_report(report: CountReport) -> str:
    """The report as a text table (the CLI prints it)."""
    head = f"{'scanner':<16} {'rows':>7} {'mean|Δn|':>9} {'var(Δn)':>9} {'mean Δn':>9} " \
           f"{'|Δn|<0.5':>9}"
    lines = [f"min_hits {report.params['min_hits']}, start {report.params['start']} s", head]
    for name, s in report.stats.items():
        lines.append(f"{name:<16} {s.rows:>7d} {s.mean_abs:>9.3f} {s.var:>9.3f} {s.bias:>+9.3f} "
                     f"{100 * s.share_ok:>8.1f}%")
    return "\n".join(lines)
