"""The demo's runs: one preset simulated, tracked and evaluated (``crowdscan demo``, steps 1–3).

What one run does, in order (every file lands under its folder):

1. **Simulate** the preset (default ``hall``: [C]'s 30 × 30 m floor, 4
   scanners at leg height, people replayed from real trajectories) with
   :func:`crowdscan.app.simulate` into ``<preset>/recording/``
   (``recording.mcap``, ``scanners.toml``, ``gt.csv``, …).
2. **Track** the written recording with :func:`crowdscan.app.track` (the mode
   follows the preset's mounting height: ``legs`` or ``bodies``) into
   ``<preset>/results/`` — ``tracks.csv``, ``counts.csv``, ``config.toml``,
   ``timings.json``, ``detections.csv`` (legs); in bodies mode the ``fused``
   rows of ``counts.csv`` are [R]'s fused count (``fused_count="fusion"``),
   which the count evaluation judges.  What the figures need of single steps
   (a snapshot frame, the animation's frames, the threshold baseline's counts,
   a side occupancy model) an observer of that one loop keeps.  The offline
   stage runs after it (:mod:`crowdscan.tracking.offline`, unless
   ``DemoParams.causal``): ``tracks.csv`` holds its trajectories,
   ``tracks_causal.csv`` the causal tracker's, both evaluated.
3. **Evaluate** against the simulator's ground truth
   (:func:`~crowdscan.evaluation.tracking.evaluate_tracking`; in legs mode
   [C]'s detection measures, in bodies mode [R]'s count errors of fuzzy and
   threshold segmentation) into ``metrics.json``.  Ground-truth frames before
   the background model is ready and the detector's first second are left
   out.  The background starts as ``crowdscan track``'s does by default —
   learned from the whole recording first, so evaluation starts after the
   detector's first second — or (``learn_from_empty``) from the simulator's
   ``background.mcap`` (the empty scene, as a user records it before the
   doors open; ``track --learn``).
4. **Analyse** the tracks in the preset's default zones and lines
   (:mod:`crowdscan.analytics.presets`, written as ``<preset>/zones.toml``)
   with :func:`crowdscan.app.analyze.analyze`, against the ground truth, from
   the same start, into ``<preset>/analytics/``.

:class:`RunResult` carries what the report (:mod:`crowdscan.app.demo_report`)
draws and tabulates.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from crowdscan.analytics.presets import preset_zones
from crowdscan.app.analyze import AnalyzeSummary, analyze
from crowdscan.app.common import Progress, tell
from crowdscan.app.recordings import simulate
from crowdscan.app.tracking import track
from crowdscan.config import Config
from crowdscan.errors import InputError
from crowdscan.evaluation.counting import CountEvalParams, evaluate_counts
from crowdscan.evaluation.detection import DetectionEvalParams, evaluate_detection
from crowdscan.evaluation.tracking import Hypotheses, evaluate_tracking
from crowdscan.io.atomic import atomic_write, ensure_dir
from crowdscan.io.detections import DetectionTable
from crowdscan.io.groundtruth import GroundTruthTable
from crowdscan.io.results import CountTable, TrackTable, read_counts_csv, read_tracks_csv
from crowdscan.params import check
from crowdscan.pipeline import Pipeline
from crowdscan.segmentation.threshold import ThresholdParams, segment_scan_threshold
from crowdscan.tomlio import dumps_toml
from crowdscan.types import NS_PER_S, Detections, FloatArray, Scanner, StepResult
from crowdscan.viz.animate import pick_frames
from crowdscan.viz.data import Trajectories, trajectories_from_tracks, trajectories_from_truth
from crowdscan.viz.snapshot import SideOccupancy, Snapshot, masks_from_points, snapshot

WARMUP = 1.0
"""Seconds after the background's learning time before evaluation starts (detector window)."""

