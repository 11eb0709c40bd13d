"""What the command functions share: the progress callback, the platform's defaults."""

from __future__ import annotations

from collections.abc import Callable

from crowdscan.config import Config
from crowdscan.io.motion import Motion, placement_by_tf, platform_of, tf_motion
from crowdscan.io.rosbag import Recording

#: the backgrounds that hold on a moving platform (the others are per beam: fixed scanners)
MOVING_BACKGROUNDS = ("none", "world")

Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: ``done`` of ``total`` units (scans, frames) of ``stage``;
``total`` is 0 when unknown.  The library never prints: the CLI draws a bar from it."""


def tell(progress: Progress | None, stage: str, done: int, total: int) -> None:
    """Call ``progress`` if there is one."""
    if progress is not None:
        progress(stage, done, total)


def for_platform(config: Config, rec: Recording, fixed_frame: str | None = None
                 ) -> tuple[Config, Motion | None]:
    """``config`` for ``rec``'s platform (``[pipeline] platform``; :mod:`crowdscan.io.motion`).

    ``auto`` asks the recording; a ``moving`` platform gets ``background =
    "none"`` and, in legs mode, ``detector = "segments"``, with ``platform =
    "moving"`` recorded (so the written ``config.toml`` repeats the run).  A
    ``fixed`` platform keeps ``config`` as it is.  When ``/tf`` moves a
    scanner (or ``fixed_frame`` is given), ``rec`` is placed by it
    (:func:`~crowdscan.io.motion.placement_by_tf`, in ``fixed_frame``,
    default the tf root).  Returns the configuration and what the recording
    said (``None`` when not asked).
    """
    platform = config.pipeline.platform
    motion = platform_of(rec) if platform == "auto" else None
    moving_tf = motion.tf == "moving" if motion is not None else (
        platform == "moving" and tf_motion(rec)[0] == "moving")
    if moving_tf or fixed_frame is not None:
        rec.place(*placement_by_tf(rec, fixed_frame))
    if platform == "fixed" or (motion is not None and motion.platform == "fixed"):
        return config, motion
    detector = "segments" if config.pipeline.mode == "legs" else config.pipeline.detector
    background = config.pipeline.background
    if background not in MOVING_BACKGROUNDS:   # a fixed scanner's per-beam background
        background = "world" if moving_tf else "none"
    return config.with_section("pipeline", platform="moving", background=background,
                               detector=detector), motion
