"""``crowdscan demo``: simulate → track → evaluate → one self-contained HTML report.

What it does, in order (every file lands under the output folder):

1. **Simulate** the preset (default ``hall``: [C]'s 30 × 30 m floor, 4
   scanners at leg height, people replayed from real trajectories) and write
   ``<preset>/recording/`` (``recording.mcap``, ``scanners.toml``, ``gt.csv``, …).
2. **Track**: read the recording back through the normal reader and stream
   its frames through :class:`~crowdscan.pipeline.Pipeline` (the mode follows
   the preset's mounting height: ``legs`` or ``bodies``); write
   ``<preset>/results/`` — ``tracks.csv``, ``counts.csv``, ``config.toml``,
   ``detections.csv`` (legs), ``timings.json``, ``metrics.json``.
3. **Evaluate** against the simulator's ground truth with
   :func:`~crowdscan.evaluation.tracking.evaluate_tracking` (and, in legs
   mode, [C]'s detection measures).  Ground-truth frames before the
   background model is ready (``learn_time``) are left out: nothing can be
   detected while the background is learnt, and the report says so.  By
   default the reference background is learnt from the simulator's
   ``background.mcap`` (the empty scene, as a user records it before the
   doors open), so evaluation starts after the detector's first second.
4. **Figures** from what the run produced: the scene ([C] Fig. 15), the
   accumulated image and Parzen density of a snapshot frame ([C] Fig. 7–9),
   static/dynamic returns ([R] Fig. 2), true vs. detected and tracked counts
   ([C] Fig. 11, 20), per-stage timings, and an animated GIF.  For a legs
   preset a short ``lab`` run in bodies mode is added (``extra_duration``
   seconds, 0 = none) for [R]'s figures: fuzzy segments (Fig. 6), fused
   objects (Fig. 8), Δn over scans for fuzzy and threshold segmentation
   (Fig. 5); the polar occupancy grid ([R] Fig. 1) is that of scanner 0's
   occupancy model, run alongside the main pipeline for the figure.
5. **Report**: ``report.html`` (figures and GIF embedded) beside the runs.

The library never prints: progress goes through the ``progress`` callback,
and :class:`DemoResult` carries everything the CLI summarises.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from crowdscan.errors import InputError
from crowdscan.io.atomic import atomic_write, ensure_dir
from crowdscan.params import check
from crowdscan.types import NS_PER_S, FloatArray, Frame, Scanner, StepResult

Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``; ``total`` 0 when unknown."""

WARMUP = 1.0
"""Seconds after the background's learning time before evaluation starts (detector window)."""


@dataclass(frozen=True)
class DemoParams:
    """What the demo runs.

    Parameters
    ----------
    preset : str
        Simulator preset of the main run (default ``hall``).
    duration : float
        Simulated seconds of the main run (default 40).
    seed : int
        Seed of the simulation and of the pipeline's stochastic stages.
    extra_duration : float
        Seconds of the extra bodies-mode ``lab`` run after a legs preset, for
        [R]'s figures (default 30; 0 = none).
    gif_frames : int
        Frames of the animation (the run is sub-sampled evenly; default 120).
    snapshot : float
        Where in the tracked part of the run the single-frame figures are
        taken, as a fraction (default 0.6).
    every : int
        Count figures sample every ``every``-th ground-truth frame; 0 (default)
        = every 0.5 s ([C] samples every 50 frames over 1000; the demo is shorter).
    learn_time : float
        Learning time of the reference background, seconds, when it learns from
        the recording itself; 0 (default) keeps the configured default (10 s).
    learn_from_empty : bool
        Learn the reference background from the simulator's ``background.mcap``
        (default True, like ``crowdscan track --learn``); False learns it from
        the first ``learn_time`` seconds of the recording, which is blind then
        and takes people standing through that window for background.
    """

    preset: str = "hall"
    duration: float = 40.0
    seed: int = 1
    extra_duration: float = 30.0
    gif_frames: int = 120
    snapshot: float = 0.6
    every: int = 0
    learn_time: float = 0.0
    learn_from_empty: bool = True

    def __post_init__(self) -> None:
        check(math.isfinite(self.duration) and self.duration > 0,
              f"duration = {self.duration} must be > 0")
        check(math.isfinite(self.extra_duration) and self.extra_duration >= 0,
              f"extra_duration = {self.extra_duration} must be >= 0")
        check(self.gif_frames >= 1, f"gif_frames = {self.gif_frames} must be >= 1")
        check(0.0 <= self.snapshot <= 1.0, f"snapshot = {self.snapshot} must be in [0, 1]")
        check(self.every >= 0, f"every = {self.every} must be >= 0 (0 = every 0.5 s)")
        check(math.isfinite(self.learn_time) and self.learn_time >= 0,
              f"learn_time = {self.learn_time} must be >= 0")


