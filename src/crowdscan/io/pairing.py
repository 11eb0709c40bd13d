"""Do a results file and a ground truth (or a recording) come from one recording?

Results carry their recording's frame stamps exactly (``tracks.csv``,
``detections.csv`` and the ``fused`` rows of ``counts.csv`` are stamped with
the frame's time; so is every ``gt.csv`` row ``crowdscan simulate`` writes),
so two files of one recording

1. **overlap in time**: the common part of their time spans is at least
   :data:`MIN_OVERLAP` (50 %) of the shorter span (results usually skip the
   background's learning window, so they may cover less than the truth);
2. **share frame times**: of the result times inside the other file's span,
   at least :data:`MIN_SHARED` (90 %) equal one of its frame times, within
   :data:`TIME_TOL_S` (1 µs: ``gt.csv`` times are read as float seconds).

Either failing is an :class:`~crowdscan.errors.InputError` naming both files:
``evaluate``, ``evaluate-count``, ``evaluate-detection``, ``plot`` and
``export`` refuse to compare a recording's results with another's truth.
Two recordings on one clock at one rate and phase (two seeds of one
simulated preset) cannot be told apart by their times.
"""

from __future__ import annotations

import os

import numpy as np

from crowdscan.errors import InputError
from crowdscan.types import FloatArray

MIN_OVERLAP = 0.5
MIN_SHARED = 0.9
TIME_TOL_S = 1e-6

PathLike = str | os.PathLike[str]


def _times(values: object) -> FloatArray:
    t = np.unique(np.asarray(values, dtype=np.float64).reshape(-1))
    out: FloatArray = t[np.isfinite(t)]
    return out


def _span(t: FloatArray) -> str:
    return f"{t[0]:.3f}–{t[-1]:.3f} s"


def check_overlap(results_s: object, other_s: object, results_file: PathLike,
                  other: PathLike, what: str = "the ground truth") -> None:
    """Time spans overlapping by at least :data:`MIN_OVERLAP` of the shorter one.

    A span of a single time (or shorter than one frame of the other) must
    lie within the other's span, give or take one of its frame periods.
    """
    r, g = _times(results_s), _times(other_s)
    if r.size == 0 or g.size == 0:
        return
    periods = [float(np.median(np.diff(t))) for t in (r, g) if t.size > 1]
    slack = max(periods, default=0.0) + TIME_TOL_S
    overlap = min(r[-1], g[-1]) - max(r[0], g[0])
    shorter = min(r[-1] - r[0], g[-1] - g[0])
    if overlap >= -slack and (shorter <= slack or overlap >= MIN_OVERLAP * shorter):
        return
    share = max(overlap, 0.0) / shorter if shorter > 0 else 0.0
    raise InputError(f"{results_file}: does not match {other}: its times span {_span(r)}, "
                     f"{what}'s {_span(g)} (overlap {100 * share:.0f} % of the shorter, "
                     f"need {100 * MIN_OVERLAP:.0f} %): not the same recording")


def check_frame_times(results_s: object, frames_s: object, results_file: PathLike,
                      other: PathLike, what: str = "the ground truth") -> None:
    """At least :data:`MIN_SHARED` of the result times inside ``frames_s``'s span are in it."""
    r, f = _times(results_s), _times(frames_s)
    if r.size == 0 or f.size == 0:
        return
    inside = r[(r >= f[0] - TIME_TOL_S) & (r <= f[-1] + TIME_TOL_S)]
    if inside.size == 0:
        return
    pos = np.clip(np.searchsorted(f, inside), 1, max(f.size - 1, 1))
    near = np.minimum(np.abs(inside - f[pos - 1]), np.abs(inside - f[np.minimum(pos, f.size - 1)]))
    share = float(np.mean(near <= TIME_TOL_S))
    if share < MIN_SHARED:
        raise InputError(f"{results_file}: does not match {other}: only {100 * share:.0f} % of "
                         f"its times in {what}'s span are {what}'s frame times (need "
                         f"{100 * MIN_SHARED:.0f} %): not the same recording")


def check_same_recording(results_s: object, truth_s: object, results_file: PathLike,
                         other: PathLike, what: str = "the ground truth") -> None:
    """Both rules of the module docstring (span overlap, then shared frame times)."""
    check_overlap(results_s, truth_s, results_file, other, what)
    check_frame_times(results_s, truth_s, results_file, other, what)
