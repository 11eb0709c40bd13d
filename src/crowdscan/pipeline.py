"""The pipeline: frames → background → world points → detector → tracker, streaming.

One :class:`Pipeline` holds all per-recording state (background models,
accumulator, tracks) and nothing else: memory does not grow with the length
of a recording.  :meth:`Pipeline.step` takes one frame (live scanners or a
file alike) and returns a :class:`~crowdscan.types.StepResult`;
:meth:`Pipeline.run` is a loop over it.

The pipeline is wired from three stages that the commands share:

- :class:`ForegroundStage` — the background model and the frame's world
  points (``crowdscan foreground`` and ``detect`` run it without the range
  margin);
- :class:`LegsDetector` — [C]'s accumulated distribution or the clustering
  baseline (``crowdscan detect``);
- :class:`BodiesDetector` — segment every scan (fuzzy or threshold), fuse the
  frame's segmentations (``crowdscan count`` segments every scan as it
  arrives and fuses every frame with it).

Modes
-----
``legs`` ([C]): foreground returns of every scan → world points →
:class:`LegsDetector` (stance-foot maxima, ``new`` flags) →
:class:`~crowdscan.tracking.tracker.Tracker` with the accumulator's region
coherency as ``Z_coherency``.

``bodies`` ([R]): foreground returns of each scan → segmentation per scanner
(per-scanner people count) → fusion of all scanners into extended objects
(fused count) → detections with existence ``P(a, b)`` → tracker
(``Z_coherency`` = 1).

Background
----------
:meth:`Pipeline.step` learns the background from the stream (live
scanners: output from ``[background.reference] bootstrap_time`` = 1 s on);
:meth:`Pipeline.prepare` learns it first from the whole recording (files:
output from the first frame).

Time
----
Frame stamps should increase.  A frame whose stamp is not after the previous
frame's (duplicate or backward) is handled so that nothing is corrupted: a
step back by at most ``tracker.motion.backward_tolerance`` (or a duplicate) is
**skipped** — the result holds no detections and the current tracks; a
bigger step back **restarts** the stateful stages (a new accumulator, the
tracker reset, ids keep counting up; the background models are kept: the
scene did not change).  A step forward by any amount is fine (the tracker
coasts and then deletes, see :mod:`crowdscan.tracking.tracker`).

Timings
-------
``StepResult.timings`` holds seconds per stage: ``background``, ``points``,
``detect`` (legs: accumulation; bodies: ``segment`` + ``fuse``) and ``track``.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from crowdscan.background import (
    BackgroundModel,
    NoBackground,
    OccupancyParams,
    ReferenceBackground,
    ReferenceParams,
    WorldGridParams,
    learn_whole,
    make_background,
)
from crowdscan.config import Config
from crowdscan.errors import InputError
from crowdscan.fusion import FusionResult, fuse, objects_to_detections, segments_to_detections
from crowdscan.legs import Accumulator, cluster_points
from crowdscan.legs.segments import detect_people
from crowdscan.segmentation import ScanSegmentation, segment_scan, segment_scan_threshold
from crowdscan.tracking.association import AssociationStrategy, IndependentMAP
from crowdscan.tracking.likelihood import Coherency, covered_area
from crowdscan.tracking.rbmcdaf import RBMCDAF
from crowdscan.tracking.tracker import Tracker
from crowdscan.types import (
    NS_PER_S,
    BoolArray,
    DetectionKind,
    Detections,
    FloatArray,
    Frame,
    IntArray,
    Points,
    Scan,
    Scanner,
    StepResult,
)
from crowdscan.worldpoints import FrameLayout, world_points


class _HasFrames(Protocol):
    def frames(self) -> Iterable[Frame]: ...


def make_association(config: Config) -> AssociationStrategy:
    """The association strategy named by ``config.pipeline.association``."""
    if config.pipeline.association == "rbmcdaf":
        return RBMCDAF(config.rbmcdaf, config.graph,
                       np.random.default_rng(config.pipeline.seed))
    return IndependentMAP()


def configured_background(config: Config, scanners: Sequence[Scanner]) -> BackgroundModel:
    """The background model ``config.pipeline.background`` names, with its parameters."""
    bg = config.pipeline.background
    params: ReferenceParams | OccupancyParams | WorldGridParams = (
        config.reference if bg == "reference" else config.world if bg == "world"
        else config.occupancy)
    return make_background(bg, scanners, params)


# ------------------------------------------------------------------ foreground
@dataclass(frozen=True, eq=False)
class FrameForeground:
    """The foreground of one frame's scans.

    Parameters
    ----------
    masks : list of (n_beams,) bool ndarray
        Per scan of the frame, True for a dynamic return.
    ranges, mask : (N,) ndarray or None
        The scans' ranges concatenated and their foreground, when the
        background judged the whole frame in one pass (``masks`` are then
        views of ``mask``); ``None`` otherwise.
    """

    masks: list[BoolArray]
    ranges: FloatArray | None = None
    mask: BoolArray | None = None


class ForegroundStage:
    """The background model of a recording's scanners and each frame's world points.

    Parameters
    ----------
    config : Config
        ``[pipeline] background`` and its ``[background.<method>]`` table.
    scanners : sequence of Scanner
    range_margin : float
        Foreground returns farther than ``range_max − range_margin`` are
        dropped (metres; 0 = none).  The tracking pipeline passes
        ``config.pipeline.range_margin``; ``crowdscan foreground`` and
        ``detect`` pass 0 (they write the background model's foreground as
        it is).

    Attributes
    ----------
    model : BackgroundModel
        The background (for ``learn_from_recording``, ``ready``).
    """

    def __init__(self, config: Config, scanners: Sequence[Scanner],
                 range_margin: float = 0.0) -> None:
        self.scanners = tuple(scanners)
        self.scanner_index = {s.name: i for i, s in enumerate(self.scanners)}
        self.model = configured_background(config, self.scanners)
        self.reference = config.reference
        self.range_margin = range_margin
        # the scanners of the latest frame judged in one pass, and per beam their
        # range_max − range_margin
        self._layout = FrameLayout((), self.scanner_index)
        self._limits = np.zeros(0)

    def prepare(self, scans: Iterable[Scan]) -> None:
        """The first pass over a whole recording's scans (:func:`background.learn_whole`).

        Then :meth:`judge` judges the first frame already.  Without it the
        background learns from the stream (``[background.reference]
        bootstrap_time``, the grid's ``learn_time``).
        """
        learn_whole(self.model, scans, self.reference)

    def judge(self, scans: Sequence[Scan]) -> FrameForeground:
        """The foreground of each scan, less the returns within the range margin of the limit."""
        margin = self.range_margin
        bg = self.model
        whole = bg.foreground_frame(scans) if isinstance(bg, ReferenceBackground) else None
        if whole is None:
            masks = [bg.foreground(scan) for scan in scans]
            if margin > 0:
                # returns at the edge of the range flicker in and out: not people
                masks = [m & (scan.ranges < scan.scanner.range_max - margin)
                         for m, scan in zip(masks, scans, strict=True)]
            return FrameForeground(masks)
        # all scans at once (the same tests beam by beam): one call each, not one per scan
        ranges, fg, parts = whole
        scanners = tuple(scan.scanner for scan in scans)
        if scanners != self._layout.scanners:
            self._layout = FrameLayout(scanners, self.scanner_index)
            self._limits = np.concatenate([np.full(s.n_beams, s.range_max - margin)
                                           for s in scanners])
        if margin > 0:
            fg &= ranges < self._limits
        return FrameForeground([fg[part] for part in parts], ranges, fg)

    def every_point(self, frame: Frame, foreground: FrameForeground
                    ) -> tuple[Points, BoolArray]:
        """Every valid return of the frame in the world frame, and which are background.

        For the segments detector on a background (``world``): a leg is judged
        beside the returns around it, the wall behind it too (removing the wall
        first would leave its unlearnt pieces standing free, like legs).
        """
        finite = [np.isfinite(scan.ranges) for scan in frame.scans]
        points = world_points(frame, finite, self.scanner_index)
        static = [~m[f] for m, f in zip(foreground.masks, finite, strict=True)]
        return points, np.concatenate(static) if static else np.zeros(0, bool)

    def points(self, frame: Frame, foreground: FrameForeground) -> Points:
        """The frame's foreground returns in the world frame."""
        if foreground.ranges is None or foreground.mask is None:
            return world_points(frame, foreground.masks, self.scanner_index)
        return self._layout.points(foreground.ranges, foreground.mask)


# ------------------------------------------------------------------ detectors
def rate_weights(scanners: Sequence[Scanner]) -> IntArray | None:
    """How many times each scanner's returns count in the accumulated window.

    Frames follow the fastest scanner (:mod:`crowdscan.io.frames`), so a
    scanner ``k`` times slower is in one frame in ``k`` and a foot it alone
    sees piles up ``k`` times fewer points per frame: at 12 Hz beside a 47 Hz
    scanner a foot hit once per scan has density 0.25, below every
    ``min_density`` meant for "one return per scan".  Counting each of its
    returns ``round(scan_time / fastest scan_time)`` times makes the density
    *returns per scan* of whichever scanner saw the foot.  None (no weights)
    when all scanners have one rate, or when a scanner's ``scan_time`` is
    unknown (0).
    """
    period = np.array([s.scan_time for s in scanners], np.float64)
    if period.size < 2 or not (period > 0).all():
        return None
    w: IntArray = np.maximum(1, np.rint(period / period.min())).astype(np.int64)
    return None if (w == 1).all() else w


class LegsDetector:
    """Legs mode's detector: [C]'s accumulated distribution or the clustering baseline.

    ``config.pipeline.detector`` chooses: ``accumulation`` (:class:`Accumulator`,
    whose region coherency feeds the tracker) or ``clustering``
    (:func:`~crowdscan.legs.cluster_points`, one detection per cluster, no
    coherency).
    """

    def __init__(self, config: Config, scanners: Sequence[Scanner] = ()) -> None:
        self.method = config.pipeline.detector
        self.params = config.accumulation
        self.clustering = config.clustering
        self.segments = config.segments
        self.accumulator = Accumulator(self.params)
        # the scanners' positions, for the segments' occlusion test
        self.origins = np.array([[s.pose.x, s.pose.y] for s in scanners]).reshape(-1, 2)
        self._index = {s.name: i for i, s in enumerate(scanners)}
        self.weights = rate_weights(scanners) if self.params.rate_weighted else None

    def step(self, points: Points, stamp_ns: int, frame: Frame | None = None,
             static: BoolArray | None = None) -> Detections:
        """The frame's detections (``frame``: its scans' poses, for a moving platform).

        ``static``: the segments detector given every return, which of them are
        background (:meth:`ForegroundStage.every_point`).
        """
        if self.method == "clustering":
            return cluster_points(points, stamp_ns, self.clustering)
        if self.method == "segments":
            if frame is not None:
                for scan in frame.scans:
                    pose = scan.scanner.pose
                    self.origins[self._index[scan.scanner.name]] = (pose.x, pose.y)
            return detect_people(points, self.origins, stamp_ns, self.segments, static)
        if self.weights is not None and len(points.xy):
            reps = self.weights[points.scanner_index]
            points = Points(points.xy.repeat(reps, axis=0), points.scanner_index.repeat(reps),
                            points.beam.repeat(reps))
        return self.accumulator.step(points, stamp_ns)

    def frame_step(self, stage: ForegroundStage, frame: Frame, foreground: FrameForeground,
                   points: Points) -> Detections:
        """:meth:`step` on the frame's foreground ``points``, or for the segments
        detector on a background that is not ``none`` (the world grid), on every
        return with the background's judgement (:meth:`ForegroundStage.every_point`)."""
        stamp = int(frame.stamp_ns)
        if self.method == "segments" and not isinstance(stage.model, NoBackground):
            every, static = stage.every_point(frame, foreground)
            return self.step(every, stamp, frame, static)
        return self.step(points, stamp, frame)

    @property
    def coherency(self) -> Coherency | None:
        """The accumulator's region coherency ([C] eq. 14), None for clustering."""
        return self.accumulator.coherency if self.method == "accumulation" else None

    def restart(self) -> None:
        """Forget the window (after a step back in time)."""
        self.accumulator = Accumulator(self.params)


class BodiesDetector:
    """Bodies mode's detector: segment every scan, fuse the frame's segmentations ([R] §5–6).

    ``config.pipeline.segmentation`` chooses [R]'s fuzzy split tree or the
    threshold baseline; :meth:`segment` records each scanner's latest count,
    :meth:`fuse` is [R] §6 over all scanners, :meth:`detections` what the
    tracker gets (``[pipeline] body_detections``).

    Attributes
    ----------
    scanner_counts : dict of str to (int, float)
        Per scanner topic, the stamp and people count of its latest scan.
    fused_count : float or None
        The fused count of the latest frame given to :meth:`detections`.
    """

    def __init__(self, config: Config, scanners: Sequence[Scanner]) -> None:
        self.config = config
        self.scanners = tuple(scanners)
        self.scanner_index = {s.name: i for i, s in enumerate(self.scanners)}
        self.scanner_counts: dict[str, tuple[int, float]] = {}
        self.fused_count: float | None = None

    def segmentation(self, scan: Scan, mask: BoolArray) -> ScanSegmentation:
        """The segments of the dynamic returns ``mask`` of one scan (no state changes)."""
        k = self.scanner_index[scan.scanner.name]
        if self.config.pipeline.segmentation == "threshold":
            return segment_scan_threshold(scan, self.config.threshold, mask, k)
        return segment_scan(scan, self.config.fuzzy, mask, k)

    def segment(self, scan: Scan, mask: BoolArray) -> ScanSegmentation:
        """:meth:`segmentation`, and the scan's count kept in :attr:`scanner_counts`."""
        seg = self.segmentation(scan, mask)
        self.scanner_counts[scan.scanner.name] = (scan.stamp_ns, float(seg.count))
        return seg

    def fuse(self, segmentations: Sequence[ScanSegmentation]) -> FusionResult:
        """[R] §6: the extended objects of one frame's segmentations."""
        return fuse(segmentations, self.scanners, self.config.fusion)

    def detections(self, segmentations: Sequence[ScanSegmentation], stamp_ns: int
                   ) -> Detections:
        """The tracker's measurements of one frame: fused objects or single-scanner segments."""
        p = self.config.pipeline
        if p.body_detections == "segments":
            self.fused_count = float(sum(s.count for s in segmentations))
            return segments_to_detections(segmentations, self.scanners, stamp_ns,
                                          min_probability=p.min_existence)
        result = self.fuse(segmentations)
        self.fused_count = float(result.count)
        return objects_to_detections(result, stamp_ns, min_probability=p.min_existence)


# ------------------------------------------------------------------ pipeline
class Pipeline:
    """Stream frames of one recording through every stage.

    Parameters
    ----------
    config : Config
    scanners : sequence of Scanner
        The recording's scanners with their world poses (at least one).
    association : AssociationStrategy, optional
        Overrides ``config.pipeline.association``.

    Attributes
    ----------
    scanner_counts : dict of str to (int, float)
        Bodies mode: per scanner topic, the stamp and people count of its
        latest scan ([R] §5.4); empty in legs mode.
    fused_count : float or None
        Bodies mode: [R]'s fused count of the latest frame (sum of object
        probabilities).
    """

    def __init__(self, config: Config, scanners: Sequence[Scanner],
                 association: AssociationStrategy | None = None) -> None:
        if not scanners:
            raise InputError("pipeline: the recording has no scanners")
        self.config = config
        self.scanners = tuple(scanners)
        self.scanner_index = {s.name: i for i, s in enumerate(self.scanners)}
        self.mode = config.pipeline.mode
        # the margin is for a fixed scanner's per-beam background (config.py)
        margin = 0.0 if config.pipeline.platform == "moving" else config.pipeline.range_margin
        self.foreground = ForegroundStage(config, self.scanners, margin)
        self.background = self.foreground.model
        self.area = covered_area(self.scanners, config.pipeline.coverage_range)
        self.tracker = Tracker(config.tracker, association or make_association(config),
                               area=self.area)
        self.legs = LegsDetector(config, self.scanners)
        self.bodies = BodiesDetector(config, self.scanners)
        self.restarts = 0
        self._last_ns: int | None = None

    @classmethod
    def from_config(cls, config: Config, scanners: Sequence[Scanner]) -> Pipeline:
        """The pipeline ``config`` describes, for these scanners."""
        return cls(config, scanners)

    def prepare(self, scans: Iterable[Scan]) -> None:
        """Learn the background from the whole recording's ``scans`` before the first step.

        What ``crowdscan track`` does on a file (``[pipeline] first_pass``):
        tracks and counts from the first frame.  A live stream skips it.
        """
        self.foreground.prepare(scans)

    @property
    def accumulator(self) -> Accumulator:
        """Legs mode's accumulator (its window, density and maxima)."""
        return self.legs.accumulator

    @property
    def scanner_counts(self) -> dict[str, tuple[int, float]]:
        """Bodies mode: per scanner topic, (stamp, people count) of its latest scan."""
        return self.bodies.scanner_counts

    @property
    def fused_count(self) -> float | None:
        """Bodies mode: the fused count of the latest frame."""
        return self.bodies.fused_count

    # ------------------------------------------------------------------ steps
    def step(self, frame: Frame) -> StepResult:
        """Process one frame: the detections and the confirmed tracks at its time."""
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        fg = self.foreground.judge(frame.scans)
        t1 = time.perf_counter()
        timings["background"] = t1 - t0
        points = self.foreground.points(frame, fg)
        t2 = time.perf_counter()
        timings["points"] = t2 - t1

        stamp = int(frame.stamp_ns)
        if self._last_ns is not None and stamp <= self._last_ns:
            back = self._last_ns - stamp
            if back <= self.config.tracker.motion.backward_tolerance * NS_PER_S:
                # a duplicate or a small step back: skip it, keep everything
                return StepResult(frame, points, Detections.empty(stamp, self._kind()),
                                  self.tracker.estimates(), float(len(self.tracker.estimates())),
                                  timings)
            self._restart()
        self._last_ns = stamp

        if self.mode == "legs":
            detections = self.legs.frame_step(self.foreground, frame, fg, points)
            t3 = time.perf_counter()
            timings["detect"] = t3 - t2
            tracks = self.tracker.step(detections, self.legs.coherency, points.xy)
        else:
            detections = self._bodies(frame, fg.masks, timings)
            t3 = time.perf_counter()
            tracks = self.tracker.step(detections, points=points.xy)
        timings["track"] = time.perf_counter() - t3
        return StepResult(frame, points, detections, tracks, float(len(tracks)), timings)

    def run(self, recording: _HasFrames | Iterable[Frame]) -> Iterator[StepResult]:
        """Every frame of ``recording`` (with ``frames()``, or an iterable) through :meth:`step`."""
        frames = recording.frames() if hasattr(recording, "frames") else recording
        for frame in frames:
            yield self.step(frame)

    # --------------------------------------------------------------- helpers
    def _kind(self) -> DetectionKind:
        if self.mode == "bodies":
            return "object"
        return "foot" if self.legs.method == "accumulation" else "cluster"

    def _restart(self) -> None:
        self.legs.restart()
        self.tracker.reset()
        self.restarts += 1

    def _bodies(self, frame: Frame, masks: Sequence[BoolArray],
                timings: dict[str, float]) -> Detections:
        t0 = time.perf_counter()
        segs = [self.bodies.segment(scan, mask)
                for scan, mask in zip(frame.scans, masks, strict=True)]
        t1 = time.perf_counter()
        timings["segment"] = t1 - t0
        det = self.bodies.detections(segs, frame.stamp_ns)
        timings["fuse"] = time.perf_counter() - t1
        timings["detect"] = timings["segment"] + timings["fuse"]
        return det


def frames_of(scans: Sequence[Scan], frame_index: Iterable[Sequence[int]]) -> Iterator[Frame]:
    """Frames from a scan list and per-frame scan indices (−1 = that scanner has none).

    For in-memory simulations (``Simulation.scans``, ``Simulation.frames``);
    the frame's stamp is its newest scan's.
    """
    for k, idx in enumerate(frame_index):
        chosen = tuple(scans[int(i)] for i in idx if int(i) >= 0)
        if chosen:
            yield Frame(max(s.stamp_ns for s in chosen), chosen, k)