@dataclass
class Snapshot:
    """One frame's stage outputs, kept for the single-frame figures."""

    time: float
    returns: FloatArray
    static: np.ndarray
    foreground: FloatArray
    foreground_scanner: np.ndarray
    detections_xy: FloatArray
    detections_new: np.ndarray
    accumulation: tuple[FloatArray, FloatArray, tuple[float, float, float, float]] | None = None
    segments: list[Any] = field(default_factory=list)
    segment_returns: FloatArray | None = None
    objects: tuple[Any, ...] = ()
    truth_xy: FloatArray | None = None
    occupancy: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None


@dataclass
class RunResult:
    """One preset's simulate → track → evaluate."""

    preset: str
    mode: str
    duration: float
    folder: Path
    scanners: tuple[Scanner, ...]
    frames: int
    people: int
    peak: int
    pipeline_s: float
    simulate_s: float
    evaluate_s: float
    learn_time: float
    timings_ms: dict[str, float]
    metrics: dict[str, Any]
    detection: dict[str, Any] | None
    config_toml: str
    tracks: Any
    truth: Any
    gt: Any
    snapshot: Snapshot | None
    anim_times: list[float]
    anim_points: list[FloatArray]
    count_delta: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    counting: dict[str, Any] = field(default_factory=dict)
    every: int = 15
    detection_per_frame: list[dict[str, Any]] = field(default_factory=list)
    detection_times: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def realtime_factor(self) -> float:
        """Recording seconds processed per wall-clock second of the pipeline."""
        return self.duration / self.pipeline_s if self.pipeline_s > 0 else math.inf


@dataclass
class DemoResult:
    """What :func:`run_demo` made."""

    out_dir: Path
    report: Path
    runs: list[RunResult]
    wall_s: float

    @property
    def main(self) -> RunResult:
        """The main run."""
        return self.runs[0]

    def summary_lines(self) -> list[str]:
        """A few lines for the terminal."""
        out = []
        for r in self.runs:
            m = r.metrics
            out.append(
                f"{r.preset} ({r.mode}, {r.duration:g} s): {r.people} people "
                f"(up to {r.peak} at once), {r.frames} frames, MOTA {_pct(m.get('mota'))}, "
                f"IDF1 {_pct(m.get('idf1'))}, success {_pct(m.get('success_ratio'))}, "
                f"real-time factor {r.realtime_factor:.1f}×")
        out.append(f"report: {self.report}")
        return out


def _pct(value: object) -> str:
    if isinstance(value, int | float) and math.isfinite(float(value)):
        return f"{100 * float(value):.1f} %"
    return "n/a"


# ---------------------------------------------------------------------------- the run
def _masks_from_points(frame: Frame, result: StepResult,
                       index: dict[str, int]) -> list[np.ndarray]:
    """Each scan's foreground mask, recovered exactly from the step's world points."""
    out = []
    for scan in frame.scans:
        m = np.zeros(scan.scanner.n_beams, bool)
        k = index[scan.scanner.name]
        m[result.points.beam[result.points.scanner_index == k]] = True
        out.append(m)
    return out


def _accumulation_view(acc: Any, centre: FloatArray, half: float
                       ) -> tuple[FloatArray, FloatArray, tuple[float, float, float, float]]:
    """Counts image and density of the accumulator around ``centre`` (the stage's own state)."""
    cell = float(acc.params.cell)
    cells, counts = acc.occupied
    i0 = np.floor((centre - half) / cell).astype(np.int64)
    n = round(2 * half / cell)
    img = np.zeros((n, n))
    rel = cells - i0
    ok = (rel >= 0).all(axis=1) & (rel < n).all(axis=1)
    np.add.at(img, (rel[ok, 1], rel[ok, 0]), counts[ok])
    jj, ii = np.mgrid[0:n, 0:n]
    xy = (np.stack((ii.ravel(), jj.ravel()), axis=1) + i0 + 0.5) * cell
    density = np.asarray(acc.density_at(xy), np.float64).reshape(n, n)
    lo = i0 * cell
    return img, density, (float(lo[0]), float(lo[0] + n * cell), float(lo[1]),
                          float(lo[1] + n * cell))


