"""``crowdscan foreground RECORDING --method reference|occupancy --out DIR``."""

from __future__ import annotations

from pathlib import Path

import click

from crowdscan.cli.base import handle_errors, main


@main.command()
@handle_errors
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--method", type=click.Choice(["reference", "occupancy"]), default=None,
              help="Static/dynamic separation (SPEC.md §2.1 / §2.2) [default: [pipeline] "
                   "background of --config, else reference].")
@click.option("--out", "out", type=click.Path(path_type=Path), required=True,
              help="Output folder: foreground.npz, foreground.toml and config.toml.")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML (default: the recording's /tf_static).")
@click.option("--learn", "learn", type=click.Path(path_type=Path), default=None,
              help="Learn the reference background from this (empty) recording instead of "
                   "from the recording itself.")
@click.option("--no-first-pass", "no_first_pass", is_flag=True,
              help="Without --learn: process the file as a live stream (background learned "
                   "from its first second on) instead of learning it from the whole "
                   "recording first ([pipeline] first_pass = false).")
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="Configuration TOML (the layout of config.toml; this command reads "
                   "[pipeline] background and [background.*]).")
def foreground(recording: Path, method: str | None, out: Path, scanners_toml: Path | None,
               learn: Path | None, no_first_pass: bool, config: Path | None) -> None:
    """Write the moving (foreground) returns of every frame, in the world frame."""
    from crowdscan.app.background import foreground as run_foreground
    from crowdscan.cli.base import load_config, progress_bar
    from crowdscan.errors import InputError

    cfg = load_config(config, background=method,
                      first_pass=False if no_first_pass else None)
    if learn is not None and cfg.pipeline.background != "reference":
        raise InputError(f"{learn}: --learn is for --method reference only")
    with progress_bar() as progress:
        s = run_foreground(cfg, recording, out, scanners_toml=scanners_toml, learn=learn,
                           progress=progress)
    click.echo(f"{s.out_dir / 'foreground.npz'}: {s.frames} frames ({s.ready_frames} after "
               f"learning), {s.points} foreground points, "
               f"{s.points_per_ready_frame:.1f} per frame after learning")
