"""``crowdscan simulate PRESET --out DIR``: a simulated recording with ground truth."""

from __future__ import annotations

from pathlib import Path

import click

from crowdscan.cli.base import handle_errors, main


@main.command()
@click.argument("preset", metavar="PRESET")
@click.option("--out", "out_dir", required=True, type=click.Path(path_type=Path),
              help="Output folder (recording.mcap, scanners.toml, gt.csv, scene.toml, truth.npz).")
@click.option("--duration", type=float, default=60.0, show_default=True,
              help="Simulated seconds.")
@click.option("--seed", type=int, default=0, show_default=True,
              help="Random seed; the same seed gives byte-identical files.")
@click.option("--people", type=int, default=None,
              help="Crowd size (crowd model presets) or number of replayed people.")
@click.option("--scanners", type=int, default=None, help="Number of scanners.")
@click.option("--scene", "scene_file", type=click.Path(path_type=Path), default=None,
              help="Scene TOML file instead of a preset (PRESET is then ignored).")
@click.option("--mode", type=str, default=None,
              help="random only: legs (ankle height, default) or bodies (waist height).")
@click.option("--dense", is_flag=True,
              help="random only: the dense sub-family (4 corner scanners, 0.3-0.4 people/m²).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@handle_errors
def simulate(preset: str, out_dir: Path, duration: float, seed: int, people: int | None,
             scanners: int | None, scene_file: Path | None, mode: str | None, dense: bool,
             quiet: bool) -> None:
    """Simulate people walking past laser scanners: PRESET is hall, lab, corridor, crowd,
    random (a scene of the randomised family, drawn from --seed) or robot (a moving
    platform following a person through hall's crowd)."""
    from crowdscan.app.recordings import simulate as run_simulate
    from crowdscan.cli.base import progress_bar
    from crowdscan.errors import ConfigError

    if not duration > 0:
        raise ConfigError(f"--duration {duration}: must be > 0")
    if preset == "robot" and scene_file is None:
        _robot(out_dir, duration, seed, quiet, people, scanners, mode, dense)
        return
    with progress_bar(transient=False, disable=quiet) as progress:
        s = run_simulate(preset, out_dir, duration=duration, seed=seed, people=people,
                         scanners=scanners, scene=scene_file, mode=mode, dense=dense,
                         progress=progress)
    click.echo(f"{s.scans} scans of {s.scanners} scanners, {s.frames} frames, up to {s.peak} "
               f"people at once → {s.out_dir}", err=True)


def _robot(out_dir: Path, duration: float, seed: int, quiet: bool, *unused: object) -> None:
    """``simulate robot``: the moving-platform preset."""
    from crowdscan.app.recordings import simulate_robot
    from crowdscan.cli.base import progress_bar

    if any(u not in (None, False) for u in unused):
        raise click.UsageError("robot takes --duration and --seed only")
    with progress_bar(transient=False, disable=quiet) as progress:
        run = simulate_robot(out_dir, duration=duration, seed=seed, progress=progress)
    click.echo(f"{len(run.scans)} scans of a moving scanner following person {run.followed}, "
               f"{run.label_id.size} labels → {out_dir}", err=True)