def _run(preset: str, duration: float, seed: int, folder: Path, params: DemoParams,
         progress: Progress | None, *, side_occupancy: bool) -> RunResult:
    from crowdscan.background import OccupancyBackground, learn_from_recording
    from crowdscan.config import Config
    from crowdscan.evaluation.tracking import Hypotheses, evaluate_tracking
    from crowdscan.io.results import (
        CountTable,
        TrackTable,
        write_config_toml,
        write_counts_csv,
        write_tracks_csv,
    )
    from crowdscan.io.rosbag import open_recording
    from crowdscan.pipeline import Pipeline
    from crowdscan.segmentation.threshold import ThresholdParams, segment_scan_threshold
    from crowdscan.simulation import simulate, write_simulation
    from crowdscan.tomlio import dumps_toml
    from crowdscan.viz.animate import pick_frames
    from crowdscan.viz.data import trajectories_from_tracks, trajectories_from_truth

    def tell(stage: str, done: int, total: int) -> None:
        if progress is not None:
            progress(stage, done, total)

    learn_cfg = 0.0 if params.learn_from_empty else (
        params.learn_time or Config().reference.learn_time)
    if duration <= learn_cfg + WARMUP + 1.0:
        raise InputError(f"demo: the {preset} run of {duration:g} s is too short: the "
                         f"background learns for {learn_cfg:g} s and evaluation starts "
                         f"{WARMUP:g} s later; use a duration above {learn_cfg + WARMUP + 1:g} s")
    t0 = time.perf_counter()
    tell(f"simulate {preset}", 0, 0)
    sim = simulate(preset, duration=duration, seed=seed,
                   progress=lambda d, t: tell(f"simulate {preset}", d, t))
    rec_dir = ensure_dir(folder / "recording")
    write_simulation(sim, rec_dir)
    simulate_s = time.perf_counter() - t0

    config = Config().with_pipeline(mode=sim.mode, seed=seed)
    if params.learn_time > 0:
        config = config.replace(reference=dataclasses.replace(config.reference,
                                                              learn_time=params.learn_time))
    from_empty = params.learn_from_empty and config.pipeline.background == "reference"
    learn = 0.0 if from_empty else float(
        config.reference.learn_time if config.pipeline.background == "reference"
        else config.occupancy.learn_time)
    rec = open_recording(rec_dir / "recording.mcap", scanners_toml=rec_dir / "scanners.toml")
    n_frames = len(sim.frames)
    t_start = sim.gt.time[0] if len(sim.gt) else 0.0
    # the animation shows the tracked part: from a second after evaluation starts (tracks
    # need a few steps to be confirmed once the background is learnt)
    period = duration / max(n_frames, 1)
    first_anim = min(int((learn + 2 * WARMUP) / period), max(n_frames - 1, 0))
    anim_pick = set((first_anim + pick_frames(n_frames - first_anim, params.gif_frames)).tolist())
    every = params.every or max(1, round(0.5 / period))
    # evaluation starts once the background is learnt and the detector window is full
    eval_start = t_start + learn + WARMUP
    snap_time = eval_start + params.snapshot * max(duration - learn - WARMUP, 0.0)
    index = {s.name: i for i, s in enumerate(rec.scanners)}
    occ = OccupancyBackground(rec.scanners[:1]) if side_occupancy else None
    thr = ThresholdParams(d_max=0.25)

    tables: list[Any] = []
    count_rows: list[Any] = []
    frame_times: list[float] = []
    dets: list[Any] = []
    timing_sum: dict[str, float] = {}
    anim_times: list[float] = []
    anim_points: list[FloatArray] = []
    thr_rows: list[Any] = []
    snap: Snapshot | None = None
    pipeline_s = 0.0
    try:
        pipe = Pipeline.from_config(config, rec.scanners)
        if from_empty:
            learn_from_recording(pipe.background, rec_dir / "background.mcap", rec.scanners)
        for k, frame in enumerate(rec.frames()):
            tp = time.perf_counter()
            res = pipe.step(frame)
            pipeline_s += time.perf_counter() - tp
            for name, v in res.timings.items():
                timing_sum[name] = timing_sum.get(name, 0.0) + v
            frame_times.append(frame.time)
            tables.append(TrackTable.from_estimates(frame.stamp_ns, res.tracks))
            if sim.mode == "legs":
                dets.append(res.detections)
                count_rows.append(CountTable(np.array([frame.stamp_ns]), ("fused",),
                                             np.array([float(len(res.tracks))])))
            else:
                masks = _masks_from_points(frame, res, index)
                for scan, mask in zip(frame.scans, masks, strict=True):
                    _, fuzzy = pipe.scanner_counts.get(scan.scanner.name, (0, math.nan))
                    count_rows.append(CountTable(np.array([scan.stamp_ns]),
                                                 (scan.scanner.name,), np.array([fuzzy])))
                    t_seg = segment_scan_threshold(scan, thr, mask, index[scan.scanner.name])
                    thr_rows.append(CountTable(np.array([scan.stamp_ns]), (scan.scanner.name,),
                                               np.array([float(t_seg.count)])))
                fused = pipe.fused_count if pipe.fused_count is not None else math.nan
                count_rows.append(CountTable(np.array([frame.stamp_ns]), ("fused",),
                                             np.array([fused])))
            if occ is not None:
                for scan in frame.scans:
                    if scan.scanner.name == rec.scanners[0].name:
                        occ.foreground(scan)
            if k in anim_pick:
                anim_times.append(frame.time)
                anim_points.append(np.array(res.points.xy))
            # the single-frame figures: the first frame after snap_time (legs: with a new
            # stance foot, so that Fig. 9's newly appeared maxima are there to see)
            if snap is None and frame.time >= snap_time and (
                    sim.mode != "legs" or bool(res.detections.new.any())):
                snap = snapshot(frame, res, pipe, sim.gt, occ)
            tell(f"track {preset}", k + 1, n_frames)
    finally:
        rec.close()
    if snap is None and frame_times:
        raise InputError(f"demo: no frame of the {preset} run after the background's learning "
                         f"time ({learn:g} s) had a detection to show; use a longer duration")

    # results, as `crowdscan track` writes them
    res_dir = ensure_dir(folder / "results")
    track_table = TrackTable.concat(tables)
    write_tracks_csv(res_dir / "tracks.csv", track_table)
    write_counts_csv(res_dir / "counts.csv", CountTable.concat(count_rows))
    write_config_toml(res_dir, config.to_dict())
    n = max(len(frame_times), 1)
    timings_ms = {name: 1000.0 * v / n for name, v in timing_sum.items()}
    if "segment" in timings_ms:
        # bodies mode: "detect" is segment + fuse, shown by its parts
        timings_ms.pop("detect", None)
    timings_ms["total"] = 1000.0 * pipeline_s / n
    atomic_write(res_dir / "timings.json", json.dumps(timings_ms, indent=2) + "\n")

    # evaluation after the background's learning time
    t1 = time.perf_counter()
    tell(f"evaluate {preset}", 0, 0)
    gt = sim.gt
    rows = np.flatnonzero(gt.time >= eval_start)
    gt_eval = gt.select(rows)
    hyp = Hypotheses(track_table.time, track_table.track_id, track_table.x, track_table.y)
    metrics = evaluate_tracking(hyp, gt_eval, config.evaluation,
                                np.asarray(frame_times)).as_dict()
    detection = None
    det_per_frame: list[dict[str, Any]] = []
    det_times = np.zeros(0)
    if sim.mode == "legs":
        from crowdscan.evaluation.detection import DetectionEvalParams, evaluate_detection
        from crowdscan.io.detections import DetectionTable, write_detections_csv

        write_detections_csv(res_dir / "detections.csv", dets)
        table = DetectionTable.from_detections(
            [d for d in dets if d.stamp_ns / NS_PER_S >= float(gt_eval.time[0]) - 1e-4])
        scanners_xy = np.array([[s.pose.x, s.pose.y] for s in rec.scanners])
        report = evaluate_detection(table, gt_eval, DetectionEvalParams(every=every,
                                                                        start=0.0),
                                    scanners_xy=scanners_xy)
        detection = {k: v for k, v in report.as_dict().items() if k != "per_frame"}
        det_per_frame = report.per_frame
        det_times = table.time
    counting: dict[str, Any] = {}
    count_delta: dict[str, tuple[FloatArray, FloatArray]] = {}
    if thr_rows:
        from crowdscan.evaluation.counting import CountEvalParams, evaluate_counts

        cp = CountEvalParams(start=eval_start - t_start)
        for method, rows_of in (("fuzzy", count_rows), ("threshold 0.25 m", thr_rows)):
            table_c = CountTable.concat(rows_of)
            rep_c = evaluate_counts(table_c, gt, cp)
            counting[method] = {name: st.as_dict() for name, st in rep_c.stats.items()}
            names = np.array(table_c.scanner, dtype=object)
            for name, err in rep_c.errors.items():
                sel = np.flatnonzero((names == name) & (table_c.time >= eval_start))
                count_delta[f"{method} {name}"] = (table_c.time[sel] - t_start,
                                                   np.asarray(err, np.float64))
        counting["min_hits"] = cp.min_hits
    evaluate_s = time.perf_counter() - t1
    atomic_write(res_dir / "metrics.json",
                 json.dumps({"tracking": metrics, "detection": detection, "counting": counting,
                             "evaluated_from": float(eval_start)}, indent=2) + "\n")

    ids = np.unique(gt.person_id)
    _, per_time = np.unique(gt.time, return_counts=True)
    return RunResult(
        preset=preset, mode=sim.mode, duration=duration, folder=folder,
        scanners=tuple(rec.scanners), frames=len(frame_times), people=int(ids.size),
        peak=int(per_time.max()) if per_time.size else 0, pipeline_s=pipeline_s,
        simulate_s=simulate_s, evaluate_s=evaluate_s, learn_time=learn + WARMUP,
        timings_ms=timings_ms, metrics=metrics, detection=detection,
        config_toml=dumps_toml(config.to_dict()),
        tracks=trajectories_from_tracks(track_table), truth=trajectories_from_truth(gt),
        gt=gt, snapshot=snap, anim_times=anim_times, anim_points=anim_points,
        count_delta=count_delta, counting=counting, detection_per_frame=det_per_frame,
        every=every,
        detection_times=det_times)


