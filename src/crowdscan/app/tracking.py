"""``crowdscan track`` as a library function: a recording → a results folder.

:func:`track` streams the recording's frames through one
:class:`~crowdscan.pipeline.Pipeline` and writes, each file atomically,
``tracks.csv``, ``counts.csv`` and ``config.toml`` (optionally
``detections.csv`` and ``timings.json``).  Callers that need more of each
step — the demo's snapshots, animation frames and baseline counts — pass
*observers*, called with the pipeline and every :class:`StepResult`: one
loop, however many consumers.

By default (``[tracking.offline] enabled``) the causal tracker's rows are
collected by one more observer and, after the last frame, the offline stage
(:mod:`crowdscan.tracking.offline`) stitches, smooths and fills them:
``tracks.csv`` holds its trajectories (with the ``interpolated`` column) and
the ``fused`` track counts of ``counts.csv`` count its rows.  With
``enabled = false`` (``crowdscan track --causal``) both are the causal
tracker's, streamed frame by frame as they always were.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Literal

import numpy as np

from crowdscan.app.background import start_background
from crowdscan.app.common import Progress, tell
from crowdscan.config import Config
from crowdscan.errors import located
from crowdscan.io.atomic import atomic_write, ensure_dir, writes_outputs
from crowdscan.io.detections import write_detections_csv
from crowdscan.io.results import (
    FUSED,
    CountsWriter,
    CountTable,
    TracksWriter,
    write_config_toml,
    write_counts_csv,
    write_tracks_csv,
)
from crowdscan.io.rosbag import open_recording
from crowdscan.pipeline import Pipeline
from crowdscan.tracking.offline import OfflineStats, TrackletCollector, run_offline
from crowdscan.types import Detections, Scanner, StepResult

StepObserver = Callable[[Pipeline, StepResult], None]
"""``observer(pipeline, result)`` after every step (the pipeline's state is that step's)."""

FusedCount = Literal["tracks", "fusion"]
"""What the ``fused`` rows of ``counts.csv`` hold in bodies mode (see :func:`track`)."""


@dataclass(frozen=True)
class TrackSummary:
    """What :func:`track` did.

    Parameters
    ----------
    out_dir : Path
    mode : str
        ``legs`` or ``bodies``.
    scanners : tuple of Scanner
        The recording's scanners (world poses).
    frames : int
    track_ids : int
        Distinct track ids in ``tracks.csv`` (the offline stage's people, or
        the causal confirmed tracks).
    pipeline_s : float
        Wall time inside :meth:`Pipeline.step`, seconds.
    wall_s : float
        Wall time of the whole call (reading, writing), seconds.
    timings_ms : dict of str to float
        Per-stage wall time per frame, milliseconds (``timings.json``).
    offline : OfflineStats or None
        What the offline stage did (``None`` with it off).
    causal_ids : int
        Distinct causal track ids.
    """

    out_dir: Path
    mode: str
    scanners: tuple[Scanner, ...]
    frames: int
    track_ids: int
    pipeline_s: float
    wall_s: float
    timings_ms: dict[str, float] = field(default_factory=dict)
    offline: OfflineStats | None = None
    causal_ids: int = 0

    @property
    def ms_per_frame(self) -> float:
        """Wall time per frame, milliseconds (NaN without frames)."""
        return 1000.0 * self.wall_s / self.frames if self.frames else math.nan


class _CountRows:
    """``counts.csv`` rows kept until the offline stage has counted each frame's people."""

    def __init__(self) -> None:
        self.rows: list[tuple[int, str, float]] = []
        self.track_rows: list[int] = []     # the fused rows that count tracks, one per frame

    def write_count(self, stamp_ns: int, scanner: str, count: float) -> None:
        self.rows.append((stamp_ns, scanner, count))

    def table(self, people: list[int]) -> CountTable:
        """The rows, the fused track counts replaced by ``people`` (one per frame)."""
        count = [c for _, _, c in self.rows]
        if self.track_rows:
            for row, n in zip(self.track_rows, people, strict=True):
                count[row] = float(n)
        return CountTable(np.array([s for s, _, _ in self.rows], np.int64),
                          tuple(n for _, n, _ in self.rows), np.array(count, np.float64))


class _Results:
    """The files of one run, written frame by frame (causal) or at the end; complete or absent."""

    def __init__(self, out_dir: Path, files: contextlib.ExitStack, config: Config, *,
                 detections: bool, fused_count: FusedCount, keep_causal: bool) -> None:
        self.out_dir = out_dir
        self.config = config
        offline = config.offline.enabled
        causal_name = "tracks_causal.csv" if offline else "tracks.csv"
        self.tracks = (files.enter_context(TracksWriter(out_dir / causal_name))
                       if keep_causal or not offline else None)
        self.counts: CountsWriter | _CountRows = (
            _CountRows() if offline else files.enter_context(CountsWriter(out_dir / "counts.csv")))
        self.bodies = config.pipeline.mode == "bodies"
        self.fused_count = fused_count
        self.detections: list[Detections] | None = [] if detections else None
        self.ids: set[int] = set()
        self.collector = TrackletCollector() if offline else None

    def write(self, pipe: Pipeline, res: StepResult) -> None:
        stamp = res.frame.stamp_ns
        if self.tracks is not None:
            self.tracks.write_estimates(stamp, res.tracks)
        if self.collector is not None:
            self.collector.add(stamp, res.tracks)
        self.ids.update(t.id for t in res.tracks)
        if self.detections is not None:
            self.detections.append(res.detections)
        if self.bodies and self.fused_count == "fusion":
            self._scan_counts(pipe, res)
            fused = pipe.fused_count
            self.counts.write_count(stamp, FUSED, math.nan if fused is None else fused)
            return
        if isinstance(self.counts, _CountRows):
            self.counts.track_rows.append(len(self.counts.rows))
        self.counts.write_count(stamp, FUSED, float(len(res.tracks)))
        if self.bodies:
            self._scan_counts(pipe, res)

    def finish(self, progress: Progress | None) -> OfflineStats | None:
        """After the last frame: the offline stage, its ``tracks.csv`` and ``counts.csv``."""
        if self.collector is None:
            return None
        assert isinstance(self.counts, _CountRows)
        tell(progress, "offline", 0, 0)
        motion = self.config.tracker.motion
        result = run_offline(self.collector.rows(), self.config.offline, motion.q,
                             motion.backward_tolerance)
        write_tracks_csv(self.out_dir / "tracks.csv", result.tracks, interpolated=True)
        # the fused rows count the offline stage's people in each frame
        write_counts_csv(self.out_dir / "counts.csv",
                         self.counts.table(result.frame_count.tolist()))
        return result.stats

    def _scan_counts(self, pipe: Pipeline, res: StepResult) -> None:
        """Each scan's people count ([R] §5.4), stamped with the scan's own time."""
        for scan in res.frame.scans:
            got = pipe.scanner_counts.get(scan.scanner.name)
            if got is not None and got[0] == scan.stamp_ns:
                self.counts.write_count(scan.stamp_ns, scan.scanner.name, got[1])


