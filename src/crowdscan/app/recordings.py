"""``crowdscan info``, ``simulate`` and ``export`` as library functions: recordings in and out.

- :func:`info` summarises a recording (every scan read once);
- :func:`simulate` writes a simulated recording with exact ground truth;
- :func:`export` writes a recording and a results folder's tracks as one
  ``.mcap`` for Foxglove / RViz 2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from crowdscan.app.common import Progress, tell
from crowdscan.errors import ConfigError
from crowdscan.export import ExportSummary, export_mcap
from crowdscan.io.atomic import writes_outputs
from crowdscan.io.motion import platform_of, tf_root
from crowdscan.io.rosbag import Recording, open_recording
from crowdscan.simulation import Simulation, make_scene, run_scene, write_simulation
from crowdscan.simulation.platform import PlatformRun, simulate_platform, write_platform
from crowdscan.types import IntArray, Scanner

GAP_FACTOR = 1.5
"""A stamp difference above 1.5 periods is a gap."""
MAX_CROWD = 500
"""The most people ``simulate crowd`` takes (docs/cli.md)."""


def _num(value: float) -> float | None:
    return value if math.isfinite(value) else None


@dataclass
class _ScanTally:
    """Per scanner: the stamps read and the counts of invalid and no-return beams."""

    stamps: dict[str, list[int]]
    nan: dict[str, int]
    noret: dict[str, int]
    total: int = 0


def _tally(rec: Recording, progress: Progress | None) -> _ScanTally:
    names = [s.name for s in rec.scanners]
    tally = _ScanTally({n: [] for n in names}, dict.fromkeys(names, 0), dict.fromkeys(names, 0))
    n_all = sum(rec.counts.values())
    for scan in rec.scans():
        name = scan.scanner.name
        tally.stamps[name].append(scan.stamp_ns)
        r = scan.ranges
        tally.nan[name] += int(np.count_nonzero(np.isnan(r)))
        tally.noret[name] += int(np.count_nonzero(np.isposinf(r)))
        tally.total += 1
        if tally.total % 256 == 0:
            tell(progress, "info", tally.total, n_all)
    return tally


def _gaps(t: IntArray) -> tuple[float, np.ndarray, int]:
    """(period, the gaps, the scans they hide) of one scanner's stamps."""
    d = np.diff(t) / 1e9
    period = float(np.median(d)) if d.size else math.nan
    gaps = d[d > GAP_FACTOR * period] if d.size else d
    missing = int(np.sum(np.round(gaps / period) - 1)) if gaps.size else 0
    return period, gaps, missing


def _scanner_info(s: Scanner, rec: Recording, tally: _ScanTally) -> dict[str, Any]:
    t = np.array(tally.stamps[s.name], dtype=np.int64)
    period, gaps, missing = _gaps(t)
    beams = max(t.size, 1) * s.n_beams
    return {
        "topic": s.name,
        "frame_id": s.frame_id,
        "beams": s.n_beams,
        "fov_deg": math.degrees(s.fov),
        "resolution_deg": math.degrees(s.resolution),
        "angle_min_deg": math.degrees(s.angle_min),
        "angle_max_deg": math.degrees(s.angle_max),
        "increment_sign": "+" if s.angle_increment > 0 else "-",
        "range_min": s.range_min,
        "range_max": s.range_max,
        "scan_time": s.scan_time,
        "rate_hz": _num(1.0 / period) if period > 0 else None,
        "period_s": _num(period),
        "pose": {"x": s.pose.x, "y": s.pose.y, "yaw": s.pose.yaw},
        "pose_source": s.pose_source,
        "scans": int(t.size),
        "messages": rec.counts[s.name],
        "first_time": t[0] / 1e9 if t.size else None,
        "last_time": t[-1] / 1e9 if t.size else None,
        "duration_s": (t[-1] - t[0]) / 1e9 if t.size else 0.0,
        "gaps": int(gaps.size),
        "longest_gap_s": float(gaps.max()) if gaps.size else 0.0,
        "missing_scans": missing,
        "duplicates_dropped": rec.duplicates[s.name],
        "reordered": rec.reordered[s.name],
        "invalid_fraction": tally.nan[s.name] / beams,
        "no_return_fraction": tally.noret[s.name] / beams,
    }


def collect_info(rec: Recording, progress: Progress | None = None) -> dict[str, Any]:
    """Read every scan of an open recording once and summarise it.

    Parameters
    ----------
    rec : Recording
    progress : callable, optional
        ``progress("info", scans read, scans in the recording)``, every 256 scans.

    Returns
    -------
    dict
        JSON-ready summary: recording, storage, fixed frame, topics, duration,
        and per scanner its geometry, rate, pose, scan count, gaps, missing
        scans, duplicates and invalid/no-return fractions; ``motion``: fixed
        or moving (:func:`crowdscan.io.motion.platform_of`: ``tf``,
        ``moving_frames``, ``agreement``, ``platform``).

    Notes
    -----
    The period of a scanner is the median difference of its stamps; a gap is
    a difference above ``1.5`` periods, and it hides ``round(diff / period) - 1``
    missing scans (counted as drops).
    """
    tally = _tally(rec, progress)
    all_stamps = [t for v in tally.stamps.values() for t in v]
    motion = platform_of(rec)
    return {
        "recording": str(rec.path),
        "storage": rec.storage,
        # what track places the scans in: a scanner moving in /tf hangs from its root
        "fixed_frame": tf_root(rec) if motion.tf == "moving" else rec.fixed_frame,
        "topics": dict(sorted(rec.topics.items())),
        "duration_s": (max(all_stamps) - min(all_stamps)) / 1e9 if all_stamps else 0.0,
        "scans": tally.total,
        "scanners": [_scanner_info(s, rec, tally) for s in rec.scanners],
        "motion": motion.as_dict(),
    }