def snapshot(frame: Frame, res: StepResult, pipe: Any, gt: Any = None,
             occupancy: Any = None) -> Snapshot:
    """The stage outputs of one frame, for the single-frame figures.

    Parameters
    ----------
    frame : Frame
        The frame just given to ``pipe.step``.
    res : StepResult
        What that step returned.
    pipe : Pipeline
        The pipeline, right after that step (its accumulator, configuration).
    gt : GroundTruthTable, optional
        For the true positions in the fused-objects figure.
    occupancy : OccupancyBackground, optional
        A polar occupancy model fed with the recording's scans so far (for
        [R] Fig. 1: its grid of the first scanner).

    Notes
    -----
    Bodies mode: the pipeline does not keep its segmentations, so the frame's
    scans are segmented and fused again with the pipeline's own parameters and
    the same foreground masks (recovered exactly from ``res.points``): the
    same stage code on the same input, hence the same segments and objects.
    """
    from crowdscan.fusion import fuse
    from crowdscan.segmentation.fuzzy import segment_scan
    from crowdscan.worldpoints import world_points

    index = pipe.scanner_index
    all_pts = world_points(frame, [s.valid for s in frame.scans], index)
    # a return is static unless the step kept it as foreground (same scanner and beam)
    stride = max(s.n_beams for s in pipe.scanners) + 1
    static = ~np.isin(all_pts.scanner_index * stride + all_pts.beam,
                      res.points.scanner_index * stride + res.points.beam)
    truth_xy = None
    if gt is not None and len(gt):
        rows = gt.time == gt.time[np.argmin(np.abs(gt.time - frame.time))]
        truth_xy = np.stack((gt.x[rows], gt.y[rows]), axis=1)
    snap = Snapshot(time=frame.time, returns=np.array(all_pts.xy), static=static,
                    foreground=np.array(res.points.xy),
                    foreground_scanner=np.array(res.points.scanner_index),
                    detections_xy=np.array(res.detections.xy),
                    detections_new=np.array(res.detections.new), truth_xy=truth_xy)
    occ = occupancy
    if pipe.mode == "legs" and len(res.detections):
        # centre the view on the strongest new maximum (else the strongest of all)
        pick = res.detections.new if res.detections.new.any() else np.ones(len(res.detections),
                                                                             bool)
        cand = np.flatnonzero(pick)
        centre = res.detections.xy[cand[np.argmax(res.detections.intensity[cand])]]
        snap.accumulation = _accumulation_view(pipe.accumulator, centre, 0.75)
    if pipe.mode == "bodies":
        masks = _masks_from_points(frame, res, index)
        segs = [segment_scan(scan, pipe.config.fuzzy, mask, index[scan.scanner.name])
                for scan, mask in zip(frame.scans, masks, strict=True)]
        first = segs[0]
        scanner = pipe.scanners[first.scanner_index]
        snap.segments = first.to_segments(scanner, min_probability=0.01)
        only_first = [s.valid if k == 0 else np.zeros(s.ranges.shape, bool)
                      for k, s in enumerate(frame.scans)]
        snap.segment_returns = np.array(world_points(frame, only_first, index).xy)
        snap.objects = fuse(segs, pipe.scanners, pipe.config.fusion).objects
    if occ is not None:
        name = pipe.scanners[0].name
        try:
            prob = occ.probability(name)
        except InputError:
            prob = None
        if prob is not None:
            scan0 = next((s for s in frame.scans if s.scanner.name == name), None)
            bin_size = occ.params.bin_size
            edges = np.arange(prob.shape[1] + 1) * bin_size
            ranges = scan0.ranges if scan0 is not None else np.full(prob.shape[0], np.nan)
            snap.occupancy = (prob, np.array(pipe.scanners[0].angles), edges, np.array(ranges))
    return snap


