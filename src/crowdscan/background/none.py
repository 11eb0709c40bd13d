"""No background: every valid return is foreground (a moving platform, SPEC.md §2 does not apply).

On a platform without odometry the world moves in the scanner's frame, so a
per-beam or per-cell background would learn nothing that holds; the detector
then decides by shape alone (:mod:`crowdscan.legs.segments`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from crowdscan.types import BoolArray, Scan, Scanner


class NoBackground:
    """The :class:`~crowdscan.background.BackgroundModel` of ``[pipeline] background = "none"``."""

    def __init__(self, scanners: Sequence[Scanner]) -> None:
        self.scanners = tuple(scanners)

    def foreground(self, scan: Scan) -> BoolArray:
        """(n_beams,) True for every finite return."""
        return np.isfinite(scan.ranges)

    def static(self, scan: Scan) -> BoolArray:
        """(n_beams,) all False: nothing is known to be static."""
        return np.zeros(scan.ranges.shape[0], bool)

    def ready(self, scanner: str) -> bool:
        """Always True: nothing to learn."""
        return True
