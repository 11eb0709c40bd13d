"""Static / dynamic separation of laser returns (SPEC.md §2.1–§2.2).

Two interchangeable models share one protocol, :class:`BackgroundModel`:

- :class:`~crowdscan.background.reference.ReferenceBackground` — a per-beam
  background range learned once from a window of scans ([C] §3);
- :class:`~crowdscan.background.occupancy.OccupancyBackground` — [R] §3's
  adaptive polar occupancy grid, which follows a changing scene.

Both keep one state per scanner, keyed by :attr:`Scanner.name`, and both
report **no** foreground for a scanner while it is still learning
(``ready(name)`` is False): a streaming model cannot judge the first scans
retroactively, and flooding the detectors with a whole room of "dynamic"
walls would be worse than a short blind start.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, Protocol, runtime_checkable

from crowdscan.background.occupancy import OccupancyBackground, OccupancyParams
from crowdscan.background.reference import ReferenceBackground, ReferenceParams
from crowdscan.errors import ConfigError
from crowdscan.types import BoolArray, Scan, Scanner

__all__ = [
    "BackgroundModel",
    "OccupancyBackground",
    "OccupancyParams",
    "ReferenceBackground",
    "ReferenceParams",
    "make_background",
]


@runtime_checkable
class BackgroundModel(Protocol):
    """What the pipeline needs from a static/dynamic separator."""

    def foreground(self, scan: Scan) -> BoolArray:
        """(n_beams,) True where the return is dynamic (moving).

        Only finite ranges can be True.  Updates the model's adaptive state
        (learning window, occupancy grid); call it once per scan, in time order.
        """
        ...

    def static(self, scan: Scan) -> BoolArray:
        """(n_beams,) True where the return lies on the static background.

        Does not update the model (for registration and plots).
        """
        ...

    def ready(self, scanner: str) -> bool:
        """False while the model of ``scanner`` is still learning."""
        ...


def make_background(
    method: Literal["reference", "occupancy"],
    scanners: Sequence[Scanner],
    params: ReferenceParams | OccupancyParams | None = None,
) -> BackgroundModel:
    """Build the background model ``method`` for ``scanners``.

    Parameters
    ----------
    method : {"reference", "occupancy"}
    scanners : sequence of Scanner
        The recording's scanners (names must be unique).
    params : ReferenceParams or OccupancyParams, optional
        Must match ``method``; ``None`` takes the defaults.

    Raises
    ------
    ConfigError
        Unknown method, or parameters of the other method.
    """
    if method == "reference":
        if params is not None and not isinstance(params, ReferenceParams):
            raise ConfigError(f"background method 'reference' needs ReferenceParams, "
                              f"got {type(params).__name__}")
        return ReferenceBackground(scanners, params)
    if method == "occupancy":
        if params is not None and not isinstance(params, OccupancyParams):
            raise ConfigError(f"background method 'occupancy' needs OccupancyParams, "
                              f"got {type(params).__name__}")
        return OccupancyBackground(scanners, params)
    raise ConfigError(f"background method {method!r}: expected 'reference' or 'occupancy'")