BASELINE = ThresholdParams(d_max=0.25)
"""The threshold segmentation the fuzzy count is compared with ([R] Table 1's 0.25 m)."""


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
        ``[background.reference] learn_time`` of the runs, seconds; 0 (default)
        keeps the configured default (10 s).
    learn_from_empty : bool
        Learn the reference background from the simulator's ``background.mcap``
        (``crowdscan track --learn``); False (default) is ``crowdscan track``'s
        default: the first pass over the whole recording, which takes people
        standing still through the whole run for background.
    causal : bool
        Track causally only, as ``crowdscan track --causal`` (default False:
        the offline stage runs too, and the report sets the two side by side).
    """

    preset: str = "hall"
    duration: float = 40.0
    seed: int = 1
    extra_duration: float = 30.0
    gif_frames: int = 120
    snapshot: float = 0.6
    every: int = 0
    learn_time: float = 0.0
    learn_from_empty: bool = False
    causal: bool = False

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
    tracks: Trajectories
    truth: Trajectories
    gt: GroundTruthTable
    snapshot: Snapshot | None
    anim_times: list[float]
    anim_points: list[FloatArray]
    count_delta: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    counting: dict[str, Any] = field(default_factory=dict)
    every: int = 15
    detection_per_frame: list[dict[str, Any]] = field(default_factory=list)
    detection_times: FloatArray = field(default_factory=lambda: np.zeros(0))
    analytics: AnalyzeSummary | None = None
    causal_metrics: dict[str, Any] | None = None
    offline_s: float = 0.0

    @property
    def realtime_factor(self) -> float:
        """Recording seconds processed per wall-clock second of the pipeline."""
        return self.duration / self.pipeline_s if self.pipeline_s > 0 else math.inf


def pct(value: object) -> str:
    """A fraction as a percentage with one decimal, ``n/a`` when there is none."""
    if isinstance(value, int | float) and math.isfinite(float(value)):
        return f"{100 * float(value):.1f} %"
    return "n/a"


# ---------------------------------------------------------------------------- one run
@dataclass(frozen=True)
class _Schedule:
    """When a run evaluates, animates and takes its snapshot (seconds, recording clock)."""

    learn: float
    eval_start: float
    snap_time: float
    anim_pick: frozenset[int]
    every: int

    @staticmethod
    def of(gt: GroundTruthTable, n_frames: int, duration: float, learn: float,
           params: DemoParams) -> _Schedule:
        t_start = gt.time[0] if len(gt) else 0.0
        # the animation shows the tracked part: from a second after evaluation starts
        # (tracks need a few steps to be confirmed once the background is learnt)
        period = duration / max(n_frames, 1)
        first_anim = min(int((learn + 2 * WARMUP) / period), max(n_frames - 1, 0))
        anim_pick = frozenset(
            (first_anim + pick_frames(n_frames - first_anim, params.gif_frames)).tolist())
        # evaluation starts once the background is learnt and the detector window is full
        eval_start = t_start + learn + WARMUP
        snap_time = eval_start + params.snapshot * max(duration - learn - WARMUP, 0.0)
        return _Schedule(learn, eval_start, snap_time, anim_pick,
                         params.every or max(1, round(0.5 / period)))


class _Observer:
    """What the demo keeps of the steps of :func:`crowdscan.app.track`'s one loop."""

    def __init__(self, schedule: _Schedule, gt: GroundTruthTable, *, side_occupancy: bool,
                 progress: Progress | None, stage: str, n_frames: int) -> None:
        self.schedule = schedule
        self.gt = gt
        self.side_occupancy = side_occupancy
        self.side: SideOccupancy | None = None
        self.progress, self.stage, self.n_frames = progress, stage, n_frames
        self.frame_times: list[float] = []
        self.detections: list[Detections] = []
        self.baseline: list[CountTable] = []
        self.anim_times: list[float] = []
        self.anim_points: list[FloatArray] = []
        self.snapshot: Snapshot | None = None

    def __call__(self, pipe: Pipeline, res: StepResult) -> None:
        frame = res.frame
        k = len(self.frame_times)
        self.frame_times.append(frame.time)
        if pipe.mode == "legs":
            self.detections.append(res.detections)
        else:
            self._baseline(pipe, res)
        if self.side_occupancy and self.side is None:
            self.side = SideOccupancy.first_scanner(pipe)
        if self.side is not None:
            self.side.feed(frame)
        if k in self.schedule.anim_pick:
            self.anim_times.append(frame.time)
            self.anim_points.append(np.array(res.points.xy))
        # the single-frame figures: the first frame after snap_time (legs: with a new
        # stance foot, so that Fig. 9's newly appeared maxima are there to see)
        if self.snapshot is None and frame.time >= self.schedule.snap_time and (
                pipe.mode != "legs" or bool(res.detections.new.any())):
            self.snapshot = snapshot(frame, res, pipe, self.gt,
                                     self.side.model if self.side is not None else None)
        tell(self.progress, self.stage, k + 1, self.n_frames)

    def _baseline(self, pipe: Pipeline, res: StepResult) -> None:
        """Each scan's threshold-segmentation count, on the step's own foreground."""
        index = pipe.scanner_index
        masks = masks_from_points(res.frame, res.points, index)
        for scan, mask in zip(res.frame.scans, masks, strict=True):
            seg = segment_scan_threshold(scan, BASELINE, mask, index[scan.scanner.name])
            self.baseline.append(CountTable(np.array([scan.stamp_ns]), (scan.scanner.name,),
                                            np.array([float(seg.count)])))