# ---------------------------------------------------------------------------- figures
def _figures(runs: list[RunResult], params: DemoParams) -> list[Any]:
    from crowdscan.viz import plots
    from crowdscan.viz.data import count_series
    from crowdscan.viz.figures import detection_count_figure
    from crowdscan.viz.report import ReportFigure

    figs: list[ReportFigure] = []

    def add(key: str, title: str, caption: str, fig: Any) -> None:
        figs.append(ReportFigure.from_figure(key, title, caption, fig))

    for r in runs:
        s = r.snapshot
        tag = f"{r.preset} ({r.mode})"
        if s is not None:
            add(f"scene-{r.preset}", f"Scene — {tag}",
                f"[C] Fig. 15: static returns (grey) and moving returns (orange) of the frame at "
                f"t = {s.time - r.truth.time[0]:.1f} s, the scanners (triangles, with their "
                "field-of-view edges), every confirmed trajectory of the run coloured by id, "
                "and the true paths (thick grey).",
                plots.plot_scene(background=s.returns[s.static], foreground=s.foreground,
                                 scanners=r.scanners, tracks=r.tracks, truth=r.truth,
                                 title=f"Scene — {r.preset}"))
        if s is not None and s.accumulation is not None:
            img, den, ext = s.accumulation
            add("accumulation", "Accumulated image and Parzen density",
                "[C] Fig. 7–9: foreground points accumulated over the sliding window (left; the "
                "current frame in orange) and their Parzen density (right) in a 1.5 × 1.5 m window "
                "around a stance foot; red stars are newly appeared maxima (the tracker's "
                "measurements), white circles persisting maxima.",
                plots.plot_accumulation(image=img, density=den, extent=ext,
                                        maxima=s.detections_xy, new=s.detections_new,
                                        foreground=s.foreground))
        if s is not None:
            add(f"static-{r.preset}", f"Static and dynamic returns — {tag}",
                "[R] Fig. 2: the returns of one frame split by the background model into static "
                "(grey) and dynamic (red).",
                plots.plot_static_dynamic(xy=s.returns, static=s.static, scanners=r.scanners))
        if s is not None and s.occupancy is not None:
            prob, ang, edges, _scan_ranges = s.occupancy
            add("occupancy", f"Polar occupancy grid — {r.scanners[0].name}",
                f"[R] Fig. 1: the adaptive polar occupancy grid of scanner {r.scanners[0].name} "
                "(run alongside the pipeline for this figure) in the scanner's frame: "
                "p(occupied) per beam and range bin (display pooled to 20 cm); the black mark in "
                "the colour bar is the static threshold 0.999.",
                plots.plot_occupancy_grid(probability=prob, angles=ang, range_edges=edges))
        if s is not None and s.segments:
            add("segments", "Fuzzy segments",
                "[R] Fig. 6: every node of the split tree of one scan of scanner "
                f"{r.scanners[0].name}, drawn as the PCA ellipse of its returns and labelled "
                "with its probability P(p_i) (eq. 20); nested ellipses are parents.",
                plots.plot_segments(s.segments, returns=s.segment_returns,
                                    scanners=r.scanners[:1]))
        if s is not None and r.mode == "bodies":
            add("objects", "Fused objects",
                "[R] Fig. 8: the extended objects fused from both scanners (ellipses labelled "
                "with P(a, b), eq. 23), the dynamic returns coloured by scanner, the true "
                "positions as crosses.",
                plots.plot_objects(s.objects, points=s.foreground,
                                   point_scanner=s.foreground_scanner, scanners=r.scanners,
                                   truth=s.truth_xy))
        if r.count_delta:
            first = r.scanners[0].name
            series = {k: v for k, v in r.count_delta.items()
                      if k.endswith(f" {first}") or k == "fuzzy fused"}
            add("count-error", "Count error over scans",
                f"[R] Fig. 5: Δn = estimated − true number of people for every scan of {first} "
                "with the fuzzy count n_ped(root) and with threshold segmentation "
                "(d_max = 0.25 m), and for the fused count of each frame; truth = people with "
                f"at least {r.counting.get('min_hits', 5)} returns from that scanner (from all "
                "scanners for fused), as `crowdscan evaluate-count` judges it.",
                plots.plot_count_error(series))
        if r.detection_per_frame:
            add("detections-count", "True vs. detected people",
                f"[C] Fig. 11: on ground-truth frames sampled every {r.every}: the true "
                "number of people (situation I: at least one return), the maxima in the frame, "
                "and the people with a maximum within 0.15 m of a foot.",
                detection_count_figure(r.detection_per_frame, r.detection_times,
                                       float(r.truth.time[0])))
        after = r.truth.select(r.truth.time >= r.truth.time[0] + r.learn_time)
        frames, true, est, cor = count_series(r.tracks, after, every=r.every)
        sample_t = after.times[frames] - r.truth.time[0]
        add(f"tracks-count-{r.preset}", f"True vs. tracked people — {tag}",
            f"[C] Fig. 20: on ground-truth frames sampled every {r.every} (from the "
            f"start of evaluation): the true number of people, the confirmed tracks, "
            "and the people matched one-to-one to a track within 0.5 m.",
            plots.plot_count_comparison(sample_t, true, est, correct=cor, what="people",
                                        estimated_label="confirmed tracks", xlabel="time [s]",
                                        title=f"True vs. tracked people — {r.preset}"))
        add(f"timings-{r.preset}", f"Cost per frame — {tag}",
            "Mean wall time per frame of each pipeline stage on this machine.",
            plots.plot_timings(r.timings_ms, title=f"Cost per frame — {r.preset}"))
    return figs


