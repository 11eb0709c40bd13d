"""``crowdscan count`` as a library function: [R]'s people count of every scan and frame.

:func:`count` segments every scan as it arrives (with the pipeline's own
:class:`~crowdscan.pipeline.BodiesDetector`) and fuses every frame's
segmentations; it writes ``counts.csv``, ``segments.csv``, ``objects.csv``
and ``config.toml`` (formats in ``docs/formats.md``).  Unlike the tracking
pipeline it judges *every* scan — also those the frame assembler drops — and
applies no range margin: it counts what the background model calls dynamic.
"""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import IO

import numpy as np

from crowdscan.app.background import start_background
from crowdscan.app.common import Progress, tell
from crowdscan.config import Config
from crowdscan.errors import located
from crowdscan.fusion import FusionResult
from crowdscan.io.atomic import atomic_open, ensure_dir, writes_outputs
from crowdscan.io.frames import FrameAssembler
from crowdscan.io.results import FUSED, CountsWriter, format_time, write_config_toml
from crowdscan.io.rosbag import open_recording
from crowdscan.pipeline import BodiesDetector, configured_background
from crowdscan.segmentation import ScanSegmentation
from crowdscan.types import NS_PER_S, Frame, Scan, Scanner

SEGMENTS_HEADER = ("time,scanner,segment,parent,first_beam,last_beam,returns,x,y,width,"
                   "strength,p_ped,probability")
OBJECTS_HEADER = "time,object,x,y,semi_major,semi_minor,angle,probability,segments"
PENDING_S = 5
"""Seconds after which a scan that reached no frame (the assembler dropped it) is forgotten."""


@dataclass(frozen=True)
class CountSummary:
    """What :func:`count` did: scans and frames counted, the mean fused count."""

    out_dir: Path
    method: str
    scans: int
    frames: int
    mean_fused: float


def segment_lines(seg: ScanSegmentation, scanner: Scanner, stamp: str) -> str:
    """One scan's ``segments.csv`` rows (every node of its tree, pre-order)."""
    if not len(seg):
        return ""
    xy = seg.world_xy(scanner)
    csum = np.concatenate((np.zeros((1, 2)), np.cumsum(xy, axis=0)))
    a, b = seg.start, seg.stop
    mean = (csum[b] - csum[a]) / (b - a)[:, None]
    name = scanner.name
    return "".join(
        f"{stamp},{name},{i},{p},{fb},{lb},{n},{x:.4f},{y:.4f},{w:.4f},{s:.6g},{pp:.6g},"
        f"{pr:.6g}\n"
        for i, (p, fb, lb, n, x, y, w, s, pp, pr) in enumerate(zip(
            seg.parent.tolist(), seg.beams[a].tolist(), seg.beams[b - 1].tolist(),
            (b - a).tolist(), mean[:, 0].tolist(), mean[:, 1].tolist(), seg.width.tolist(),
            seg.strength.tolist(), seg.p_ped.tolist(), seg.probability.tolist(),
            strict=True)))


def object_lines(result: FusionResult, scanners: tuple[Scanner, ...], stamp: str) -> str:
    """One frame's ``objects.csv`` rows (every fused object)."""
    lines = []
    for i, (c, ax, ang, pr, mem) in enumerate(zip(
            result.centers.tolist(), result.axes.tolist(), result.angles.tolist(),
            result.probability.tolist(), result.members, strict=True)):
        members = ";".join(f"{scanners[k].name}:{n}" for k, n in mem)
        lines.append(f"{stamp},{i},{c[0]:.4f},{c[1]:.4f},{ax[0]:.4f},{ax[1]:.4f},"
                     f"{ang:.4f},{pr:.6g},{members}\n")
    return "".join(lines)


