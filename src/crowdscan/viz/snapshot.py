"""One frame's stage outputs, taken from a running pipeline, for the single-frame figures.

No result file holds a stage's internal state (the accumulator's image, the
background's decisions, the split tree), so the figures that show it take a
:class:`Snapshot` right after :meth:`Pipeline.step` of the frame they show:
the demo from its run (an observer of :func:`crowdscan.app.track`),
``crowdscan plot`` by replaying the recording (:mod:`crowdscan.viz.figures`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from crowdscan.background import OccupancyBackground
from crowdscan.errors import InputError
from crowdscan.io.groundtruth import GroundTruthTable
from crowdscan.legs import Accumulator
from crowdscan.pipeline import Pipeline
from crowdscan.types import (
    BoolArray,
    ExtendedObject,
    FloatArray,
    Frame,
    IntArray,
    Points,
    Segment,
    StepResult,
)
from crowdscan.worldpoints import world_points

Extent = tuple[float, float, float, float]
"""(xmin, xmax, ymin, ymax) of an image, metres."""


@dataclass
class Snapshot:
    """One frame's stage outputs, kept for the single-frame figures.

    Parameters
    ----------
    time : float
        The frame's time, seconds of the recording's clock.
    returns : (N, 2) ndarray
        Every valid return of the frame, world frame.
    static : (N,) bool ndarray
        Which of them the background model called static.
    foreground : (M, 2) ndarray
        The step's foreground points; ``foreground_scanner`` (M,) their scanner.
    detections_xy : (D, 2) ndarray
        The step's detections; ``detections_new`` (D,) their ``new`` flags.
    accumulation : (image, density, extent), optional
        Legs mode: the accumulator's counts and Parzen density in a 1.5 m
        window around the strongest new maximum ([C] Fig. 7–9).
    segments : list of Segment
        Bodies mode: the first scanner's split tree ([R] Fig. 6), with
        ``segment_returns`` its returns.
    objects : tuple of ExtendedObject
        Bodies mode: the frame's fused objects ([R] Fig. 8).
    truth_xy : (P, 2) ndarray, optional
        The true positions at the ground-truth time nearest the frame.
    occupancy : (probability, angles, range edges, ranges), optional
        The first scanner's polar occupancy grid ([R] Fig. 1).
    """

    time: float
    returns: FloatArray
    static: BoolArray
    foreground: FloatArray
    foreground_scanner: IntArray
    detections_xy: FloatArray
    detections_new: BoolArray
    accumulation: tuple[FloatArray, FloatArray, Extent] | None = None
    segments: list[Segment] = field(default_factory=list)
    segment_returns: FloatArray | None = None
    objects: tuple[ExtendedObject, ...] = ()
    truth_xy: FloatArray | None = None
    occupancy: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None


class SideOccupancy:
    """A polar occupancy model of the first scanner, run beside a pipeline ([R] Fig. 1).

    :meth:`for_pipeline` takes the pipeline's own model when its background is
    ``occupancy`` (then :meth:`feed` does nothing: the pipeline feeds it).
    """

    def __init__(self, model: OccupancyBackground, name: str, own: bool) -> None:
        self.model = model
        self.name = name
        self._own = own

    @classmethod
    def first_scanner(cls, pipe: Pipeline) -> SideOccupancy:
        """A new occupancy model of the pipeline's first scanner, fed by :meth:`feed`."""
        return cls(OccupancyBackground(pipe.scanners[:1]), pipe.scanners[0].name, own=True)

    @classmethod
    def for_pipeline(cls, pipe: Pipeline) -> SideOccupancy:
        """The pipeline's own occupancy background, else :meth:`first_scanner`."""
        if isinstance(pipe.background, OccupancyBackground):
            return cls(pipe.background, pipe.scanners[0].name, own=False)
        return cls.first_scanner(pipe)

    def feed(self, frame: Frame) -> None:
        """Give the model the frame's scan of the first scanner (in time order)."""
        if self._own:
            for scan in frame.scans:
                if scan.scanner.name == self.name:
                    self.model.foreground(scan)