def _config(mode: str, params: DemoParams, seed: int) -> Config:
    config = Config().with_pipeline(mode=mode, seed=seed)
    if params.causal:
        config = config.with_section("offline", enabled=False)
    if params.learn_time > 0:
        config = config.replace(reference=dataclasses.replace(config.reference,
                                                              learn_time=params.learn_time))
    return config


def _check_duration(preset: str, duration: float) -> None:
    # either start judges the first frame: only the detector's warm-up is not evaluated
    if duration <= WARMUP + 1.0:
        raise InputError(f"demo: the {preset} run of {duration:g} s is too short: "
                         f"evaluation starts after the detector's warm-up of {WARMUP:g} s; "
                         f"use a duration above {WARMUP + 1:g} s")


@dataclass
class _Evaluation:
    """The metrics of one run (``metrics.json``) and the series the figures draw."""

    metrics: dict[str, Any]
    causal: dict[str, Any] | None = None
    detection: dict[str, Any] | None = None
    detection_per_frame: list[dict[str, Any]] = field(default_factory=list)
    detection_times: FloatArray = field(default_factory=lambda: np.zeros(0))
    counting: dict[str, Any] = field(default_factory=dict)
    count_delta: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)


def _evaluate_detection(ev: _Evaluation, seen: _Observer, gt_eval: GroundTruthTable,
                        scanners: tuple[Scanner, ...]) -> None:
    """[C]'s detection measures of the legs run's in-memory detections."""
    table = DetectionTable.from_detections(
        [d for d in seen.detections if d.stamp_ns / NS_PER_S >= float(gt_eval.time[0]) - 1e-4])
    scanners_xy = np.array([[s.pose.x, s.pose.y] for s in scanners])
    report = evaluate_detection(table, gt_eval, DetectionEvalParams(every=seen.schedule.every,
                                                                    start=0.0),
                                scanners_xy=scanners_xy)
    ev.detection = {k: v for k, v in report.as_dict().items() if k != "per_frame"}
    ev.detection_per_frame = report.per_frame
    ev.detection_times = table.time


def _evaluate_counts(ev: _Evaluation, fuzzy: CountTable, seen: _Observer,
                     gt: GroundTruthTable) -> None:
    """[R] Table 1's count errors of the fuzzy counts (counts.csv) and the threshold baseline."""
    t_start = gt.time[0] if len(gt) else 0.0
    eval_start = seen.schedule.eval_start
    cp = CountEvalParams(start=eval_start - t_start)
    for method, table_c in (("fuzzy", fuzzy), ("threshold 0.25 m",
                                               CountTable.concat(seen.baseline))):
        rep_c = evaluate_counts(table_c, gt, cp)
        ev.counting[method] = {name: st.as_dict() for name, st in rep_c.stats.items()}
        names = np.array(table_c.scanner, dtype=object)
        for name, err in rep_c.errors.items():
            sel = np.flatnonzero((names == name) & (table_c.time >= eval_start))
            ev.count_delta[f"{method} {name}"] = (table_c.time[sel] - t_start,
                                                  np.asarray(err, np.float64))
    ev.counting["min_hits"] = cp.min_hits


def _evaluate(res_dir: Path, config: Config, seen: _Observer, gt: GroundTruthTable,
              scanners: tuple[Scanner, ...]) -> tuple[_Evaluation, Trajectories]:
    """Evaluate the results folder against the ground truth; write ``metrics.json``."""
    gt_eval = gt.select(np.flatnonzero(gt.time >= seen.schedule.eval_start))
    frame_times = np.asarray(seen.frame_times)

    def judge(name: str) -> tuple[dict[str, Any], TrackTable]:
        table = read_tracks_csv(res_dir / name)
        hyp = Hypotheses(table.time, table.track_id, table.x, table.y)
        return evaluate_tracking(hyp, gt_eval, config.evaluation, frame_times).as_dict(), table

    metrics, track_table = judge("tracks.csv")
    ev = _Evaluation(metrics)
    if config.offline.enabled:
        ev.causal = judge("tracks_causal.csv")[0]
    if config.pipeline.mode == "legs":
        _evaluate_detection(ev, seen, gt_eval, scanners)
    else:
        _evaluate_counts(ev, read_counts_csv(res_dir / "counts.csv"), seen, gt)
    out: dict[str, Any] = {"tracking": ev.metrics, "detection": ev.detection,
                           "counting": ev.counting,
                           "evaluated_from": float(seen.schedule.eval_start)}
    if ev.causal is not None:
        out["tracking_causal"] = ev.causal
    atomic_write(res_dir / "metrics.json", json.dumps(out, indent=2) + "\n")
    return ev, trajectories_from_tracks(track_table)


