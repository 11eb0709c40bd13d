"""What the command functions share: the progress callback, the platform's defaults."""

from __future__ import annotations

from collections.abc import Callable

from crowdscan.config import Config
from crowdscan.io.motion import Motion, platform_of
from crowdscan.io.rosbag import Recording

Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: ``done`` of ``total`` units (scans, frames) of ``stage``;
``total`` is 0 when unknown.  The library never prints: the CLI draws a bar from it."""


def tell(progress: Progress | None, stage: str, done: int, total: int) -> None:
    """Call ``progress`` if there is one."""
    if progress is not None:
        progress(stage, done, total)


def for_platform(config: Config, rec: Recording) -> tuple[Config, Motion | None]:
    """``config`` for ``rec``'s platform (``[pipeline] platform``; :mod:`crowdscan.io.motion`).

    ``auto`` asks the recording; a ``moving`` platform gets ``background =
    "none"`` and, in legs mode, ``detector = "segments"``, with ``platform =
    "moving"`` recorded (so the written ``config.toml`` repeats the run).  A
    ``fixed`` platform keeps ``config`` as it is.  Returns the configuration
    and what the recording said (``None`` when not asked).
    """
    platform = config.pipeline.platform
    motion = platform_of(rec) if platform == "auto" else None
    if platform == "fixed" or (motion is not None and motion.platform == "fixed"):
        return config, motion
    detector = "segments" if config.pipeline.mode == "legs" else config.pipeline.detector
    return config.with_section("pipeline", platform="moving", background="none",
                               detector=detector), motion
