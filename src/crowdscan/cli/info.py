"""``crowdscan info RECORDING``: what is in a recording, per scanner (as a table or JSON)."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import click

from crowdscan.cli.base import handle_errors, main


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

    from crowdscan.app.recordings import info as run_info
    from crowdscan.cli.base import progress_bar

    with progress_bar() as progress:
        summary = run_info(recording, topics or None, scanners_toml=scanners_file,
                           progress=progress)
    if as_json:
        click.echo(json.dumps(summary, indent=2))
        return
    out = Console()
    m = summary["motion"]
    root = " (the root of /tf above the moving scanner)" if m["tf"] == "moving" else ""
    out.print(f"[bold]{summary['recording']}[/bold]  ({summary['storage']}), "
              f"fixed frame [bold]{summary['fixed_frame']}[/bold]{root}")
    out.print(f"duration {summary['duration_s']:.3f} s, {summary['scans']} scans")
    tf = {"moving": f"/tf moves {', '.join(m['moving_frames'])}",
          "static": "/tf static only", "none": "no /tf"}[m["tf"]]
    agree = "" if m["agreement"] is None else f", scans agree {m['agreement']:.2f}"
    out.print(f"platform [bold]{m['platform']}[/bold] ({tf}{agree})")
    out.print("topics:")
    for topic, msgtype in summary["topics"].items():
        out.print(f"  {topic}  [dim]{msgtype}[/dim]")
    out.print(_table(summary))