def masks_from_points(frame: Frame, points: Points, index: dict[str, int]) -> list[BoolArray]:
    """Each scan's foreground mask, recovered exactly from the step's world points."""
    out = []
    for scan in frame.scans:
        m = np.zeros(scan.scanner.n_beams, bool)
        k = index[scan.scanner.name]
        m[points.beam[points.scanner_index == k]] = True
        out.append(m)
    return out


def accumulation_view(acc: Accumulator, centre: FloatArray, half: float
                      ) -> tuple[FloatArray, FloatArray, Extent]:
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


def _returns(frame: Frame, res: StepResult, pipe: Pipeline) -> tuple[Points, BoolArray]:
    """Every valid return of the frame, and which of them are static."""
    all_pts = world_points(frame, [s.valid for s in frame.scans], pipe.scanner_index)
    # a return is static unless the step kept it as foreground (same scanner and beam)
    stride = max(s.n_beams for s in pipe.scanners) + 1
    static = ~np.isin(all_pts.scanner_index * stride + all_pts.beam,
                      res.points.scanner_index * stride + res.points.beam)
    return all_pts, static


def _bodies(snap: Snapshot, frame: Frame, res: StepResult, pipe: Pipeline) -> None:
    """The first scanner's split tree and the frame's fused objects."""
    index = pipe.scanner_index
    masks = masks_from_points(frame, res.points, index)
    segs = [pipe.bodies.segmentation(scan, mask)
            for scan, mask in zip(frame.scans, masks, strict=True)]
    first = segs[0]
    snap.segments = first.to_segments(pipe.scanners[first.scanner_index], min_probability=0.01)
    only_first = [s.valid if k == 0 else np.zeros(s.ranges.shape, bool)
                  for k, s in enumerate(frame.scans)]
    snap.segment_returns = np.array(world_points(frame, only_first, index).xy)
    snap.objects = pipe.bodies.fuse(segs).objects


def _occupancy(frame: Frame, pipe: Pipeline, occ: OccupancyBackground
               ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None:
    """The first scanner's polar grid (None before it is set up)."""
    name = pipe.scanners[0].name
    try:
        prob = occ.probability(name)
    except InputError:
        return None
    if prob is None:
        return None
    scan0 = next((s for s in frame.scans if s.scanner.name == name), None)
    edges = np.arange(prob.shape[1] + 1) * occ.params.bin_size
    ranges = scan0.ranges if scan0 is not None else np.full(prob.shape[0], np.nan)
    return prob, np.array(pipe.scanners[0].angles), edges, np.array(ranges)


def snapshot(frame: Frame, res: StepResult, pipe: Pipeline, gt: GroundTruthTable | None = None,
             occupancy: OccupancyBackground | None = None) -> Snapshot:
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
    scans are segmented and fused again by the pipeline's own
    :class:`~crowdscan.pipeline.BodiesDetector` with the same foreground
    masks (recovered exactly from ``res.points``): the same stage code on the
    same input, hence the same segments and objects.
    """
    all_pts, static = _returns(frame, res, pipe)
    truth_xy = None
    if gt is not None and len(gt):
        rows = gt.time == gt.time[np.argmin(np.abs(gt.time - frame.time))]
        truth_xy = np.stack((gt.x[rows], gt.y[rows]), axis=1)
    snap = Snapshot(time=frame.time, returns=np.array(all_pts.xy), static=static,
                    foreground=np.array(res.points.xy),
                    foreground_scanner=np.array(res.points.scanner_index),
                    detections_xy=np.array(res.detections.xy),
                    detections_new=np.array(res.detections.new), truth_xy=truth_xy)
    if pipe.mode == "legs" and len(res.detections):
        # centre the view on the strongest new maximum (else the strongest of all)
        pick = res.detections.new if res.detections.new.any() else np.ones(len(res.detections),
                                                                             bool)
        cand = np.flatnonzero(pick)
        centre = res.detections.xy[cand[np.argmax(res.detections.intensity[cand])]]
        snap.accumulation = accumulation_view(pipe.accumulator, centre, 0.75)
    if pipe.mode == "bodies":
        _bodies(snap, frame, res, pipe)
    if occupancy is not None:
        snap.occupancy = _occupancy(frame, pipe, occupancy)
    return snap
