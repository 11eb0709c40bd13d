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
              help="TOML with a [registration] and/or [background.reference] table.")
def register(recording: Path, initial: Path, out: Path, max_scans: int,
             config: Path | None) -> None:
    """Refine scanner poses by ICP on the static background and a pose-graph adjustment.

    The first scanner of the initial file stays where it is; the others move.
    Prints the residual of every pair of scanners.
    """
    from crowdscan.background import ReferenceParams
    from crowdscan.io.rosbag import open_recording
    from crowdscan.io.scanners import load_scanners_toml, write_scanners_toml
    from crowdscan.params import params_from_dict
    from crowdscan.registration import RegistrationParams, register_scans
    from crowdscan.tomlio import load_toml
    from crowdscan.types import Scan

    reg_params, bg_params = RegistrationParams(), ReferenceParams()
    if config is not None:
        table = load_toml(config)
        reg_params = params_from_dict(RegistrationParams, table.get("registration", {}),
                                      "registration")
        bg_params = params_from_dict(ReferenceParams,
                                     table.get("background", {}).get("reference", {}),
                                     "background.reference")
    fixed_frame, poses = load_scanners_toml(initial)
    order = list(poses)
    with open_recording(recording, scanners_toml=initial) as rec:
        by_name = {s.name: s for s in rec.scanners}
        scanners = [by_name[name] for name in order]     # anchor = first of the initial file
        kept: list[Scan] = []
        counts = dict.fromkeys(order, 0)
        for scan in rec.scans():
            name = scan.scanner.name
            if counts[name] < max_scans:
                kept.append(scan)
                counts[name] += 1
            if all(c >= max_scans for c in counts.values()):
                break
    result = register_scans(scanners, kept, reg_params, bg_params, anchor=0)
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
    write_scanners_toml(out, result.scanners, fixed_frame or "world")
    click.echo(f"wrote {out}")
