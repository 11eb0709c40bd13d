"""``crowdscan foreground`` as a library function, and how every command's background starts.

:func:`foreground` runs the pipeline's
:class:`~crowdscan.pipeline.ForegroundStage` (without the range margin) over
every frame and writes ``foreground.npz`` (the points, format in
``docs/formats.md``), ``foreground.toml`` (what was written: frame and point
counts) and ``config.toml``.

:func:`start_background` is the start that ``track``, ``count``, ``detect``
and ``foreground`` share: an empty recording (``--learn``), else the first
pass over the whole recording (``[pipeline] first_pass``), else the stream.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import asdict, dataclass
from os import PathLike
from pathlib import Path

import numpy as np

from crowdscan.app.common import Progress, tell
from crowdscan.background import (
    BackgroundModel,
    NoBackground,
    WorldGridBackground,
    learn_from_recording,
    learn_whole,
)
from crowdscan.config import Config
from crowdscan.errors import InputError, located, where
from crowdscan.io.atomic import atomic_write, ensure_dir, writes_outputs
from crowdscan.io.gridmap import read_map
from crowdscan.io.results import write_config_toml
from crowdscan.io.rosbag import Recording, open_recording
from crowdscan.pipeline import ForegroundStage
from crowdscan.tomlio import dumps_toml
from crowdscan.types import Frame, IntArray, Points, Scan
from crowdscan.worldpoints import write_foreground


def start_background(config: Config, model: BackgroundModel, rec: Recording,
                     learn: str | PathLike[str] | None = None,
                     progress: Progress | None = None) -> str:
    """Learn ``model`` before ``rec`` is processed, as the configuration says; how it started.

    Returns
    -------
    str
        ``"none"``: no background (``background = "none"``);
        ``"empty"``: from the empty recording ``learn``; ``"recording"``: the
        first pass over the whole of ``rec`` (``[pipeline] first_pass``, read
        once more; progress stage ``"background"``); ``"stream"``: nothing
        done, the model learns from the stream.
    """
    if isinstance(model, NoBackground):
        if learn is not None:
            raise InputError(f"{learn}: --learn needs a background; [pipeline] background is "
                             "'none' (a moving platform)")
        return "none"
    if isinstance(model, WorldGridBackground):   # learns as it goes; the map at once
        gridmap = read_map(rec)
        if gridmap is not None and gridmap.frame_id == rec.fixed_frame:
            model.use_map(gridmap)
    if learn is not None:
        learn_from_recording(model, learn, rec.scanners)
        return "empty"
    if not config.pipeline.first_pass:
        return "stream"
    try:
        learn_whole(model, _told(rec, progress), config.reference)
    except InputError as err:
        if str(err).startswith(f"{rec.path}: "):   # the reader's own errors name it already
            raise
        raise InputError(f"{rec.path}: {err}") from err
    return "recording"


def _told(rec: Recording, progress: Progress | None) -> Iterator[Scan]:
    total = sum(rec.counts.values())
    for k, scan in enumerate(rec.scans(), 1):
        if k % 256 == 0 or k == total:
            tell(progress, "background", k, total)
        yield scan


@dataclass(frozen=True)
class ForegroundSummary:
    """What :func:`foreground` wrote (also ``foreground.toml``, without ``out_dir``)."""

    out_dir: Path
    recording: str
    method: str
    frames: int
    ready_frames: int
    points: int
    points_per_ready_frame: float


class _Collected:
    """Every frame's points, stamps and readiness, as ``write_foreground`` takes them."""

    def __init__(self, names: list[str]) -> None:
        self.stamps: list[int] = []
        self.ready: list[bool] = []
        self.frames: list[Points] = []
        self.scan_stamps: list[IntArray] = []
        self.seen = dict.fromkeys(names, 0)

    def add(self, frame: Frame, masks: list[np.ndarray], points: Points,
            model: BackgroundModel) -> None:
        for scan in frame.scans:
            self.seen[scan.scanner.name] += 1
        self.frames.append(points)
        counts = [int(np.count_nonzero(m & np.isfinite(s.ranges)))
                  for m, s in zip(masks, frame.scans, strict=True)]
        self.scan_stamps.append(np.repeat(
            np.array([s.stamp_ns for s in frame.scans], dtype=np.int64),
            np.array(counts, dtype=np.int64)))
        self.stamps.append(frame.stamp_ns)
        self.ready.append(all(model.ready(s.scanner.name) for s in frame.scans)
                          and bool(frame.scans))


@located("recording")
@writes_outputs("out")
def foreground(config: Config, recording: str | PathLike[str], out: str | PathLike[str], *,
               scanners_toml: str | PathLike[str] | None = None,
               learn: str | PathLike[str] | None = None,
               progress: Progress | None = None) -> ForegroundSummary:
    """Write the moving (foreground) returns of every frame of ``recording``, world frame.

    Parameters
    ----------
    config : Config
        ``[pipeline] background`` and its ``[background.<method>]`` table;
        written as ``config.toml``.
    recording : path-like
    out : path-like
        Results folder: ``foreground.npz``, ``foreground.toml``, ``config.toml``.
    scanners_toml : path-like, optional
    learn : path-like, optional
        An empty recording to learn the reference background from; without
        it the background is learnt from the whole recording first
        (:func:`~crowdscan.app.background.start_background`).
    progress : callable, optional
        ``progress("foreground", scans done, scans in the recording)``.

    Raises
    ------
    InputError
        A recording shorter than the learning time, and the errors of
        :func:`crowdscan.app.track`; nothing is written then.
    """
    out_dir = ensure_dir(out)
    method = config.pipeline.background
    with open_recording(recording, scanners_toml=scanners_toml) as rec:
        stage = ForegroundStage(config, rec.scanners)
        start_background(config, stage.model, rec, learn, progress)
        got = _Collected([s.name for s in rec.scanners])
        total, done = sum(rec.counts.values()), 0
        for frame in rec.frames():
            fg = stage.judge(frame.scans)
            got.add(frame, fg.masks, stage.points(frame, fg), stage.model)
            done += len(frame.scans)
            tell(progress, "foreground", done, total)
        ref = config.reference
        learn_time = (min(ref.bootstrap_time, ref.learn_time) if method == "reference"
                      else config.occupancy.learn_time)
        for name, n in got.seen.items():
            if not stage.model.ready(name):
                raise InputError(f"{where(recording, name)}too few scans to learn a background: "
                                 f"{n} scans end before the learning time "
                                 f"({learn_time} s) is over")
        write_foreground(out_dir / "foreground.npz", [s.name for s in rec.scanners], got.stamps,
                         got.ready, got.frames, got.scan_stamps)
    n_points = np.array([len(p) for p in got.frames])
    r = np.array(got.ready, dtype=bool)
    summary = ForegroundSummary(out_dir, str(recording), method, len(got.frames), int(r.sum()),
                                int(n_points.sum()),
                                float(n_points[r].mean()) if r.any() else 0.0)
    facts = {k: v for k, v in asdict(summary).items() if k != "out_dir"}
    atomic_write(out_dir / "foreground.toml", dumps_toml(facts))
    write_config_toml(out_dir, config.to_dict())
    return summary
