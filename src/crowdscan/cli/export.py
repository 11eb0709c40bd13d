"""``crowdscan export RESULTS_DIR RECORDING --mcap OUT.mcap``: one file for Foxglove / RViz 2."""

from __future__ import annotations

from pathlib import Path

import click

from crowdscan.cli.base import handle_errors, main


@main.command()
@click.argument("results_dir", type=click.Path(path_type=Path))
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--mcap", "out", required=True, type=click.Path(path_type=Path),
              help="Output .mcap file (ROS2, replaced atomically).")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML, when the recording has no /tf_static.")
@handle_errors
def export(results_dir: Path, recording: Path, out: Path, scanners_toml: Path | None) -> None:
    """Write RECORDING's LaserScans, /tf_static and RESULTS_DIR's tracks as MarkerArrays.

    The tracks (tracks.csv) become visualization_msgs/msg/MarkerArray messages
    on /crowdscan/tracks, one per frame: a cylinder per person, a velocity
    arrow and an id label.  Open OUT.mcap in Foxglove, or play it with
    `ros2 bag play` and view it in RViz 2 (fixed frame: the recording's).
    """
    from crowdscan.app.recordings import export as run_export
    from crowdscan.cli.base import progress_bar

    with progress_bar() as progress:
        summary = run_export(results_dir, recording, out, scanners_toml=scanners_toml,
                             progress=progress)
    click.echo(f"wrote {summary.path}")
    for topic, n in summary.messages.items():
        kind = ("visualization_msgs/msg/MarkerArray" if topic == "/crowdscan/tracks"
                else "tf2_msgs/msg/TFMessage" if topic == "/tf_static"
                else "sensor_msgs/msg/LaserScan")
        click.echo(f"  {topic:<22} {n:>7} × {kind}")
    click.echo(f"  {summary.tracks} track ids over {summary.frames} frames")