def _report_tables(runs: list[RunResult], wall_s: float
                   ) -> tuple[dict[str, object], dict[str, object], dict[str, object]]:
    """Metrics, run details and timings: one column per run."""
    per_run_m: list[dict[str, object]] = []
    per_run_d: list[dict[str, object]] = []
    for r in runs:
        m = r.metrics
        met: dict[str, object] = {}
        det: dict[str, object] = {
            "mode": r.mode,
            "simulated": f"{r.duration:g} s, {len(r.scanners)} scanners",
            "people": f"{r.people} (up to {r.peak} at once)",
            "frames": r.frames,
            "evaluated from": f"t = {r.learn_time:g} s (after background learning "
                              "and the detector's warm-up)",
            "simulation (incl. writing)": f"{r.simulate_s:.1f} s",
            "pipeline wall time": f"{r.pipeline_s:.1f} s",
            "evaluation": f"{r.evaluate_s:.1f} s",
            "real-time factor": f"{r.realtime_factor:.2f}×",
            "folder": str(r.folder),
        }
        for key, label in (("mota", "MOTA"), ("motp", "MOTP [m]"), ("idf1", "IDF1"),
                           ("id_switches", "ID switches"), ("false_positives", "FP"),
                           ("misses", "FN"), ("precision", "precision"), ("recall", "recall"),
                           ("mostly_tracked", "mostly tracked"),
                           ("partially_tracked", "partially tracked"),
                           ("mostly_lost", "mostly lost"), ("trajectories", "trajectories"),
                           ("successful", "successful trajectories"),
                           ("success_ratio", "[C] success ratio")):
            v = m.get(key)
            met[label] = math.nan if v is None else v
        for cls, n in (m.get("failures") or {}).items():
            met[f"failures: {cls}"] = n
        if r.detection:
            for sit in ("I", "II"):
                st = r.detection.get("situation", {}).get(sit, {})
                for stat in ("mean", "min", "max"):
                    v = st.get(f"ratio_{stat}")
                    if v is not None:
                        met[f"[C] detection ratio {sit} ({stat})"] = v
            fa = r.detection.get("first_appearance", {})
            for k, n in (fa.get("detected_within") or {}).items():
                met[f"appearing people detected within {k} frames"] = (
                    f"{n} of {fa.get('persons', 0)}")
        for method in ("fuzzy", "threshold 0.25 m"):
            for name, st in (r.counting.get(method) or {}).items():
                met[f"mean |Δn| {method} {name}"] = st["mean_abs"]
                met[f"var Δn {method} {name}"] = st["var"]
        met["real-time factor"] = r.realtime_factor
        per_run_m.append(met)
        per_run_d.append(det)

    def columns(dicts: list[dict[str, object]]) -> dict[str, object]:
        keys = list(dict.fromkeys(k for d in dicts for k in d))
        return {k: [d.get(k) for d in dicts] for k in keys}

    metrics = columns(per_run_m)
    details = columns(per_run_d)
    details["demo wall time"] = [f"{wall_s:.1f} s"] + [None] * (len(runs) - 1)
    timings = columns([dict(r.timings_ms) for r in runs])
    return metrics, details, timings