def run_preset(preset: str, duration: float, seed: int, folder: Path, params: DemoParams,
               progress: Progress | None, *, side_occupancy: bool) -> RunResult:
    """Simulate ``preset`` into ``folder/recording``; track, evaluate it into ``folder/results``."""
    _check_duration(preset, duration)
    t0 = time.perf_counter()
    tell(progress, f"simulate {preset}", 0, 0)
    rec_dir = ensure_dir(folder / "recording")
    sim = simulate(preset, rec_dir, duration=duration, seed=seed,
                   progress=lambda _, d, t: tell(progress, f"simulate {preset}", d, t)
                   ).simulation
    simulate_s = time.perf_counter() - t0

    config = _config(sim.mode, params, seed)
    from_empty = params.learn_from_empty and config.pipeline.background == "reference"
    learn = 0.0      # from the empty scene or the first pass: the first frame is judged
    schedule = _Schedule.of(sim.gt, len(sim.frames), duration, learn, params)
    seen = _Observer(schedule, sim.gt, side_occupancy=side_occupancy, progress=progress,
                     stage=f"track {preset}", n_frames=len(sim.frames))
    res_dir = folder / "results"
    run = track(config, rec_dir / "recording.mcap", res_dir,
                scanners_toml=rec_dir / "scanners.toml",
                learn=rec_dir / "background.mcap" if from_empty else None,
                detections=sim.mode == "legs", fused_count="fusion", timings=True,
                observers=[seen], keep_causal=True)
    if seen.snapshot is None and seen.frame_times:
        raise InputError(f"demo: no frame of the {preset} run after the background's learning "
                         f"time ({learn:g} s) had a detection to show; use a longer duration")

    t1 = time.perf_counter()
    tell(progress, f"evaluate {preset}", 0, 0)
    ev, tracks = _evaluate(res_dir, config, seen, sim.gt, run.scanners)
    evaluate_s = time.perf_counter() - t1

    tell(progress, f"analyze {preset}", 0, 0)
    floor = sim.scene.floor
    zones = preset_zones(preset, (floor.xmin, floor.xmax, floor.ymin, floor.ymax))
    atomic_write(folder / "zones.toml", dumps_toml(zones.to_dict()))
    gt_start = float(sim.gt.time[0]) if len(sim.gt) else 0.0
    frame0 = seen.frame_times[0] if seen.frame_times else gt_start
    analysis = analyze(res_dir, zones, folder / "analytics", gt=rec_dir / "gt.csv",
                       start=max(0.0, seen.schedule.eval_start - frame0),
                       scanners=run.scanners)

    gt = sim.gt
    _, per_time = np.unique(gt.time, return_counts=True)
    return RunResult(
        preset=preset, mode=sim.mode, duration=duration, folder=folder,
        scanners=run.scanners, frames=run.frames, people=int(np.unique(gt.person_id).size),
        peak=int(per_time.max()) if per_time.size else 0, pipeline_s=run.pipeline_s,
        simulate_s=simulate_s, evaluate_s=evaluate_s, learn_time=learn + WARMUP,
        timings_ms=run.timings_ms, metrics=ev.metrics, detection=ev.detection,
        config_toml=dumps_toml(config.to_dict()), tracks=tracks,
        truth=trajectories_from_truth(gt), gt=gt, snapshot=seen.snapshot,
        anim_times=seen.anim_times, anim_points=seen.anim_points,
        count_delta=ev.count_delta, counting=ev.counting,
        detection_per_frame=ev.detection_per_frame, every=schedule.every,
        detection_times=ev.detection_times, analytics=analysis, causal_metrics=ev.causal,
        offline_s=run.offline.seconds if run.offline is not None else 0.0)