class _Counter:
    """Segment each scan, fuse each frame of the segmented scans, write the rows."""

    def __init__(self, bodies: BodiesDetector, counts: CountsWriter, segments: IO[str],
                 objects: IO[str]) -> None:
        self.bodies = bodies
        self.counts = counts
        self.segments = segments
        self.objects = objects
        self.pending: dict[int, tuple[Scan, ScanSegmentation]] = {}
        self.scans = self.frames = 0
        self.fused_sum = 0.0

    def scan(self, scan: Scan, mask: np.ndarray) -> None:
        seg = self.bodies.segment(scan, mask)
        self.counts.write_count(scan.stamp_ns, scan.scanner.name, seg.count)
        self.segments.write(segment_lines(seg, scan.scanner, format_time(scan.stamp_ns)))
        self.pending[id(scan)] = (scan, seg)
        self.scans += 1

    def frame(self, frame: Frame) -> None:
        segs = [self.pending.pop(id(s))[1] for s in frame.scans if id(s) in self.pending]
        result = self.bodies.fuse(segs)
        self.counts.write_count(frame.stamp_ns, FUSED, result.count)
        self.objects.write(object_lines(result, self.bodies.scanners,
                                        format_time(frame.stamp_ns)))
        self.frames += 1
        self.fused_sum += result.count
        # scans the assembler dropped (two in one window) never reach a frame
        for key in [k for k, (s, _) in self.pending.items()
                    if s.stamp_ns < frame.stamp_ns - PENDING_S * NS_PER_S]:
            del self.pending[key]


@located("recording")
@writes_outputs("out")
def count(config: Config, recording: str | PathLike[str], out: str | PathLike[str], *,
          scanners_toml: str | PathLike[str] | None = None,
          learn: str | PathLike[str] | None = None,
          progress: Progress | None = None) -> CountSummary:
    """Count people in every scan and every fused frame of ``recording`` ([R] §5–6).

    Parameters
    ----------
    config : Config
        ``[pipeline] background`` and ``segmentation`` (fuzzy or threshold),
        ``[background.<method>]``, ``[segmentation.fuzzy]`` /
        ``[segmentation.threshold]``, ``[fusion]``; written as ``config.toml``.
    recording : path-like
    out : path-like
        Results folder: ``counts.csv`` (one row per scan of each scanner, one
        ``fused`` row per frame), ``segments.csv``, ``objects.csv``, ``config.toml``.
    scanners_toml : path-like, optional
    learn : path-like, optional
        An empty recording to learn the reference background from; without
        it the background is learnt from the whole recording first
        (:func:`~crowdscan.app.background.start_background`).
    progress : callable, optional
        ``progress("count", scans done, scans in the recording)``.

    Raises
    ------
    InputError, ConfigError
        As :func:`crowdscan.app.track`; nothing is left in ``out`` then.
    """
    out_dir = ensure_dir(out)
    with open_recording(recording, scanners_toml=scanners_toml) as rec, \
            CountsWriter(out_dir / "counts.csv") as counts, \
            atomic_open(out_dir / "segments.csv") as seg_file, \
            atomic_open(out_dir / "objects.csv") as obj_file:
        seg_file.write(SEGMENTS_HEADER + "\n")
        obj_file.write(OBJECTS_HEADER + "\n")
        model = configured_background(config, rec.scanners)
        start_background(config, model, rec, learn, progress)
        counter = _Counter(BodiesDetector(config, rec.scanners), counts, seg_file, obj_file)
        assembler = FrameAssembler(rec.scanners)
        total = sum(rec.counts.values())
        for scan in rec.scans():
            counter.scan(scan, model.foreground(scan))
            for frame in assembler.push(scan):
                counter.frame(frame)
            tell(progress, "count", counter.scans, total)
        for frame in assembler.flush():
            counter.frame(frame)
        write_config_toml(out_dir, config.to_dict())
    mean = counter.fused_sum / counter.frames if counter.frames else 0.0
    return CountSummary(out_dir, config.pipeline.segmentation, counter.scans, counter.frames,
                        mean)
