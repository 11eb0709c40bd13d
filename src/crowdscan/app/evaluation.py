"""``crowdscan evaluate``, ``evaluate-count`` and ``evaluate-detection`` as library functions.

Each reads result files and a ground-truth ``gt.csv`` and returns the
evaluation's report (the CLI prints it as text or JSON).
"""

from __future__ import annotations

import dataclasses
from os import PathLike
from pathlib import Path

import numpy as np

from crowdscan.config import Config
from crowdscan.errors import InputError
from crowdscan.evaluation.counting import CountEvalParams, CountReport, evaluate_counts
from crowdscan.evaluation.detection import DetectionEvalParams, DetectionReport
from crowdscan.evaluation.detection import evaluate_detection as evaluate_detection_table
from crowdscan.evaluation.tracking import Hypotheses, TrackingMetrics, evaluate_tracking
from crowdscan.io.detections import read_detections_csv
from crowdscan.io.groundtruth import GroundTruthTable, read_gt_csv
from crowdscan.io.pairing import check_frame_times, check_overlap, check_same_recording
from crowdscan.io.results import FUSED, CountTable, read_counts_csv, read_tracks_csv
from crowdscan.io.rosbag import open_recording
from crowdscan.io.scanners import load_scanners_toml
from crowdscan.types import FloatArray


def _after(truth: GroundTruthTable, start: float, gt: Path) -> GroundTruthTable:
    """The ground truth from ``start`` (>= 0) seconds after its first time on."""
    if len(truth) == 0:
        raise InputError(f"{gt}: no rows")
    if start > 0:
        truth = truth.select(np.flatnonzero(truth.time >= truth.time.min() + start))
        if len(truth) == 0:
            raise InputError(f"{gt}: no rows from {start} s after its first time on")
    return truth


def _fused_times(table: CountTable) -> FloatArray | None:
    """The frame times of a ``counts.csv``: its ``fused`` rows (None without any)."""
    fused = np.array([s == FUSED for s in table.scanner], dtype=bool)
    return table.stamp_ns[fused] / 1e9 if fused.any() else None


def _frame_times(tracks: Path, track_s: FloatArray, counts: Path | None
                 ) -> tuple[FloatArray | None, Path]:
    """The output frames: the ``fused`` rows of ``counts.csv`` (default beside ``tracks``).

    Returns the frame times (None: not known) and the file they came from;
    the tracks must be that run's (their times frame times of it).
    """
    path = counts if counts is not None else tracks.with_name("counts.csv")
    if counts is None and not path.exists():
        return None, tracks
    frames = _fused_times(read_counts_csv(path))
    if frames is None:
        return None, tracks
    check_frame_times(track_s, frames, tracks, path, "the counts")
    return frames, path


def evaluate(config: Config, tracks: str | PathLike[str], gt: str | PathLike[str], *,
             counts: str | PathLike[str] | None = None, start: float = 0.0) -> TrackingMetrics:
    """CLEAR-MOT, IDF1 and [C]'s success ratio of a ``tracks.csv`` against a ``gt.csv``.

    Parameters
    ----------
    config : Config
        ``[evaluation]`` (match distance, time tolerance, failure classes).
    tracks, gt : path-like
    counts : path-like, optional
        ``counts.csv`` of the run, whose ``fused`` rows list every output frame
        (default: the one beside ``tracks`` when present; else the distinct
        times of ``tracks``).
    start : float
        Ignore ground truth earlier than this many seconds after its first time.

    Raises
    ------
    InputError
        A bad file (naming file, line and column), no ground truth left.
    """
    tracks_path, gt_path = Path(tracks), Path(gt)
    if start < 0 or not np.isfinite(start):
        raise InputError(f"start = {start}: must be >= 0")
    table = read_tracks_csv(tracks_path)
    hyp = Hypotheses(table.time, table.track_id, table.x, table.y)
    full = read_gt_csv(gt_path)
    frame_times, source = _frame_times(tracks_path, table.time,
                                       None if counts is None else Path(counts))
    check_same_recording(table.time if frame_times is None else frame_times, full.time,
                         source, gt_path)
    return evaluate_tracking(hyp, _after(full, start, gt_path), config.evaluation, frame_times)


