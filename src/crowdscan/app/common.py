"""What the command functions share: the progress callback."""

from __future__ import annotations

from collections.abc import Callable

Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: ``done`` of ``total`` units (scans, frames) of ``stage``;
``total`` is 0 when unknown.  The library never prints: the CLI draws a bar from it."""


def tell(progress: Progress | None, stage: str, done: int, total: int) -> None:
    """Call ``progress`` if there is one."""
    if progress is not None:
        progress(stage, done, total)
