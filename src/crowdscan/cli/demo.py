"""``crowdscan demo``: simulate → track → evaluate → ``DIR/report.html``."""

from __future__ import annotations

from pathlib import Path

import click

from crowdscan.cli.base import handle_errors, main


@main.command()
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=Path("demo_out"),
              show_default=True, help="Output folder (recordings, results, report.html).")
@click.option("--preset", type=click.Choice(["hall", "lab"]), default="hall", show_default=True,
              help="hall: [C]'s crowd at leg height; lab: [R]'s room at body height.")
@click.option("--duration", type=click.FloatRange(min=0.0, min_open=True), default=40.0,
              show_default=True, help="Simulated seconds.")
@click.option("--seed", type=int, default=1, show_default=True)
@click.option("--extra-duration", type=click.FloatRange(min=0.0), default=30.0,
              show_default=True,
              help="After a legs preset, seconds of a bodies-mode lab run for [R]'s figures "
                   "(0 = none).")
@click.option("--learn-empty", is_flag=True,
              help="Learn the background from the simulator's empty-scene background.mcap "
                   "(crowdscan track --learn) instead of from the whole recording (the "
                   "default path of crowdscan track).")
@click.option("--causal", is_flag=True,
              help="Track causally only (as crowdscan track --causal); by default the offline "
                   "stage runs too and the report sets the two side by side.")
@handle_errors
def demo(out_dir: Path, preset: str, duration: float, seed: int, extra_duration: float,
         learn_empty: bool, causal: bool) -> None:
    """Simulate a crowd, track it, evaluate against the ground truth, write a report.

    Prints a short summary (people, frames, MOTA, IDF1, real-time factor) and
    the path of the self-contained HTML report.
    """
    from crowdscan.app.demo import DemoParams, run_demo
    from crowdscan.cli.base import progress_bar

    params = DemoParams(preset=preset, duration=duration, seed=seed,
                        extra_duration=extra_duration, learn_from_empty=learn_empty,
                        causal=causal)
    with progress_bar() as progress:
        result = run_demo(out_dir, params, progress)
    for line in result.summary_lines():
        click.echo(line)
    click.echo(f"demo wall time: {result.wall_s:.1f} s")