def _topics(gt: Path, scanners_toml: Path | None, counts_topics: list[str]
            ) -> tuple[list[str], Path | None]:
    """The scanner topics in the order of ``gt.csv``'s ``hits_<k>`` columns."""
    if scanners_toml is None and (gt.parent / "scanners.toml").is_file():
        scanners_toml = gt.parent / "scanners.toml"
    if scanners_toml is not None:
        return list(load_scanners_toml(scanners_toml)[1]), scanners_toml
    return counts_topics, None


def evaluate_count(counts: str | PathLike[str], gt: str | PathLike[str],
                   params: CountEvalParams | None = None, *,
                   scanners_toml: str | PathLike[str] | None = None,
                   recording: str | PathLike[str] | None = None) -> CountReport:
    """[R] Table 1's count errors of a ``counts.csv`` per scanner and ``fused``.

    Parameters
    ----------
    counts, gt : path-like
    params : CountEvalParams, optional
    scanners_toml : path-like, optional
        Gives the order of ``gt.csv``'s ``hits_<k>`` columns (default:
        ``scanners.toml`` beside ``gt``, else the order of topics in ``counts``).
    recording : path-like, optional
        The counted recording: each scanner's angular resolution weighs its hits.

    Raises
    ------
    InputError
        Counts of another recording, a topic without a hits column, a bad file.
    """
    counts_path, gt_path = Path(counts), Path(gt)
    table = read_counts_csv(counts_path)
    truth = read_gt_csv(gt_path)
    fused = _fused_times(table)
    if fused is None:
        check_overlap(table.time, truth.time, counts_path, gt_path)
    else:
        check_same_recording(fused, truth.time, counts_path, gt_path)
    topics, scanners = _topics(gt_path, None if scanners_toml is None else Path(scanners_toml),
                               [s for s in dict.fromkeys(table.scanner) if s != FUSED])
    n_cols = truth.hits_per_scanner.shape[1]
    if n_cols and len(topics) != n_cols:
        raise InputError(f"{gt_path}: {n_cols} hits_<k> columns for {len(topics)} scanners "
                         f"({', '.join(topics)})")
    if n_cols:
        truth = dataclasses.replace(truth, scanner_names=tuple(topics))
    resolutions = None
    if recording is not None:
        with open_recording(recording, scanners_toml=scanners) as rec:
            resolutions = {sc.name: sc.resolution for sc in rec.scanners}
        if not n_cols:
            resolutions = None
    return evaluate_counts(table, truth, params or CountEvalParams(), source=str(counts_path),
                           resolutions=resolutions)


def evaluate_detection(detections: str | PathLike[str], gt: str | PathLike[str],
                       params: DetectionEvalParams | None = None, *,
                       scanners_toml: str | PathLike[str] | None = None) -> DetectionReport:
    """[C] §5's detection ratios (situations I and II), late and noisy detections.

    Parameters
    ----------
    detections, gt : path-like
        A ``detections.csv`` and a legs-mode ``gt.csv`` (with foot columns).
    params : DetectionEvalParams, optional
    scanners_toml : path-like, optional
        Scanner poses for the central area (default: ``scanners.toml`` beside
        ``gt``, if any; else the whole floor).

    Raises
    ------
    InputError
        A bad file, detections of another recording.
    """
    gt_path = Path(gt)
    table = read_gt_csv(gt_path)
    _, scanners = _topics(gt_path, None if scanners_toml is None else Path(scanners_toml), [])
    scanners_xy = None
    if scanners is not None:
        _, poses = load_scanners_toml(scanners)
        scanners_xy = np.array([[p.x, p.y] for p in poses.values()])
    dets = read_detections_csv(detections)
    check_same_recording(dets.time, table.time, detections, gt_path)
    return evaluate_detection_table(dets, table, params or DetectionEvalParams(),
                                    scanners_xy=scanners_xy, source=str(detections))
