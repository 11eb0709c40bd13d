"""[C] §5's detection measures of a ``detections.csv`` against the ground truth.

How a detection is judged (SPEC.md §4.5)
----------------------------------------
A person counts as *detected* in a frame when a detection of that frame (new
or persisting) lies within ``radius`` of one of their feet (of their centre
when the ground truth has no feet).  Frames are sampled every ``every``
frames from ``start`` seconds on (the background model and the window need
time to warm up; by default from 1 s after the first detection).  Two
situations, as [C] Table 1:

- **I** — the whole coverage: people with at least one return (``hits ≥ 1``);
- **II** — the central area: people with returns from at least two scanners,
  whose centre lies in the *central area*: the convex hull of the scanner
  positions shrunk inwards by ``margin`` metres (on the ``hall`` preset, 4
  scanners at the middles of the edges of a 30 × 30 m floor and ``margin``
  = 2 m, a 324 m² square turned by 45° — [C] quotes ≈ 20 × 18 m).  Without
  scanner positions, or with fewer than three scanners, the central area is
  the whole floor.

A stricter count follows [C] §4.1's verdict on clustering ("only one person
is correctly detected, i.e. both legs extracted correctly with no noise"):
detections and feet are matched one-to-one (minimum total distance within
``radius``), and a person is *cleanly detected* when one of their feet is
matched and no unmatched detection lies within ``radius`` of their feet — a
leg split into two detections, or a stale maximum beside the person, spoils
it.  Its ratio is reported beside the plain one (``clean_*``).

The *detection ratio* of a sampled frame is detected / true count; its
highest, lowest and mean over the sampled frames are reported, with the pooled
ratio Σ detected / Σ true.  Over the whole recording: of the people who first
appear (first frame with ``hits ≥ 1``) after ``start`` and at least
``late_frames[-1]`` frames before the end, how many are detected within 5 and
within 10 frames of first appearing.  *Noisy measurements* are detections
within ``radius`` of no foot of anybody present (visible or not): counted on
the sampled frames, and for the new ones over every frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import ConvexHull, QhullError

from crowdscan.errors import InputError
from crowdscan.io.detections import DetectionTable
from crowdscan.io.groundtruth import GroundTruthTable
from crowdscan.params import check
from crowdscan.types import BoolArray, FloatArray, IntArray


@dataclass(frozen=True)
class DetectionEvalParams:
    """How detections are judged (see the module docstring).

    Parameters
    ----------
    radius : float
        A detection within this distance (metres) of a foot detects its
        person (default 0.15: about a foot's length).
    every : int
        Sample every this many frames (default 50, as [C]).
    start : float or None
        Skip the first ``start`` seconds of the ground truth (background
        learning and window warm-up).  ``None`` (default): from 1 s after the
        first detection.
    margin : float
        Inward shrink of the scanners' convex hull for situation II, metres
        (default 2).
    late_frames : tuple of int
        "Detected within k frames of first appearing" for these k (5, 10).
    """

    radius: float = 0.15
    every: int = 50
    start: float | None = None
    margin: float = 2.0
    late_frames: tuple[int, ...] = (5, 10)

    def __post_init__(self) -> None:
        check(math.isfinite(self.radius) and self.radius > 0,
              f"radius = {self.radius} must be > 0")
        check(self.every >= 1, f"every = {self.every} must be >= 1")
        check(self.start is None or (math.isfinite(self.start) and self.start >= 0),
              f"start = {self.start} must be >= 0")
        check(math.isfinite(self.margin), f"margin = {self.margin} must be finite")
        check(len(self.late_frames) >= 1 and all(k >= 0 for k in self.late_frames),
              f"late_frames = {self.late_frames} must be non-negative")


def central_mask(xy: FloatArray, scanners_xy: FloatArray | None, margin: float) -> BoolArray:
    """True for points inside the scanners' convex hull shrunk by ``margin``.

    Parameters
    ----------
    xy : (N, 2) ndarray
    scanners_xy : (S, 2) ndarray or None
        Scanner positions; ``None`` or fewer than 3 → everything is central.
    margin : float

    Returns
    -------
    (N,) ndarray of bool
    """
    if scanners_xy is None or len(scanners_xy) < 3:
        return np.ones(xy.shape[0], bool)
    try:
        hull = ConvexHull(scanners_xy)
    except QhullError:  # collinear scanners: no area to speak of
        return np.ones(xy.shape[0], bool)
    # hull.equations: n·x + d ≤ 0 inside, with unit normals n
    eq = hull.equations
    dist = xy @ eq[:, :2].T + eq[:, 2]
    out: BoolArray = np.all(dist <= -margin, axis=1)
    return out


@dataclass
class DetectionReport:
    """What :func:`evaluate_detection` measured (``as_dict`` for JSON)."""

    sampled_frames: int = 0
    situation: dict[str, dict[str, Any]] = field(default_factory=dict)
    first_appearance: dict[str, Any] = field(default_factory=dict)
    noisy: dict[str, Any] = field(default_factory=dict)
    per_frame: list[dict[str, Any]] = field(default_factory=list)
    params: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return {"sampled_frames": self.sampled_frames, "situation": self.situation,
                "first_appearance": self.first_appearance, "noisy": self.noisy,
                "params": self.params, "per_frame": self.per_frame}


def _frame_detections(det_time: FloatArray, frame_times: FloatArray,
                      path: str) -> tuple[IntArray, IntArray]:
    """For every ground-truth frame, the detections of the nearest detection frame.

    Ground truth and detections may tick on different schedules (another
    simulator's ground truth at 10 Hz against 40 Hz frames, or frames a scan
    apart for unsynchronised scanners), so each ground-truth frame takes the
    detections stamped at the detection time nearest to it, within half the
    longer of the two median periods; a frame with none that near has no
    detections.  Detection frames with no detection are absent from
    ``detections.csv``, which is why the period is measured on both sides.

    Returns
    -------
    order, starts : (D,) and (F + 1,) ndarray of int64
        Frame ``k``'s detections are ``order[starts[k]:starts[k + 1]]``.

    Raises
    ------
    InputError
        Detections exist but none lies near any ground-truth frame (e.g. the
        two files use different clocks).
    """
    n = frame_times.size
    if det_time.size == 0:
        return np.zeros(0, np.int64), np.zeros(n + 1, np.int64)
    utimes, inverse = np.unique(det_time, return_inverse=True)

    def period(t: FloatArray) -> float:
        return float(np.median(np.diff(t))) if t.size > 1 else 0.0

    tol = 0.5 * max(period(frame_times), period(utimes), 1e-3)
    pos = np.clip(np.searchsorted(utimes, frame_times), 1, max(utimes.size - 1, 1))
    left = utimes[pos - 1]
    right = utimes[np.minimum(pos, utimes.size - 1)]
    pick = np.where(np.abs(frame_times - left) <= np.abs(frame_times - right), pos - 1,
                    np.minimum(pos, utimes.size - 1))
    pick = np.where(np.abs(utimes[pick] - frame_times) <= tol + 1e-9, pick, -1)
    if not (pick >= 0).any():
        raise InputError(
            f"{path}: detection times {utimes[0]:.9f}–{utimes[-1]:.9f} s match no ground-truth "
            f"frame ({frame_times[0]:.9f}–{frame_times[-1]:.9f} s): different clocks?")
    # detections of unique time j, grouped; frame k takes group pick[k]
    by_time = np.argsort(inverse, kind="stable")
    bounds = np.searchsorted(inverse[by_time], np.arange(utimes.size + 1))
    sizes = np.where(pick >= 0, bounds[np.maximum(pick, 0) + 1] - bounds[np.maximum(pick, 0)], 0)
    starts = np.zeros(n + 1, np.int64)
    starts[1:] = np.cumsum(sizes)
    order = np.concatenate([by_time[bounds[j]:bounds[j + 1]] for j in pick.tolist() if j >= 0]
                           or [np.zeros(0, np.int64)]).astype(np.int64)
    return order, starts


def _targets(gt: GroundTruthTable, rows: slice) -> tuple[FloatArray, IntArray]:
    """The points detections are matched to (feet, else centres) and their person rows."""
    n = rows.stop - rows.start
    if gt.left is not None and gt.right is not None:
        pts = np.vstack((gt.left[rows], gt.right[rows]))
        owner = np.concatenate((np.arange(n), np.arange(n)))
    else:
        pts = gt.xy(rows)
        owner = np.arange(n)
    return pts, owner.astype(np.int64)


def _distances(det_xy: FloatArray, gt: GroundTruthTable, rows: slice
               ) -> tuple[FloatArray, IntArray]:
    """(D, T) distances of the detections to the frame's targets, and each target's person."""
    pts, owner = _targets(gt, rows)
    d: FloatArray = np.hypot(*(det_xy[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    return d, owner


def _match(det_xy: FloatArray, gt: GroundTruthTable, rows: slice, radius: float
           ) -> tuple[BoolArray, BoolArray]:
    """(persons detected, detections matching somebody) for one frame."""
    n = rows.stop - rows.start
    detected = np.zeros(n, bool)
    matched = np.zeros(det_xy.shape[0], bool)
    if n == 0 or det_xy.shape[0] == 0:
        return detected, matched
    d, owner = _distances(det_xy, gt, rows)
    close = d <= radius
    detected[owner[close.any(axis=0)]] = True
    matched = np.asarray(close.any(axis=1))
    return detected, matched


def _match_one_to_one(det_xy: FloatArray, gt: GroundTruthTable, rows: slice, radius: float
                      ) -> tuple[BoolArray, BoolArray]:
    """(persons cleanly detected, detections matched one-to-one) for one frame."""
    n = rows.stop - rows.start
    clean = np.zeros(n, bool)
    matched = np.zeros(det_xy.shape[0], bool)
    if n == 0 or det_xy.shape[0] == 0:
        return clean, matched
    d, owner = _distances(det_xy, gt, rows)
    cost = np.where(d <= radius, d, 1e6)
    i, j = linear_sum_assignment(cost)
    ok = cost[i, j] <= radius
    matched[i[ok]] = True
    clean[owner[j[ok]]] = True
    spoiled = np.zeros(n, bool)
    spoiled[owner[np.nonzero((d <= radius) & ~matched[:, None])[1]]] = True
    out: BoolArray = clean & ~spoiled
    return out, matched


def _ratio_stats(det: IntArray, true: IntArray, clean: IntArray | None = None
                 ) -> dict[str, Any]:
    ok = true > 0
    ratio = det[ok] / true[ok]
    extra: dict[str, Any] = {}
    if clean is not None:
        cr = clean[ok] / true[ok]
        extra = {"clean_detected": int(clean.sum()),
                 "clean_ratio_mean": float(cr.mean()) if cr.size else None,
                 "clean_ratio_min": float(cr.min()) if cr.size else None,
                 "clean_ratio_max": float(cr.max()) if cr.size else None}
    return extra | {
        "true": int(true.sum()), "detected": int(det.sum()),
        "ratio_mean": float(ratio.mean()) if ratio.size else None,
        "ratio_min": float(ratio.min()) if ratio.size else None,
        "ratio_max": float(ratio.max()) if ratio.size else None,
        "ratio_pooled": float(det.sum() / true.sum()) if true.sum() else None,
        "frames": int(ok.sum()),
    }


def evaluate_detection(dets: DetectionTable, gt: GroundTruthTable,
                       params: DetectionEvalParams | None = None, *,
                       scanners_xy: FloatArray | None = None,
                       source: str = "detections") -> DetectionReport:
    """[C] §5's detection measures of ``dets`` against ``gt``.

    Parameters
    ----------
    dets : DetectionTable
    gt : GroundTruthTable
        With foot columns for legs mode (centres are used otherwise).
    params : DetectionEvalParams, optional
    scanners_xy : (S, 2) ndarray, optional
        Scanner positions, for the central area of situation II.
    source : str
        Name of the detections for error messages.

    Returns
    -------
    DetectionReport

    Notes
    -----
    SPEC.md §4.5, [C] §5, Table 1 and Fig. 11.
    """
    p = params or DetectionEvalParams()
    frames = list(gt.frames())
    times = gt.frame_times
    report = DetectionReport(params={"radius": p.radius, "every": p.every, "start": p.start,
                                     "margin": p.margin, "late_frames": list(p.late_frames),
                                     "central": "hull" if scanners_xy is not None
                                     and len(scanners_xy) >= 3 else "everywhere"})
    if not frames:
        raise InputError("ground truth has no rows")
    order, starts = _frame_detections(dets.time, times, source)
    by_frame = _ByFrame(dets, order, starts)
    if p.start is not None:
        t0 = times[0] + p.start
    else:
        t0 = (float(dets.time.min()) + 1.0) if len(dets) else float(times[0])
    report.params["start_time"] = t0
    first_eval = int(np.searchsorted(times, t0 - 1e-9))
    if first_eval >= len(frames):
        raise InputError(f"{source or 'detections'}: start = {t0 - times[0]:.3f} s is after "
                         f"the ground truth's last frame ({times[-1] - times[0]:.3f} s after "
                         f"its first)")
    sampled = list(range(first_eval, len(frames), p.every))
    report.sampled_frames = len(sampled)
    report.situation, noisy = _situations(by_frame, gt, frames, sampled, scanners_xy, p,
                                          report.per_frame)
    report.first_appearance, noisy_new = _first_appearance(by_frame, gt, frames, first_eval, p)
    report.noisy = {**noisy, "per_sampled_frame": noisy["sampled_frames"] / max(len(sampled), 1),
                    **noisy_new}
    return report


@dataclass(frozen=True, eq=False)
class _ByFrame:
    """The detections of each ground-truth frame (:func:`_frame_detections`)."""

    dets: DetectionTable
    order: IntArray
    starts: IntArray

    def __call__(self, k: int) -> tuple[FloatArray, BoolArray]:
        """Positions and ``new`` flags of frame ``k``'s detections."""
        sel = self.order[self.starts[k]:self.starts[k + 1]]
        return self.dets.xy[sel], self.dets.new[sel]


def _situations(by_frame: _ByFrame, gt: GroundTruthTable, frames: list[tuple[float, slice]],
                sampled: list[int], scanners_xy: FloatArray | None, p: DetectionEvalParams,
                per_frame: list[dict[str, Any]]
                ) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """Situations I and II over the sampled frames, and their noisy detections.

    Appends one row per sampled frame to ``per_frame``.
    """
    times = gt.frame_times
    n1, d1, n2, d2, c1, c2 = [], [], [], [], [], []
    unmatched_sampled = 0
    noisy_sampled = 0
    dets_sampled = 0
    hits = gt.hits
    multi = (gt.hits_per_scanner > 0).sum(axis=1) >= 2
    central = central_mask(gt.xy(), scanners_xy, p.margin)
    for k in sampled:
        _, rows = frames[k]
        xy, _new = by_frame(k)
        detected, matched = _match(xy, gt, rows, p.radius)
        clean, one_to_one = _match_one_to_one(xy, gt, rows, p.radius)
        s1 = hits[rows] >= 1
        s2 = s1 & multi[rows] & central[rows]
        n1.append(int(s1.sum()))
        d1.append(int((detected & s1).sum()))
        c1.append(int((clean & s1).sum()))
        n2.append(int(s2.sum()))
        d2.append(int((detected & s2).sum()))
        c2.append(int((clean & s2).sum()))
        unmatched_sampled += int((~one_to_one).sum())
        noisy_sampled += int((~matched).sum())
        dets_sampled += int(xy.shape[0])
        per_frame.append({"time": float(times[k]), "true_I": n1[-1], "detected_I": d1[-1],
                          "true_II": n2[-1], "detected_II": d2[-1],
                          "noisy": int((~matched).sum())})
    situation = {
        "I": _ratio_stats(np.array(d1, np.int64), np.array(n1, np.int64), np.array(c1, np.int64)),
        "II": _ratio_stats(np.array(d2, np.int64), np.array(n2, np.int64),
                           np.array(c2, np.int64))}
    noisy = {"sampled_frames": noisy_sampled, "sampled_detections": dets_sampled,
             "sampled_unmatched_one_to_one": unmatched_sampled}
    return situation, noisy


def _first_appearance(by_frame: _ByFrame, gt: GroundTruthTable,
                      frames: list[tuple[float, slice]], first_eval: int,
                      p: DetectionEvalParams) -> tuple[dict[str, Any], dict[str, Any]]:
    """Over the whole recording: who is detected how soon after appearing, and the noisy
    new measurements."""
    hits = gt.hits
    kmax = max(p.late_frames)
    first: dict[int, int] = {}
    detected_at: dict[int, list[int]] = {}
    noisy_new = 0
    new_total = 0
    for k in range(first_eval, len(frames)):
        _, rows = frames[k]
        xy, new = by_frame(k)
        detected, matched = _match(xy, gt, rows, p.radius)
        noisy_new += int((~matched & new).sum())
        new_total += int(new.sum())
        ids = gt.person_id[rows]
        vis = hits[rows] >= 1
        for pid, v, dd in zip(ids.tolist(), vis.tolist(), detected.tolist(), strict=True):
            if v and pid not in first:
                first[pid] = k
            if dd and pid in first and k - first[pid] <= kmax:
                detected_at.setdefault(pid, []).append(k - first[pid])
    # people already visible when evaluation starts did not "appear" then
    already = {int(pid) for pid, v in zip(gt.person_id[frames[first_eval][1]].tolist(),
                                          (hits[frames[first_eval][1]] >= 1).tolist(),
                                          strict=True) if v}
    eligible = [pid for pid, k in first.items()
                if pid not in already and k + kmax < len(frames)]
    within = {str(k): sum(1 for pid in eligible if any(d <= k for d in detected_at.get(pid, [])))
              for k in p.late_frames}
    return ({"persons": len(eligible), "detected_within": within},
            {"new_all_frames": noisy_new, "new_total": new_total,
             "new_fraction": noisy_new / new_total if new_total else None})


def format_report(report: DetectionReport) -> str:
    """Human-readable summary (the CLI prints it)."""
    lines = [f"sampled frames: {report.sampled_frames} (every {report.params['every']}, "
             f"radius {report.params['radius']} m, central area: {report.params['central']})"]
    for name, s in report.situation.items():
        if s["ratio_mean"] is None:
            lines.append(f"situation {name}: nobody")
            continue
        lines.append(f"situation {name}: detected {s['detected']} of {s['true']}; ratio mean "
                     f"{100 * s['ratio_mean']:.2f} %, lowest {100 * s['ratio_min']:.2f} %, "
                     f"highest {100 * s['ratio_max']:.2f} %, pooled "
                     f"{100 * s['ratio_pooled']:.2f} %; clean (one-to-one, no split) mean "
                     f"{100 * s['clean_ratio_mean']:.2f} %")
    fa = report.first_appearance
    within = ", ".join(f"{v} within {k} frames" for k, v in fa["detected_within"].items())
    lines.append(f"first appearance: {fa['persons']} persons; {within}")
    nz = report.noisy
    frac = "n/a" if nz["new_fraction"] is None else f"{100 * nz['new_fraction']:.1f} %"
    lines.append(f"noisy: {nz['sampled_frames']} of {nz['sampled_detections']} detections on "
                 f"sampled frames match nobody ({nz['sampled_unmatched_one_to_one']} unmatched "
                 f"one-to-one); new ones matching nobody, all frames: {nz['new_all_frames']}"
                 f" of {nz['new_total']} ({frac})")
    return "\n".join(lines)
