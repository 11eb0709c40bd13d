"""``crowdscan register RECORDING --initial scanners.toml --out registered.toml``."""

from __future__ import annotations

import math
from pathlib import Path

import click

from crowdscan.cli.base import handle_errors, main


@main.command()
@handle_errors
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--initial", type=click.Path(path_type=Path), required=True,
              help="Scanners TOML with the initial guess of every pose.")
@click.option("--out", "out", type=click.Path(path_type=Path), required=True,
              help="Registered poses, scanners TOML format (same fixed frame).")
@click.option("--scans", "max_scans", type=click.IntRange(min=1), default=300,
              show_default=True,
              help="Scans per scanner (from the start) to learn the static background from.")
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="Configuration TOML (the layout of config.toml; this command reads "
                   "[registration] and [background.reference]).")
def register(recording: Path, initial: Path, out: Path, max_scans: int,
             config: Path | None) -> None:
    """Refine scanner poses by ICP on the static background and a pose-graph adjustment.

    The first scanner of the initial file stays where it is; the others move.
    Prints the residual of every pair of scanners.
    """
    from crowdscan.app.registration import register as run_register
    from crowdscan.cli.base import load_config

    summary = run_register(load_config(config), recording, initial, out, scans=max_scans)
    scanners, result = summary.initial, summary.result
    click.echo(f"anchor: {scanners[0].name} (held fixed)")
    click.echo(f"{'pair':<32} {'matched':>7} {'overlap':>8} {'ICP rms':>9} "
               f"{'resid xy':>9} {'resid yaw':>10}  status")
    for pr in result.pairs:
        a, b = scanners[pr.i].name, scanners[pr.j].name
        status = "ok" if pr.accepted else f"dropped: {pr.reason}"
        rxy = f"{100 * pr.residual_xy:.2f} cm" if pr.accepted else "—"
        ryaw = f"{math.degrees(pr.residual_yaw):.3f}°" if pr.accepted else "—"
        click.echo(f"{a + ' ↔ ' + b:<32} {pr.matched:>7} {100 * pr.overlap:>7.1f}% "
                   f"{100 * pr.rms:>6.2f} cm {rxy:>9} {ryaw:>10}  {status}")
    for s0, s1 in zip(scanners, result.scanners, strict=True):
        dx, dy = s1.pose.x - s0.pose.x, s1.pose.y - s0.pose.y
        dyaw = math.degrees(math.remainder(s1.pose.yaw - s0.pose.yaw, 2 * math.pi))
        click.echo(f"{s1.name}: x {s1.pose.x:.4f} m, y {s1.pose.y:.4f} m, yaw "
                   f"{math.degrees(s1.pose.yaw):.3f}°  (moved {100 * math.hypot(dx, dy):.1f} cm, "
                   f"{dyaw:+.2f}°)")
    click.echo(f"wrote {summary.out}")
