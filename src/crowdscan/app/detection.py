"""``crowdscan detect`` as a library function: the legs detectors over a recording.

:func:`detect` runs the pipeline's :class:`~crowdscan.pipeline.ForegroundStage`
(without the range margin: the background model's foreground as it is) and
:class:`~crowdscan.pipeline.LegsDetector` over every frame and writes
``detections.csv`` and ``config.toml``.  No tracker, so no frame is skipped.
"""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from pathlib import Path

from crowdscan.app.background import start_background
from crowdscan.app.common import Progress, for_platform, tell
from crowdscan.config import Config
from crowdscan.errors import located
from crowdscan.io.atomic import ensure_dir, writes_outputs
from crowdscan.io.detections import write_detections_csv
from crowdscan.io.results import write_config_toml
from crowdscan.io.rosbag import open_recording
from crowdscan.pipeline import ForegroundStage, LegsDetector
from crowdscan.types import Detections


@dataclass(frozen=True)
class DetectSummary:
    """What :func:`detect` did: frames, detections and how many of them are ``new``."""

    out_dir: Path
    detector: str
    frames: int
    detections: int
    new: int


@located("recording")
@writes_outputs("out")
def detect(config: Config, recording: str | PathLike[str], out: str | PathLike[str], *,
           scanners_toml: str | PathLike[str] | None = None,
           learn: str | PathLike[str] | None = None,
           progress: Progress | None = None) -> DetectSummary:
    """Detect feet (or clusters) in every frame of ``recording``; write ``detections.csv``.

    Parameters
    ----------
    config : Config
        ``[pipeline] background`` and ``detector`` (accumulation or
        clustering), ``[background.<method>]``, ``[legs.accumulation]`` /
        ``[legs.clustering]``; written as ``config.toml``.
    recording : path-like
    out : path-like
        Results folder: ``detections.csv``, ``config.toml``.
    scanners_toml : path-like, optional
    learn : path-like, optional
        An empty recording to learn the reference background from; without
        it the background is learnt from the whole recording first
        (:func:`~crowdscan.app.background.start_background`).
    progress : callable, optional
        ``progress("detect", scans done, scans in the recording)``.

    Raises
    ------
    InputError, ConfigError
        As :func:`crowdscan.app.track`; nothing is left in ``out`` then.
    """
    out_dir = ensure_dir(out)
    results: list[Detections] = []
    with open_recording(recording, scanners_toml=scanners_toml) as rec:
        config, _ = for_platform(config, rec)
        stage = ForegroundStage(config, rec.scanners)
        start_background(config, stage.model, rec, learn, progress)
        detector = LegsDetector(config, rec.scanners)
        total, done = sum(rec.counts.values()), 0
        for frame in rec.frames():
            fg = stage.judge(frame.scans)
            results.append(detector.frame_step(stage, frame, fg, stage.points(frame, fg)))
            done += len(frame.scans)
            tell(progress, "detect", done, total)
        write_detections_csv(out_dir / "detections.csv", results)
        write_config_toml(out_dir, config.to_dict())
    return DetectSummary(out_dir, config.pipeline.detector, len(results),
                         sum(len(d) for d in results), sum(int(d.new.sum()) for d in results))
