"""``crowdscan register`` as a library function: refined scanner poses from a recording.

:func:`register` reads the first scans of each scanner, registers them
(:func:`crowdscan.registration.register_scans` with ``[registration]`` and
``[background.reference]``) with the first scanner of the initial poses held
fixed, and writes the refined poses as a scanners TOML.  It writes no
``config.toml``: its output is one file, which may sit beside another run's
results.
"""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from pathlib import Path

from crowdscan.config import Config
from crowdscan.errors import located
from crowdscan.io.atomic import writes_outputs
from crowdscan.io.rosbag import open_recording
from crowdscan.io.scanners import load_scanners_toml, write_scanners_toml
from crowdscan.registration import Registration, register_scans
from crowdscan.types import Scan, Scanner


@dataclass(frozen=True)
class RegisterSummary:
    """The poses before (``initial``, anchor first) and the registration's result."""

    out: Path
    initial: tuple[Scanner, ...]
    result: Registration


@located("recording")
@writes_outputs("out", file=True)
def register(config: Config, recording: str | PathLike[str], initial: str | PathLike[str],
             out: str | PathLike[str], *, scans: int = 300) -> RegisterSummary:
    """Refine the poses of ``initial`` by ICP on the static background and a pose graph.

    Parameters
    ----------
    config : Config
        ``[registration]`` and ``[background.reference]``.
    recording : path-like
    initial : path-like
        Scanners TOML with the initial guess of every pose; its first
        scanner is the anchor.
    out : path-like
        The registered poses (scanners TOML, same fixed frame), written atomically.
    scans : int
        Scans per scanner, from the start, to learn the static background from.

    Raises
    ------
    InputError
        The recording and the initial file disagree on the scanners, and the
        errors of :func:`~crowdscan.registration.register` (no output then).
    """
    fixed_frame, poses = load_scanners_toml(initial)
    order = list(poses)
    with open_recording(recording, scanners_toml=initial) as rec:
        by_name = {s.name: s for s in rec.scanners}
        scanners = [by_name[name] for name in order]     # anchor = first of the initial file
        kept: list[Scan] = []
        counts = dict.fromkeys(order, 0)
        for scan in rec.scans():
            name = scan.scanner.name
            if counts[name] < scans:
                kept.append(scan)
                counts[name] += 1
            if all(c >= scans for c in counts.values()):
                break
    result = register_scans(scanners, kept, config.registration, config.reference, anchor=0)
    write_scanners_toml(out, result.scanners, fixed_frame or "world")
    return RegisterSummary(Path(out), tuple(scanners), result)
