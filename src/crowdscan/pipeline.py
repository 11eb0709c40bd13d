"""The pipeline: frames → background → world points → detector → tracker, streaming.

One :class:`Pipeline` holds all per-recording state (background models,
accumulator, tracks) and nothing else: memory does not grow with the length
of a recording.  :meth:`Pipeline.step` takes one frame (live scanners or a
file alike) and returns a :class:`~crowdscan.types.StepResult`;
:meth:`Pipeline.run` is a loop over it.

Modes
-----
``legs`` ([C]): foreground returns of every scan → world points →
:class:`~crowdscan.legs.Accumulator` (stance-foot maxima, ``new`` flags) →
:class:`~crowdscan.tracking.tracker.Tracker` with the accumulator's region
coherency as ``Z_coherency``.

``bodies`` ([R]): foreground returns of each scan → fuzzy segmentation per
scanner (per-scanner fuzzy count) → fusion of all scanners into extended
objects (fused count) → detections with existence ``P(a, b)`` → tracker
(``Z_coherency`` = 1).

Time
----
Frame stamps should increase.  A frame whose stamp is not after the previous
frame's (duplicate or backward) is handled so that nothing is corrupted: a
step back by at most ``tracker.backward_tolerance`` (or a duplicate) is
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
from typing import Protocol

import numpy as np

from crowdscan.background import ReferenceBackground, make_background
from crowdscan.config import Config
from crowdscan.errors import InputError
from crowdscan.fusion import fuse, objects_to_detections, segments_to_detections
from crowdscan.legs import Accumulator
from crowdscan.segmentation.fuzzy import segment_scan
from crowdscan.tracking.association import AssociationStrategy, IndependentMAP
from crowdscan.tracking.likelihood import covered_area
from crowdscan.tracking.tracker import Tracker
from crowdscan.types import (
    NS_PER_S,
    BoolArray,
    DetectionKind,
    Detections,
    FloatArray,
    Frame,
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
        from crowdscan.tracking.rbmcdaf import RBMCDAF

        return RBMCDAF(config.rbmcdaf, config.graph,
                       np.random.default_rng(config.pipeline.seed))
    return IndependentMAP()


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
        Bodies mode: per scanner topic, the stamp and fuzzy people count of
        its latest scan ([R] §5.4); empty in legs mode.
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
        bg = config.pipeline.background
        self.background = make_background(
            bg, self.scanners, config.reference if bg == "reference" else config.occupancy)
        self.area = covered_area(self.scanners, config.pipeline.coverage_range)
        self.tracker = Tracker(config.tracker, association or make_association(config),
                               area=self.area)
        self.accumulator = Accumulator(config.accumulation)
        self.scanner_counts: dict[str, tuple[int, float]] = {}
        self.fused_count: float | None = None
        self.restarts = 0
        self._last_ns: int | None = None
        # the scanners of the latest frame taken in one pass, and per beam their
        # range_max − range_margin (see _foreground)
        self._layout = FrameLayout((), self.scanner_index)
        self._limits = np.zeros(0)

    @classmethod
    def from_config(cls, config: Config, scanners: Sequence[Scanner]) -> Pipeline:
        """The pipeline ``config`` describes, for these scanners."""
        return cls(config, scanners)

    # ------------------------------------------------------------------ steps
    def step(self, frame: Frame) -> StepResult:
        """Process one frame: the detections and the confirmed tracks at its time."""
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        masks, whole = self._foreground(frame.scans)
        t1 = time.perf_counter()
        timings["background"] = t1 - t0
        points = (world_points(frame, masks, self.scanner_index) if whole is None
                  else self._layout.points(*whole))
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
            detections = self.accumulator.step(points, stamp)
            t3 = time.perf_counter()
            timings["detect"] = t3 - t2
            tracks = self.tracker.step(detections, self.accumulator.coherency, points.xy)
        else:
            detections = self._bodies(frame, masks, timings)
            t3 = time.perf_counter()
            tracks = self.tracker.step(detections)
        timings["track"] = time.perf_counter() - t3
        return StepResult(frame, points, detections, tracks, float(len(tracks)), timings)

    def run(self, recording: _HasFrames | Iterable[Frame]) -> Iterator[StepResult]:
        """Every frame of ``recording`` (with ``frames()``, or an iterable) through :meth:`step`."""
        frames = recording.frames() if hasattr(recording, "frames") else recording
        for frame in frames:
            yield self.step(frame)

    # --------------------------------------------------------------- helpers
    def _foreground(self, scans: Sequence[Scan]) -> tuple[list[BoolArray],
                                                          tuple[FloatArray, BoolArray] | None]:
        """The foreground of each scan, less the returns within ``range_margin`` of the limit.

        Also the concatenated ranges and foreground when the background took
        all scans in one pass (see :meth:`ReferenceBackground.foreground_frame`);
        the masks are then views of that foreground, and ``self._layout`` is
        the layout of these scans' scanners.
        """
        margin = self.config.pipeline.range_margin
        bg = self.background
        whole = bg.foreground_frame(scans) if isinstance(bg, ReferenceBackground) else None
        if whole is None:
            masks = [bg.foreground(scan) for scan in scans]
            if margin > 0:
                # returns at the edge of the range flicker in and out: not people
                masks = [m & (scan.ranges < scan.scanner.range_max - margin)
                         for m, scan in zip(masks, scans, strict=True)]
            return masks, None
        # all scans at once (the same tests beam by beam): one call each, not one per scan
        ranges, fg, parts = whole
        scanners = tuple(scan.scanner for scan in scans)
        if scanners != self._layout.scanners:
            self._layout = FrameLayout(scanners, self.scanner_index)
            self._limits = np.concatenate([np.full(s.n_beams, s.range_max - margin)
                                           for s in scanners])
        if margin > 0:
            fg &= ranges < self._limits
        return [fg[part] for part in parts], (ranges, fg)

    def _kind(self) -> DetectionKind:
        return "foot" if self.mode == "legs" else "object"

    def _restart(self) -> None:
        self.accumulator = Accumulator(self.config.accumulation)
        self.tracker.reset()
        self.restarts += 1

    def _bodies(self, frame: Frame, masks: Sequence[np.ndarray],
                timings: dict[str, float]) -> Detections:
        p = self.config.pipeline
        t0 = time.perf_counter()
        segs = []
        for scan, mask in zip(frame.scans, masks, strict=True):  # per scan, not per beam
            k = self.scanner_index[scan.scanner.name]
            seg = segment_scan(scan, self.config.fuzzy, mask, k)
            segs.append(seg)
            self.scanner_counts[scan.scanner.name] = (scan.stamp_ns, float(seg.count))
        t1 = time.perf_counter()
        timings["segment"] = t1 - t0
        if p.body_detections == "segments":
            det = segments_to_detections(segs, self.scanners, frame.stamp_ns,
                                         min_probability=p.min_existence)
            self.fused_count = float(sum(s.count for s in segs))
        else:
            result = fuse(segs, self.scanners, self.config.fusion)
            self.fused_count = float(result.count)
            det = objects_to_detections(result, frame.stamp_ns, min_probability=p.min_existence)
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