class _Timings:
    """Per-stage wall time summed over the frames."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = {}
        self.pipeline_s = 0.0
        self.frames = 0

    def add(self, res: StepResult, step_s: float) -> None:
        for name, v in res.timings.items():
            self.sums[name] = self.sums.get(name, 0.0) + v
        self.pipeline_s += step_s
        self.frames += 1

    def per_frame_ms(self) -> dict[str, float]:
        """Mean ms per frame of each stage and ``total`` (bodies: ``detect`` by its parts)."""
        n = max(self.frames, 1)
        out = {name: 1000.0 * v / n for name, v in self.sums.items()}
        if "segment" in out:
            # bodies mode: "detect" is segment + fuse, shown by its parts
            out.pop("detect", None)
        out["total"] = 1000.0 * self.pipeline_s / n
        return out


@located("recording")
@writes_outputs("out")
def track(config: Config, recording: str | PathLike[str], out: str | PathLike[str], *,
          scanners_toml: str | PathLike[str] | None = None,
          learn: str | PathLike[str] | None = None, detections: bool = False,
          fused_count: FusedCount = "tracks", timings: bool = False,
          observers: Sequence[StepObserver] = (), keep_causal: bool = False,
          progress: Progress | None = None) -> TrackSummary:
    """Track every person in ``recording``; write the results folder ``out``.

    Parameters
    ----------
    config : Config
        The effective configuration (written as ``config.toml``).
    recording : path-like
        ROS1 ``.bag``, ROS2 bag folder or ``.mcap``.
    out : path-like
        Results folder (created): ``tracks.csv``, ``counts.csv``, ``config.toml``.
    scanners_toml : path-like, optional
        Scanner poses (default: the recording's ``/tf_static``, or identity).
    learn : path-like, optional
        An empty recording to learn the reference background from (default:
        ``[pipeline] first_pass``; :func:`~crowdscan.app.background.start_background`).
    detections : bool
        Also write every frame's detections as ``detections.csv`` (kept in
        memory until the end).
    fused_count : {"tracks", "fusion"}
        Bodies mode: the ``fused`` row of each frame holds the number of
        confirmed tracks, written before the frame's scan rows (``tracks``,
        what ``crowdscan track`` writes); or [R]'s fused count ``Σ P(a, b)``,
        written after them (``fusion``, what the demo evaluates against
        [R]'s Table 1).  Legs mode: always the number of confirmed tracks.
    timings : bool
        Also write ``timings.json`` (``TrackSummary.timings_ms``).
    observers : sequence of callables
        ``observer(pipeline, result)`` after every step, in order.
    keep_causal : bool
        With the offline stage, also write the causal rows as ``tracks_causal.csv``.
    progress : callable, optional
        ``progress("track", scans done, scans in the recording)``.

    Returns
    -------
    TrackSummary

    Raises
    ------
    InputError, ConfigError
        A bad recording, poses file or empty recording to learn from; an
        unwritable output folder.  Nothing is left in ``out`` then.
    """
    t_start = time.perf_counter()
    out_dir = ensure_dir(out)
    clock = _Timings()
    with open_recording(recording, scanners_toml=scanners_toml) as rec, \
            contextlib.ExitStack() as files:
        pipe = Pipeline.from_config(config, rec.scanners)
        start_background(config, pipe.background, rec, learn, progress)
        results = _Results(out_dir, files, config, detections=detections,
                           fused_count=fused_count, keep_causal=keep_causal)
        total, done = sum(rec.counts.values()), 0
        for frame in rec.frames():
            t0 = time.perf_counter()
            res = pipe.step(frame)
            clock.add(res, time.perf_counter() - t0)
            results.write(pipe, res)
            for observe in observers:
                observe(pipe, res)
            done += len(frame.scans)
            tell(progress, "track", done, total)
        stats = results.finish(progress)
        if results.detections is not None:
            write_detections_csv(out_dir / "detections.csv", results.detections)
        if timings:
            atomic_write(out_dir / "timings.json",
                         json.dumps(clock.per_frame_ms(), indent=2) + "\n")
        write_config_toml(out_dir, config.to_dict())
    return TrackSummary(out_dir, config.pipeline.mode, tuple(pipe.scanners), clock.frames,
                        len(results.ids) if stats is None else stats.people, clock.pipeline_s,
                        time.perf_counter() - t_start, clock.per_frame_ms(), stats,
                        len(results.ids))
