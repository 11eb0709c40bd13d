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
walls would be worse than a short blind start (the reference background's
is ``bootstrap_time``, 1 s; the grid's ``learn_time``).

A recording file need not start blind: :func:`learn_whole` is the first pass
over the whole recording, after which either model judges its first scan.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from os import PathLike
from typing import Literal, Protocol, runtime_checkable

from crowdscan.background.none import NoBackground
from crowdscan.background.occupancy import OccupancyBackground, OccupancyParams
from crowdscan.background.reference import ReferenceBackground, ReferenceParams
from crowdscan.background.worldgrid import WorldGridBackground, WorldGridParams
from crowdscan.errors import ConfigError, InputError
from crowdscan.io.rosbag import open_recording
from crowdscan.types import BoolArray, Scan, Scanner

__all__ = [
    "BackgroundModel",
    "NoBackground",
    "OccupancyBackground",
    "OccupancyParams",
    "ReferenceBackground",
    "ReferenceParams",
    "WorldGridBackground",
    "WorldGridParams",
    "learn_from_recording",
    "learn_whole",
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
    method: Literal["reference", "occupancy", "none", "world"],
    scanners: Sequence[Scanner],
    params: ReferenceParams | OccupancyParams | WorldGridParams | None = None,
) -> BackgroundModel:
    """Build the background model ``method`` for ``scanners``.

    Parameters
    ----------
    method : {"reference", "occupancy", "none", "world"}
        ``none``: every valid return is foreground (:class:`NoBackground`;
        ``params`` ignored); ``world``: the world grid of a moving platform
        (:class:`~crowdscan.background.worldgrid.WorldGridBackground`).
    scanners : sequence of Scanner
        The recording's scanners (names must be unique).
    params : ReferenceParams, OccupancyParams or WorldGridParams, optional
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
    if method == "none":
        return NoBackground(scanners)
    if method == "world":
        if params is not None and not isinstance(params, WorldGridParams):
            raise ConfigError(f"background method 'world' needs WorldGridParams, "
                              f"got {type(params).__name__}")
        return WorldGridBackground(scanners, params)
    raise ConfigError(f"background method {method!r}: expected 'reference', 'occupancy', "
                      "'none' or 'world'")


def learn_from_recording(model: BackgroundModel, path: str | PathLike[str],
                         scanners: Sequence[Scanner]) -> None:
    """Learn a reference background from a separate (empty) recording of the same scanners.

    The scans of ``path`` are re-attached to ``scanners`` (the recording being
    processed), so poses come from that recording and only the topics and beam
    geometry need to agree.

    Raises
    ------
    InputError
        ``model`` is not a reference background, the recordings' scanners
        differ (names or beam counts), or too few scans to learn.
    """
    if not isinstance(model, ReferenceBackground):
        raise InputError(f"{path}: learning from an empty recording needs the reference "
                         "background, not the occupancy grid (which adapts by itself)")
    by_name = {s.name: s for s in scanners}
    with open_recording(path) as empty:
        other = {s.name: s for s in empty.scanners}
        if set(other) != set(by_name):
            raise InputError(f"{path}: scanners {sorted(other)} differ from those of the "
                             f"recording: {sorted(by_name)}")
        for name, scanner in other.items():
            if scanner.n_beams != by_name[name].n_beams:
                raise InputError(f"{path}: topic {name}: {scanner.n_beams} beams, the "
                                 f"recording has {by_name[name].n_beams}")
        try:
            model.learn(Scan(by_name[s.scanner.name], s.stamp_ns, s.ranges, s.index)
                        for s in empty.scans())
        except InputError as err:   # the model names the topic; the file is this one
            if not str(err).startswith("topic "):
                raise
            raise InputError(f"{path}: {err}") from err


def learn_whole(model: BackgroundModel, scans: Iterable[Scan],
                params: ReferenceParams | None = None) -> None:
    """The first pass over a whole recording: ``model`` judges its first scan.

    Parameters
    ----------
    model : BackgroundModel
        A reference background (:meth:`ReferenceBackground.learn_whole`) or an
        occupancy grid, which is primed (:meth:`OccupancyBackground.prime`)
        with the reference background's first pass.
    scans : iterable of Scan
        Every scan of the recording in time order (read once; evenly
        subsampled to ``whole_scans`` per scanner).
    params : ReferenceParams, optional
        The first pass's parameters for an occupancy grid (default: the
        defaults); a reference background uses its own.

    Raises
    ------
    InputError
        Too few scans (``min_scans``), all returns invalid, unknown scanners.
    """
    if isinstance(model, ReferenceBackground):
        model.learn_whole(scans)
        return
    if isinstance(model, NoBackground | WorldGridBackground):
        return   # nothing to learn ahead (the world grid: worldgrid's docstring)
    if not isinstance(model, OccupancyBackground):
        raise InputError(f"no first pass for a {type(model).__name__}")
    first = ReferenceBackground(model.scanners, params)
    first.learn_whole(scans)
    for scanner in model.scanners:
        if first.ready(scanner.name):
            model.prime(scanner.name, first.background(scanner.name), first.period(scanner.name))
