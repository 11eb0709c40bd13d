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
@click.option("--quiet", is_flag=True, help="No progress bar.")
@handle_errors
def simulate(preset: str, out_dir: Path, duration: float, seed: int, people: int | None,
             scanners: int | None, scene_file: Path | None, quiet: bool) -> None:
    """Simulate people walking past laser scanners: PRESET is hall, lab, corridor or crowd."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from crowdscan.errors import ConfigError
    from crowdscan.simulation import make_scene, run_scene, write_simulation

    if not duration > 0:
        raise ConfigError(f"--duration {duration}: must be > 0")
    scene = make_scene(preset, people=people, scanners=scanners, scene=scene_file)
    console = Console(stderr=True)
    with Progress("[progress.description]{task.description}", BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), console=console,
                  disable=quiet, transient=False) as bar:
        cast = bar.add_task(f"simulating {scene.name}", total=None)

        def on_cast(done: int, total: int) -> None:
            bar.update(cast, completed=done, total=total)

        sim = run_scene(scene, duration, seed, progress=on_cast)
        write = bar.add_task(f"writing {out_dir}", total=len(sim.scans))

        def on_write(done: int, total: int) -> None:
            bar.update(write, completed=done, total=total)

        write_simulation(sim, out_dir, progress=on_write)
    peak = max((s.stop - s.start for _, s in sim.gt.frames()), default=0)
    console.print(f"{len(sim.scans)} scans of {len(sim.scanners)} scanners, "
                  f"{len(sim.frames)} frames, up to {peak} people at once → {out_dir}",
                  soft_wrap=True)
