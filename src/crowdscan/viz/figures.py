"""Single figures from a results folder (what ``crowdscan plot`` draws).

Each figure names the files it needs; a missing one is a one-line
:class:`~crowdscan.errors.InputError` that lists what the folder holds.  The
figures are drawn from the files (``tracks.csv``, ``counts.csv``,
``detections.csv``, ``timings.json``, ``gt.csv``) and, where a figure shows
returns, from the recording.

================  =============================================  ==========================
figure            needs                                          source
================  =============================================  ==========================
``scene``         tracks.csv [+ --recording, gt.csv]             [C] Fig. 15
``tracks-count``  tracks.csv + gt.csv                            [C] Fig. 20
``detections-``   detections.csv + gt.csv (legs: foot columns)   [C] Fig. 11
``count``
``count-error``   counts.csv (fused rows) + gt.csv               [R] Fig. 5
``timings``       timings.json                                   per-stage cost
================  =============================================  ==========================
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from crowdscan.errors import InputError
from crowdscan.io.groundtruth import GroundTruthTable, read_gt_csv
from crowdscan.io.results import CountTable, read_counts_csv, read_tracks_csv
from crowdscan.types import NS_PER_S, Scanner
from crowdscan.viz import plots
from crowdscan.viz.data import (
    count_series,
    trajectories_from_tracks,
    trajectories_from_truth,
)

FIGURES: dict[str, str] = {
    "scene": "scene with returns, scanners and trajectories by id ([C] Fig. 15)",
    "tracks-count": "true vs. tracked number of people over frames ([C] Fig. 20)",
    "detections-count": "true vs. detected number of people over frames ([C] Fig. 11)",
    "count-error": "Δn of the fused count over time ([R] Fig. 5)",
    "timings": "per-stage cost, ms per frame",
}



def _need(results_dir: Path, name: str, figure: str) -> Path:
    if not results_dir.is_dir():
        raise InputError(f"{results_dir}: results folder does not exist")
    f = results_dir / name
    if not f.is_file():
        present = ", ".join(sorted(p.name for p in results_dir.iterdir())) or "nothing"
        raise InputError(f"{results_dir}: figure {figure!r} needs {name}, which the results "
                         f"folder does not have (it holds: {present})")
    return f


def find_gt(results_dir: Path, gt: str | os.PathLike[str] | None,
            recording: str | os.PathLike[str] | None, figure: str) -> GroundTruthTable:
    """``gt`` if given, else ``gt.csv`` in the results folder or beside the recording."""
    if gt is not None:
        return read_gt_csv(gt)
    candidates = [results_dir / "gt.csv"]
    if recording is not None:
        rp = Path(recording)
        candidates.append((rp if rp.is_dir() else rp.parent) / "gt.csv")
    for c in candidates:
        if c.is_file():
            return read_gt_csv(c)
    beside = " or beside the recording" if recording else ""
    raise InputError(f"{results_dir}: figure {figure!r} needs ground truth: pass --gt "
                     f"(no gt.csv in the results folder{beside})")


def _check_overlap(results: Path, what: str, times: np.ndarray, rec_start: float,
                   rec_end: float, recording: str | os.PathLike[str]) -> None:
    if times.size and (times.min() > rec_end + 1.0 or times.max() < rec_start - 1.0):
        raise InputError(f"{results / what}: does not match recording {recording}: results span "
                         f"{times.min():.3f}–{times.max():.3f} s, the recording "
                         f"{rec_start:.3f}–{rec_end:.3f} s")


def frame_returns(recording: str | os.PathLike[str], time: float | None,
                  scanners_toml: str | os.PathLike[str] | None = None
                  ) -> tuple[np.ndarray, tuple[Scanner, ...], float, float, float]:
    """All valid returns (world frame) of the recording's frame nearest ``time``.

    Returns ``(xy (N, 2), scanners, frame time, first time, last time)``; with
    ``time=None`` the middle frame.  Streams the recording (bounded memory).
    """
    from crowdscan.io.rosbag import open_recording
    from crowdscan.worldpoints import world_points

    with open_recording(recording, scanners_toml=scanners_toml) as rec:
        index = {s.name: i for i, s in enumerate(rec.scanners)}
        start, end = rec.start_ns / NS_PER_S, rec.end_ns / NS_PER_S
        target = 0.5 * (start + end) if time is None else time
        best = None
        for frame in rec.frames():
            if best is None or abs(frame.time - target) < abs(best.time - target):
                best = frame
            elif frame.time > target:
                break
        if best is None:
            return np.zeros((0, 2)), tuple(rec.scanners), target, start, end
        pts = world_points(best, [s.valid for s in best.scans], index)
        return pts.xy, tuple(rec.scanners), best.time, start, end


def draw_figure(figure: str, results_dir: str | os.PathLike[str], *,
                recording: str | os.PathLike[str] | None = None,
                gt: str | os.PathLike[str] | None = None, time: float | None = None,
                scanners_toml: str | os.PathLike[str] | None = None, every: int = 50,
                max_dist: float = 0.5) -> Figure:
    """Draw one of :data:`FIGURES` from a results folder.

    Parameters
    ----------
    figure : str
        A key of :data:`FIGURES`.
    results_dir : path-like
    recording : path-like, optional
        The recording the results came from (``scene`` draws one frame's returns).
    gt : path-like, optional
        Ground truth; default ``gt.csv`` in the results folder or beside the recording.
    time : float, optional
        Recording time of the frame ``scene`` shows (default: the middle).
    scanners_toml : path-like, optional
    every : int
        Sample every ``every``-th ground-truth frame for the count figures.
    max_dist : float
        Match radius (metres) of the count figures.

    Raises
    ------
    InputError
        Unknown figure, a needed file missing, a recording that does not match.
    """
    d = Path(results_dir)
    if figure not in FIGURES:
        raise InputError(f"unknown figure {figure!r} (known: {', '.join(FIGURES)})")
    if figure == "scene":
        tracks = trajectories_from_tracks(read_tracks_csv(_need(d, "tracks.csv", figure)))
        truth = None
        if gt is not None or (d / "gt.csv").is_file() or recording is not None:
            try:
                truth = trajectories_from_truth(find_gt(d, gt, recording, figure))
            except InputError:
                if gt is not None:
                    raise
        bg = np.zeros((0, 2))
        scanners: tuple[Scanner, ...] = ()
        title = "Scene"
        if recording is not None:
            bg, scanners, t_frame, start, end = frame_returns(recording, time, scanners_toml)
            _check_overlap(d, "tracks.csv", tracks.time, start, end, recording)
            title = f"Scene at t = {t_frame:.2f} s"
        return plots.plot_scene(background=bg, foreground=np.zeros((0, 2)),
                                scanners=scanners, tracks=tracks, truth=truth,
                                title=title)
    if figure == "tracks-count":
        tracks = trajectories_from_tracks(read_tracks_csv(_need(d, "tracks.csv", figure)))
        truth = trajectories_from_truth(find_gt(d, gt, recording, figure))
        _check_times(d, "tracks.csv", tracks.time, truth.time)
        frames, true, est, cor = count_series(tracks, truth, every=every, max_dist=max_dist)
        t = truth.times
        return plots.plot_count_comparison(t[frames] - t[0], true, est, correct=cor,
                                           what="people", estimated_label="confirmed tracks",
                                           xlabel="time [s]",
                                           title="True vs. tracked people ([C] Fig. 20)")
    if figure == "detections-count":
        from crowdscan.evaluation.detection import (
            DetectionEvalParams,
            evaluate_detection,
            read_detections_csv,
        )

        dets = read_detections_csv(_need(d, "detections.csv", figure))
        table = find_gt(d, gt, recording, figure)
        _check_times(d, "detections.csv", dets.time, table.time)
        report = evaluate_detection(dets, table, DetectionEvalParams(every=every, start=0.0),
                                    source=str(d / "detections.csv"))
        return detection_count_figure(report.per_frame, dets.time,
                                      float(table.time[0]) if len(table) else 0.0)
    if figure == "count-error":
        from crowdscan.evaluation.counting import evaluate_counts

        counts = read_counts_csv(_need(d, "counts.csv", figure))
        table = find_gt(d, gt, recording, figure)
        count_report = evaluate_counts(counts, table, source=str(d / "counts.csv"))
        return count_error_figure(counts, count_report.errors, float(table.time[0]) if len(table)
                                  else 0.0)
    # timings
    f = _need(d, "timings.json", figure)
    try:
        timings = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise InputError(f"{f}: not readable JSON: {err}") from err
    if not isinstance(timings, Mapping) or not all(
            isinstance(v, int | float) for v in timings.values()):
        raise InputError(f"{f}: expected an object of stage → ms per frame")
    return plots.plot_timings({str(k): float(v) for k, v in timings.items()})


def _check_times(d: Path, what: str, times: np.ndarray, gt_times: np.ndarray) -> None:
    if times.size and gt_times.size and (times.min() > gt_times.max() + 1.0
                                          or times.max() < gt_times.min() - 1.0):
        raise InputError(f"{d / what}: does not match the ground truth: results span "
                         f"{times.min():.3f}–{times.max():.3f} s, ground truth "
                         f"{gt_times.min():.3f}–{gt_times.max():.3f} s")


def detection_count_figure(per_frame: list[dict[str, object]], det_time: np.ndarray,
                           t0: float = 0.0) -> Figure:
    """[C] Fig. 11 from :func:`~crowdscan.evaluation.detection.evaluate_detection`'s samples.

    ``per_frame`` rows carry ``time, true_I, detected_I``; the number of maxima
    of each sampled frame is counted from ``det_time`` (the detections' times).
    The x axis is time in seconds after ``t0`` (e.g. the recording's start).
    """
    t = np.array([float(r["time"]) for r in per_frame])  # type: ignore[arg-type]
    true = np.array([int(r["true_I"]) for r in per_frame])  # type: ignore[call-overload]
    det = np.array([int(r["detected_I"]) for r in per_frame])  # type: ignore[call-overload]
    own, counts = np.unique(np.round(np.asarray(det_time, np.float64), 4), return_counts=True)
    pos = np.clip(np.searchsorted(own, np.round(t, 4)), 0, max(own.size - 1, 0))
    n_max = np.where((own.size > 0) & (own[pos] == np.round(t, 4)) if own.size else
                     np.zeros(t.shape, bool), counts[pos] if own.size else 0, 0)
    return plots.plot_count_comparison(t - t0, true, n_max, correct=det,
                                       what="people", estimated_label="maxima in the frame",
                                       xlabel="time [s]",
                                       title="True vs. detected people ([C] Fig. 11)")


def count_error_figure(counts: CountTable, errors: Mapping[str, np.ndarray], t0: float,
                       start: float = 0.0, labels: Mapping[str, str] | None = None) -> Figure:
    """[R] Fig. 5 from :func:`~crowdscan.evaluation.counting.evaluate_counts`' errors.

    ``errors[name]`` holds Δn of the rows of ``counts`` with that scanner name
    and a time ``>= t0 + start`` (in row order), as the evaluation selects them.
    """
    names = np.array(counts.scanner, dtype=object)
    series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, e in errors.items():
        rows = np.flatnonzero((names == name) & (counts.time >= t0 + start))
        label = labels.get(name, name) if labels else name
        series[label] = (counts.time[rows] - t0, np.asarray(e, np.float64))
    return plots.plot_count_error(series)
