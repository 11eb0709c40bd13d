"""``crowdscan info RECORDING``: what is in a recording, per scanner."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from crowdscan.cli.base import handle_errors, main

if TYPE_CHECKING:
    from crowdscan.io.rosbag import Recording

GAP_FACTOR = 1.5  # a stamp difference above 1.5 periods is a gap


def _num(value: float) -> float | None:
    return value if math.isfinite(value) else None


def collect_info(rec: Recording, progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Read every scan once and summarise the recording.

    Parameters
    ----------
    rec : Recording
    progress : callable, optional
        Called with the number of scans read so far, every 256 scans.

    Returns
    -------
    dict
        JSON-ready summary: recording, storage, fixed frame, topics, duration,
        and per scanner its geometry, rate, pose, scan count, gaps, missing
        scans, duplicates and invalid/no-return fractions.

    Notes
    -----
    The period of a scanner is the median difference of its stamps; a gap is
    a difference above ``1.5`` periods, and it hides ``round(diff / period) - 1``
    missing scans (counted as drops).
    """
    import numpy as np

    names = [s.name for s in rec.scanners]
    stamps: dict[str, list[int]] = {n: [] for n in names}
    nan = dict.fromkeys(names, 0)
    noret = dict.fromkeys(names, 0)
    total = 0
    for scan in rec.scans():
        name = scan.scanner.name
        stamps[name].append(scan.stamp_ns)
        r = scan.ranges
        nan[name] += int(np.count_nonzero(np.isnan(r)))
        noret[name] += int(np.count_nonzero(np.isposinf(r)))
        total += 1
        if progress is not None and total % 256 == 0:
            progress(total)
    scanners: list[dict[str, Any]] = []
    all_stamps = [t for v in stamps.values() for t in v]
    for s in rec.scanners:
        t = np.array(stamps[s.name], dtype=np.int64)
        d = np.diff(t) / 1e9
        period = float(np.median(d)) if d.size else math.nan
        gaps = d[d > GAP_FACTOR * period] if d.size else d
        missing = int(np.sum(np.round(gaps / period) - 1)) if gaps.size else 0
        beams = max(t.size, 1) * s.n_beams
        scanners.append({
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
            "invalid_fraction": nan[s.name] / beams,
            "no_return_fraction": noret[s.name] / beams,
        })
    return {
        "recording": str(rec.path),
        "storage": rec.storage,
        "fixed_frame": rec.fixed_frame,
        "topics": dict(sorted(rec.topics.items())),
        "duration_s": (max(all_stamps) - min(all_stamps)) / 1e9 if all_stamps else 0.0,
        "scans": total,
        "scanners": scanners,
    }


def _table(info: dict[str, Any]) -> Any:
    from rich.table import Table

    def f(value: Any, fmt: str) -> str:
        return "—" if value is None else format(value, fmt)

    table = Table(title="scanners", show_header=True)
    table.add_column("", style="bold")
    for s in info["scanners"]:
        table.add_column(s["topic"])
    rows: list[tuple[str, Callable[[dict[str, Any]], str]]] = [
        ("frame_id", lambda s: s["frame_id"]),
        ("beams", lambda s: str(s["beams"])),
        ("FOV", lambda s: f"{s['fov_deg']:.2f}° ({s['angle_min_deg']:.2f}° … "
                          f"{s['angle_max_deg']:.2f}°)"),
        ("resolution", lambda s: f"{s['resolution_deg']:.4f}° ({s['increment_sign']})"),
        ("rate", lambda s: f"{f(s['rate_hz'], '.3f')} Hz"),
        ("range", lambda s: f"{s['range_min']:.3f} … {s['range_max']:.3f} m"),
        ("pose (x, y, yaw)", lambda s: f"{s['pose']['x']:.3f} m, {s['pose']['y']:.3f} m, "
                                       f"{math.degrees(s['pose']['yaw']):.2f}°"),
        ("pose source", lambda s: s["pose_source"]),
        ("scans", lambda s: str(s["scans"])),
        ("duration", lambda s: f"{s['duration_s']:.3f} s"),
        ("gaps > 1.5 periods", lambda s: f"{s['gaps']} (longest {s['longest_gap_s']:.3f} s)"),
        ("missing scans", lambda s: str(s["missing_scans"])),
        ("duplicates dropped", lambda s: str(s["duplicates_dropped"])),
        ("reordered", lambda s: str(s["reordered"])),
        ("invalid returns", lambda s: f"{100 * s['invalid_fraction']:.2f} %"),
        ("no return (+inf)", lambda s: f"{100 * s['no_return_fraction']:.2f} %"),
    ]
    for label, cell in rows:
        table.add_row(label, *(cell(s) for s in info["scanners"]))
    return table


@main.command()
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--topic", "topics", multiple=True, metavar="TOPIC",
              help="LaserScan topic to use (repeatable; default: all).")
@click.option("--scanners", "scanners_file", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML file (overrides /tf_static).")
@handle_errors
def info(recording: Path, as_json: bool, topics: Sequence[str],
         scanners_file: Path | None) -> None:
    """Summarise RECORDING (ROS1 .bag, ROS2 folder or .mcap): topics, scanners, rates, gaps."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from crowdscan.io.rosbag import open_recording

    with open_recording(recording, topics or None, scanners_toml=scanners_file) as rec:
        err = Console(stderr=True)
        with Progress(TextColumn("reading scans"), BarColumn(), MofNCompleteColumn(),
                      console=err, transient=True, disable=not err.is_terminal) as bar:
            task = bar.add_task("scans", total=sum(rec.counts.values()))
            summary = collect_info(rec, lambda n: bar.update(task, completed=n))
    if as_json:
        click.echo(json.dumps(summary, indent=2))
        return
    out = Console()
    out.print(f"[bold]{summary['recording']}[/bold]  ({summary['storage']}), "
              f"fixed frame [bold]{summary['fixed_frame']}[/bold]")
    out.print(f"duration {summary['duration_s']:.3f} s, {summary['scans']} scans")
    out.print("topics:")
    for topic, msgtype in summary["topics"].items():
        out.print(f"  {topic}  [dim]{msgtype}[/dim]")
    out.print(_table(summary))