def info(recording: str | PathLike[str], topics: Sequence[str] | None = None, *,
         scanners_toml: str | PathLike[str] | None = None,
         progress: Progress | None = None) -> dict[str, Any]:
    """Summarise ``recording`` (see :func:`collect_info`).

    Parameters
    ----------
    recording : path-like
        ROS1 ``.bag``, ROS2 bag folder or ``.mcap``.
    topics : sequence of str, optional
        Only these LaserScan topics (default: all).
    scanners_toml : path-like, optional
        Scanner poses (overrides ``/tf_static``).
    progress : callable, optional

    Raises
    ------
    InputError
        Everything the reader refuses (docs/cli.md, ``crowdscan info``).
    """
    with open_recording(recording, topics or None, scanners_toml=scanners_toml) as rec:
        return collect_info(rec, progress)


@dataclass(frozen=True)
class SimulateSummary:
    """What :func:`simulate` wrote: scans, scanners, frames and the most people at once.

    ``simulation`` is the run itself (scans, exact ground truth in memory).
    """

    out_dir: Path
    scene: str
    scans: int
    scanners: int
    frames: int
    peak: int
    simulation: Simulation = field(repr=False)


@writes_outputs("out")
def simulate(preset: str, out: str | PathLike[str], *, duration: float = 60.0, seed: int = 0,
             people: int | None = None, scanners: int | None = None,
             scene: str | PathLike[str] | None = None, mode: str | None = None,
             dense: bool = False, progress: Progress | None = None) -> SimulateSummary:
    """Simulate people walking past laser scanners; write the recording folder ``out``.

    Parameters
    ----------
    preset : str
        ``hall``, ``lab``, ``corridor``, ``crowd`` or ``random`` (the randomised
        family: ``seed`` draws the scene; ignored with ``scene``).
    out : path-like
        ``recording.mcap``, ``background.mcap``, ``scanners.toml``, ``gt.csv``,
        ``scene.toml``, ``truth.npz``.
    duration : float
        Simulated seconds.
    seed : int
        The same seed gives byte-identical files.
    people, scanners : int, optional
        Crowd size and number of scanners (the presets that take them).
    scene : path-like, optional
        A scene TOML instead of a preset.
    mode : {"legs", "bodies"}, optional
        ``random`` only (default legs).
    dense : bool
        ``random`` only: the dense sub-family.
    progress : callable, optional
        ``progress("simulating <scene>", …)`` while casting rays, then
        ``progress("writing <out>", …)``.

    Raises
    ------
    ConfigError
        Unknown preset, a bad scene file or duration, more people than fit, an
        option that does not apply to the preset, ``crowd`` with fewer than 1
        or more than :data:`MAX_CROWD` people.
    """
    if scene is None and preset == "crowd" and people is not None \
            and not 1 <= people <= MAX_CROWD:
        raise ConfigError(f"--people {people}: the crowd preset takes 1–{MAX_CROWD} people")
    sc = make_scene(preset, people=people, scanners=scanners, scene=scene, seed=seed,
                    mode=mode, dense=dense)
    cast = f"simulating {sc.name}"
    tell(progress, cast, 0, 0)
    sim = run_scene(sc, duration, seed, progress=lambda d, t: tell(progress, cast, d, t))
    write = f"writing {out}"
    write_simulation(sim, out, progress=lambda d, t: tell(progress, write, d, t))
    peak = max((s.stop - s.start for _, s in sim.gt.frames()), default=0)
    return SimulateSummary(Path(out), sc.name, len(sim.scans), len(sim.scanners),
                           len(sim.frames), peak, sim)


@writes_outputs("out")
def simulate_robot(out: str | PathLike[str], *, duration: float = 60.0, seed: int = 0,
                   progress: Progress | None = None) -> PlatformRun:
    """``crowdscan simulate robot``: a robot following a person through ``hall``'s crowd.

    Writes ``recording.mcap`` (scans, odometry on ``/tf``, leg_tracker labels in
    the scanner's frame) and ``gt.csv`` (the labelled people in the world
    frame) into ``out``: :mod:`crowdscan.simulation.platform`.
    """
    tell(progress, "simulating robot", 0, 0)
    run = simulate_platform(duration, seed)
    write_platform(run, out)
    return run


@writes_outputs("out", file=True)
def export(results_dir: str | PathLike[str], recording: str | PathLike[str],
           out: str | PathLike[str], *,
           scanners_toml: str | PathLike[str] | None = None,
           progress: Progress | None = None) -> ExportSummary:
    """``recording``'s LaserScans, ``/tf_static`` and the results' tracks as one ``.mcap``.

    See :func:`crowdscan.export.export_mcap` (the tracks become
    ``visualization_msgs/msg/MarkerArray`` messages on ``/crowdscan/tracks``);
    ``progress("export", scans written, scans in the recording)``.
    """
    return export_mcap(results_dir, recording, out, scanners_toml=scanners_toml,
                       progress=lambda d, t: tell(progress, "export", d, t))
