"""Single figures from a results folder (what ``crowdscan plot`` draws).

Each figure names the files it needs; a missing one is a one-line
:class:`~crowdscan.errors.InputError` that lists what the folder holds.  The
figures are drawn from the files (``tracks.csv``, ``counts.csv``,
``detections.csv``, ``timings.json``, ``gt.csv``) and, where a figure shows
returns, from the recording.

================  =============================================  ==========================
figure            needs                                          source
================  =============================================  ==========================
``scene``         tracks.csv [+ --recording, config.toml, gt.csv]  [C] Fig. 15
``tracks-count``  tracks.csv + gt.csv                            [C] Fig. 20
``detections-``   detections.csv + gt.csv (legs: foot columns)   [C] Fig. 11
``count``
``count-error``   counts.csv (fused rows) + gt.csv               [R] Fig. 5
``timings``       timings.json                                   per-stage cost
``accumulation``  config.toml + --recording (legs)               [C] Fig. 7–9
``static-``       config.toml + --recording                      [R] Fig. 2
``dynamic``
``occupancy``     config.toml + --recording                      [R] Fig. 1
``segments``      config.toml + --recording (bodies)             [R] Fig. 6
``objects``       config.toml + --recording (bodies)             [R] Fig. 8
================  =============================================  ==========================

The last five show a stage's internal state at one frame, which no result
file holds: they *replay* the recording through the pipeline configured by the
folder's ``config.toml`` up to ``--time`` and draw the stage's own state
there (the accumulator's image and density; the background's decisions; a
polar occupancy model of the first scanner — the pipeline's own when its
background is ``occupancy``; the frame's segmentation and fusion, see
:func:`crowdscan.viz.snapshot.snapshot`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from crowdscan.background import learn_from_recording
from crowdscan.config import Config
from crowdscan.errors import InputError
from crowdscan.evaluation.counting import evaluate_counts
from crowdscan.evaluation.detection import DetectionEvalParams, evaluate_detection
from crowdscan.io.detections import read_detections_csv
from crowdscan.io.groundtruth import GroundTruthTable, read_gt_csv
from crowdscan.io.pairing import check_overlap, check_same_recording
from crowdscan.io.results import FUSED, CountTable, read_counts_csv, read_tracks_csv
from crowdscan.io.rosbag import open_recording
from crowdscan.pipeline import Pipeline
from crowdscan.types import NS_PER_S, Scanner
from crowdscan.viz import plots
from crowdscan.viz.data import (
    count_series,
    trajectories_from_tracks,
    trajectories_from_truth,
)
from crowdscan.viz.snapshot import SideOccupancy, Snapshot, snapshot
from crowdscan.worldpoints import world_points

FIGURES: dict[str, str] = {
    "scene": "scene with returns, scanners and trajectories by id ([C] Fig. 15)",
    "accumulation": "accumulated image, Parzen density and stance feet ([C] Fig. 7–9)",
    "static-dynamic": "one frame's returns split into static and dynamic ([R] Fig. 2)",
    "occupancy": "polar occupancy grid of the first scanner ([R] Fig. 1)",
    "segments": "fuzzy segments of one scan with P(p_i) ([R] Fig. 6)",
    "objects": "fused extended objects of one frame with P(a, b) ([R] Fig. 8)",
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


def frame_returns(recording: str | os.PathLike[str], time: float | None,
                  scanners_toml: str | os.PathLike[str] | None = None,
                  tracks: tuple[Path, np.ndarray] | None = None
                  ) -> tuple[np.ndarray, tuple[Scanner, ...], float, float, float]:
    """All valid returns (world frame) of the recording's frame nearest ``time``.

    ``time`` is in seconds after the recording's first message (``None``: the
    middle).  Returns ``(xy (N, 2), scanners, frame time, first time, last
    time)``, times in the recording's clock.  Streams the recording.  With
    ``tracks = (file, stamps_ns)`` the result stamps must be the recording's
    (:func:`crowdscan.io.pairing.check_same_recording` against every frame).
    """
    with open_recording(recording, scanners_toml=scanners_toml) as rec:
        index = {s.name: i for i, s in enumerate(rec.scanners)}
        start, end = rec.start_ns / NS_PER_S, rec.end_ns / NS_PER_S
        target = 0.5 * (start + end) if time is None else start + time
        best = None
        frame_ns: list[int] = []
        for frame in rec.frames():
            frame_ns.append(frame.stamp_ns)
            if best is None or abs(frame.time - target) < abs(best.time - target):
                best = frame
            elif frame.time > target and tracks is None:
                break
        if tracks is not None:
            check_same_recording(tracks[1] / NS_PER_S, np.array(frame_ns) / NS_PER_S,
                                 tracks[0], recording, "the recording")
        if best is None:
            return np.zeros((0, 2)), tuple(rec.scanners), target, start, end
        pts = world_points(best, [s.valid for s in best.scans], index)
        return pts.xy, tuple(rec.scanners), best.time, start, end


REPLAY_MODE: dict[str, str | None] = {"accumulation": "legs", "static-dynamic": None,
                                      "occupancy": None, "segments": "bodies",
                                      "objects": "bodies"}
"""Figures drawn by replaying the pipeline, and the mode each needs (None: either)."""


def replay_snapshot(results_dir: Path, recording: str | os.PathLike[str] | None,
                    time: float | None, figure: str,
                    scanners_toml: str | os.PathLike[str] | None = None,
                    gt: GroundTruthTable | None = None,
                    learn: str | os.PathLike[str] | None = None,
                    ) -> tuple[Snapshot, tuple[Scanner, ...], float]:
    """Replay ``recording`` through the results' pipeline up to ``time``; the frame's snapshot.

    ``learn``: the empty recording the results' reference background was
    learnt from (``--learn`` of ``crowdscan track``), if any.

    Returns ``(snapshot, scanners, seconds after the recording's start)``.
    """
    config = Config.load(_need(results_dir, "config.toml", figure))
    need = REPLAY_MODE.get(figure)
    if need is not None and config.pipeline.mode != need:
        raise InputError(f"{results_dir}: figure {figure!r} needs a {need}-mode result "
                         f"(config.toml: mode = {config.pipeline.mode!r})")
    if recording is None:
        raise InputError(f"{results_dir}: figure {figure!r} replays the pipeline: pass "
                         "--recording (the recording the results came from)")
    with open_recording(recording, scanners_toml=scanners_toml) as rec:
        start, end = rec.start_ns / NS_PER_S, rec.end_ns / NS_PER_S
        target = 0.5 * (start + end) if time is None else start + time
        if not start <= target <= end:
            raise InputError(f"{recording}: --time {target - start:.3f} s is outside the "
                             f"recording (0–{end - start:.3f} s)")
        pipe = Pipeline.from_config(config, rec.scanners)
        # the background starts as the results' did (crowdscan.app.background.start_background)
        if learn is not None:
            learn_from_recording(pipe.background, learn, rec.scanners)
        elif config.pipeline.first_pass:
            pipe.prepare(rec.scans())
        side = SideOccupancy.for_pipeline(pipe) if figure == "occupancy" else None
        frames = rec.frames()
        frame_ns: list[int] = []
        got = None
        for frame in frames:
            res = pipe.step(frame)
            frame_ns.append(frame.stamp_ns)
            if side is not None:
                side.feed(frame)
            if frame.time >= target and (figure != "accumulation"
                                         or bool(res.detections.new.any())):
                occ = side.model if side is not None else None
                got = snapshot(frame, res, pipe, gt, occ), frame.time - start
                break
        tracks = results_dir / "tracks.csv"
        if tracks.is_file():
            # the results must be this recording's: its every frame, not the ones replayed
            frame_ns.extend(f.stamp_ns for f in frames)
            check_same_recording(read_tracks_csv(tracks).time, np.array(frame_ns) / NS_PER_S,
                                 tracks, recording, "the recording")
        if got is not None:
            return got[0], tuple(rec.scanners), got[1]
    raise InputError(f"{recording}: no frame from t = {target - start:.3f} s on "
                     + ("with a newly appeared maximum" if figure == "accumulation" else ""))


@dataclass(frozen=True)
class _Request:
    """What :func:`draw_figure` was asked for (its options)."""

    figure: str
    folder: Path
    recording: str | os.PathLike[str] | None
    gt: str | os.PathLike[str] | None
    time: float | None
    scanners_toml: str | os.PathLike[str] | None
    every: int
    max_dist: float
    learn: str | os.PathLike[str] | None


def draw_figure(figure: str, results_dir: str | os.PathLike[str], *,
                recording: str | os.PathLike[str] | None = None,
                gt: str | os.PathLike[str] | None = None, time: float | None = None,
                scanners_toml: str | os.PathLike[str] | None = None, every: int = 50,
                max_dist: float = 0.5, learn: str | os.PathLike[str] | None = None) -> Figure:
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
        Seconds after the recording's start of the frame the single-frame
        figures show (default: the middle; ``accumulation`` takes the first
        frame from then on with a newly appeared maximum).
    scanners_toml : path-like, optional
    every : int
        Sample every ``every``-th ground-truth frame for the count figures.
    max_dist : float
        Match radius (metres) of the count figures.
    learn : path-like, optional
        The empty recording the reference background was learnt from, for the
        figures that replay the pipeline.

    Raises
    ------
    InputError
        Unknown figure, a needed file missing, a recording that does not match.
    """
    if figure not in FIGURES:
        raise InputError(f"unknown figure {figure!r} (known: {', '.join(FIGURES)})")
    req = _Request(figure, Path(results_dir), recording, gt, time, scanners_toml, every,
                   max_dist, learn)
    if figure in REPLAY_MODE:
        return _replayed(req)
    draw = {"scene": _scene, "tracks-count": _tracks_count,
            "detections-count": _detections_count, "count-error": _count_error,
            "timings": _timings}[figure]
    return draw(req)


def _replayed(req: _Request) -> Figure:
    """The figures that show a stage's state at one frame (replaying the pipeline)."""
    figure, recording = req.figure, req.recording
    truth_table = None
    if figure == "objects":
        try:
            truth_table = find_gt(req.folder, req.gt, recording, figure)
        except InputError:
            if req.gt is not None:
                raise
    snap, scanners, t_rel = replay_snapshot(req.folder, recording, req.time, figure,
                                            req.scanners_toml, truth_table, learn=req.learn)
    at = f" at t = {t_rel:.2f} s"
    if figure == "accumulation":
        if snap.accumulation is None:
            raise InputError(f"{recording}: no maximum to centre the view on at "
                             f"t = {t_rel:.2f} s")
        img, den, ext = snap.accumulation
        return plots.plot_accumulation(image=img, density=den, extent=ext,
                                       maxima=snap.detections_xy, new=snap.detections_new,
                                       foreground=snap.foreground,
                                       title=f"Accumulated distribution{at}")
    if figure == "static-dynamic":
        return plots.plot_static_dynamic(xy=snap.returns, static=snap.static, scanners=scanners,
                                         title=f"Static and dynamic returns{at}")
    if figure == "occupancy":
        if snap.occupancy is None:
            raise InputError(f"{recording}: the occupancy grid of {scanners[0].name} "
                             f"is not set up at t = {t_rel:.2f} s (too few scans)")
        prob, ang, edges, _ = snap.occupancy
        return plots.plot_occupancy_grid(probability=prob, angles=ang, range_edges=edges,
                                         title=f"Polar occupancy grid of "
                                               f"{scanners[0].name}{at}")
    if figure == "segments":
        return plots.plot_segments(snap.segments, returns=snap.segment_returns,
                                   scanners=scanners[:1],
                                   title=f"Fuzzy segments of {scanners[0].name}{at}")
    return plots.plot_objects(snap.objects, points=snap.foreground,
                              point_scanner=snap.foreground_scanner, scanners=scanners,
                              truth=snap.truth_xy, title=f"Fused objects{at}")


def _scene(req: _Request) -> Figure:
    """[C] Fig. 15: returns of one frame, scanners, every trajectory, ground truth."""
    d, recording = req.folder, req.recording
    track_table = read_tracks_csv(_need(d, "tracks.csv", req.figure))
    tracks = trajectories_from_tracks(track_table)
    truth = None
    if req.gt is not None or (d / "gt.csv").is_file() or recording is not None:
        try:
            truth = trajectories_from_truth(find_gt(d, req.gt, recording, req.figure))
        except InputError:
            if req.gt is not None:
                raise
    bg = np.zeros((0, 2))
    fg = np.zeros((0, 2))
    scanners: tuple[Scanner, ...] = ()
    title = "Scene"
    if recording is not None and (d / "config.toml").is_file():
        # static and moving returns as the configured background model splits them
        snap, scanners, t_rel = replay_snapshot(d, recording, req.time, req.figure,
                                                req.scanners_toml, learn=req.learn)
        bg, fg = snap.returns[snap.static], snap.foreground
        title = f"Scene at t = {t_rel:.2f} s"
    elif recording is not None:
        # no configuration to replay: the frame's returns, unsplit
        bg, scanners, t_frame, start, _ = frame_returns(
            recording, req.time, req.scanners_toml, (d / "tracks.csv", track_table.stamp_ns))
        title = f"Scene at t = {t_frame - start:.2f} s"
    return plots.plot_scene(background=bg, foreground=fg, scanners=scanners,
                            tracks=tracks, truth=truth, title=title)


def _tracks_count(req: _Request) -> Figure:
    """[C] Fig. 20: true vs. confirmed vs. correctly tracked people."""
    d = req.folder
    tracks = trajectories_from_tracks(read_tracks_csv(_need(d, "tracks.csv", req.figure)))
    truth = trajectories_from_truth(find_gt(d, req.gt, req.recording, req.figure))
    check_same_recording(tracks.time, truth.time, d / "tracks.csv", _gt_name(d, req))
    frames, true, est, cor = count_series(tracks, truth, every=req.every, max_dist=req.max_dist)
    t = truth.times
    return plots.plot_count_comparison(t[frames] - t[0], true, est, correct=cor,
                                       what="people", estimated_label="confirmed tracks",
                                       xlabel="time [s]",
                                       title="True vs. tracked people ([C] Fig. 20)")


def _detections_count(req: _Request) -> Figure:
    """[C] Fig. 11: true vs. detected people, as ``evaluate-detection`` judges them."""
    d = req.folder
    dets = read_detections_csv(_need(d, "detections.csv", req.figure))
    table = find_gt(d, req.gt, req.recording, req.figure)
    check_same_recording(dets.time, table.time, d / "detections.csv", _gt_name(d, req))
    report = evaluate_detection(dets, table, DetectionEvalParams(every=req.every, start=0.0),
                                source=str(d / "detections.csv"))
    return detection_count_figure(report.per_frame, dets.time,
                                  float(table.time[0]) if len(table) else 0.0)


def _count_error(req: _Request) -> Figure:
    """[R] Fig. 5: Δn of every row of ``counts.csv``."""
    d = req.folder
    counts = read_counts_csv(_need(d, "counts.csv", req.figure))
    table = find_gt(d, req.gt, req.recording, req.figure)
    fused = np.array([s == FUSED for s in counts.scanner], dtype=bool)
    if fused.any():
        check_same_recording(counts.time[fused], table.time, d / "counts.csv", _gt_name(d, req))
    else:   # scan rows carry each scan's own stamp, not the frames'
        check_overlap(counts.time, table.time, d / "counts.csv", _gt_name(d, req))
    count_report = evaluate_counts(counts, table, source=str(d / "counts.csv"))
    return count_error_figure(counts, count_report.errors,
                              float(table.time[0]) if len(table) else 0.0)


def _timings(req: _Request) -> Figure:
    """Per-stage cost from ``timings.json``."""
    f = _need(req.folder, "timings.json", req.figure)
    try:
        timings = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise InputError(f"{f}: not readable JSON: {err}") from err
    if not isinstance(timings, Mapping) or not all(
            isinstance(v, int | float) for v in timings.values()):
        raise InputError(f"{f}: expected an object of stage → ms per frame")
    return plots.plot_timings({str(k): float(v) for k, v in timings.items()})


def _gt_name(d: Path, req: _Request) -> str:
    """The ground truth's file name, for messages (as :func:`find_gt` chooses it)."""
    if req.gt is not None:
        return str(req.gt)
    if (d / "gt.csv").is_file() or req.recording is None:
        return str(d / "gt.csv")
    rp = Path(req.recording)
    return str((rp if rp.is_dir() else rp.parent) / "gt.csv")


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