def run_demo(out_dir: str | Path, params: DemoParams | None = None,
             progress: Progress | None = None) -> DemoResult:
    """Simulate, track, evaluate and write ``out_dir/report.html``.

    Parameters
    ----------
    out_dir : path-like
        Output folder (created; existing files of a previous demo are replaced).
    params : DemoParams, optional
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    DemoResult

    Raises
    ------
    InputError
        Unwritable output folder, a duration shorter than the learning time.
    ConfigError
        Unknown preset, bad parameters.
    """
    from crowdscan.viz.animate import AnimationParams, ScanAnimation
    from crowdscan.viz.report import write_report

    p = params or DemoParams()
    t0 = time.perf_counter()
    out = ensure_dir(out_dir)
    runs = [_run(p.preset, p.duration, p.seed, out / p.preset, p, progress,
                 side_occupancy=True)]
    if runs[0].mode == "legs" and p.extra_duration > 0:
        runs.append(_run("lab", p.extra_duration, p.seed, out / "lab", p, progress,
                         side_occupancy=False))
    if progress is not None:
        progress("figures", 0, 0)
    figs = _figures(runs, p)
    main = runs[0]
    if progress is not None:
        progress("animation", 0, 0)
    anim = ScanAnimation(np.array(main.anim_times), main.anim_points, main.tracks,
                         scanners=main.scanners,
                         background=(main.snapshot.returns[main.snapshot.static]
                                     if main.snapshot is not None else None),
                         truth=main.truth,
                         params=AnimationParams(max_frames=p.gif_frames, fps=10, size=7.0,
                                                dpi=75))
    gif = anim.write_gif(out / "animation.gif")
    wall = time.perf_counter() - t0
    metrics, details, timings = _report_tables(runs, wall)
    config = "\n".join(f"# ---- {r.preset} ({r.mode}) ----\n{r.config_toml}" for r in runs)
    m = main.metrics
    summary = (f"{main.preset} preset, {main.duration:g} s simulated: {main.people} people "
               f"(up to {main.peak} at once) seen by {len(main.scanners)} scanners, "
               f"{main.frames} frames; MOTA {_pct(m.get('mota'))}, IDF1 {_pct(m.get('idf1'))}, "
               f"[C] success ratio {_pct(m.get('success_ratio'))}; the pipeline ran at "
               f"{main.realtime_factor:.1f}× real time.")
    report = out / "report.html"
    write_report(report, title=f"crowdscan demo — {main.preset} ({main.mode})",
                 summary=summary, metrics=metrics, figures=figs, animation=gif,
                 timings=timings, config_toml=config, details=details,
                 columns=[f"{r.preset} ({r.mode})" for r in runs])
    return DemoResult(out, report, runs, time.perf_counter() - t0)
