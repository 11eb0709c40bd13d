"""``crowdscan plot FIGURE RESULTS_DIR [--recording R] --out PNG``: one figure from results."""

from __future__ import annotations

from pathlib import Path

import click

from crowdscan.cli.base import handle_errors, main

# keep in step with crowdscan.viz.figures.FIGURES (not imported here: matplotlib is heavy)
_FIGURES = ("scene", "tracks-count", "detections-count", "count-error", "timings",
            "accumulation", "static-dynamic", "occupancy", "segments", "objects")


@main.command()
@click.argument("figure", type=click.Choice(_FIGURES))
@click.argument("results_dir", type=click.Path(path_type=Path))
@click.option("--recording", type=click.Path(path_type=Path), default=None,
              help="The recording the results came from (scene: draws one frame's returns).")
@click.option("--gt", type=click.Path(path_type=Path), default=None,
              help="Ground truth gt.csv (default: in RESULTS_DIR or beside the recording).")
@click.option("--time", "time_s", type=float, default=None,
              help="Seconds after the recording's start of the frame the single-frame "
                   "figures show (default: the middle).")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML, when the recording has no /tf_static.")
@click.option("--every", type=click.IntRange(min=1), default=50, show_default=True,
              help="Count figures: sample every N-th ground-truth frame.")
@click.option("--max-dist", type=click.FloatRange(min=0.0, min_open=True), default=0.5,
              show_default=True, help="Count figures: match radius, metres.")
@click.option("--dpi", type=click.IntRange(20, 600), default=120, show_default=True)
@click.option("--learn", type=click.Path(path_type=Path), default=None,
              help="The empty recording the background was learnt from (track's --learn), "
                   "for the figures that replay the pipeline.")
@click.option("--out", required=True, type=click.Path(path_type=Path), help="Output PNG.")
@handle_errors
def plot(figure: str, results_dir: Path, recording: Path | None, gt: Path | None,
         time_s: float | None, scanners_toml: Path | None, every: int, max_dist: float,
         dpi: int, out: Path, learn: Path | None) -> None:
    """Draw FIGURE from the files in RESULTS_DIR into a PNG.

    \b
    scene             tracks.csv [+ --recording, gt.csv]   [C] Fig. 15
    tracks-count      tracks.csv + gt.csv                  [C] Fig. 20
    detections-count  detections.csv + gt.csv              [C] Fig. 11
    count-error       counts.csv (fused rows) + gt.csv     [R] Fig. 5
    timings           timings.json                         ms per frame per stage
    accumulation      config.toml + --recording (legs)     [C] Fig. 7-9
    static-dynamic    config.toml + --recording            [R] Fig. 2
    occupancy         config.toml + --recording            [R] Fig. 1
    segments          config.toml + --recording (bodies)   [R] Fig. 6
    objects           config.toml + --recording (bodies)   [R] Fig. 8

    The last five replay the recording through the configured pipeline up to
    --time and draw that stage's state there.
    """
    from crowdscan.app.figures import plot as run_plot

    written = run_plot(figure, results_dir, out, recording=recording, gt=gt, time=time_s,
                       scanners_toml=scanners_toml, every=every, max_dist=max_dist, dpi=dpi,
                       learn=learn)
    click.echo(f"wrote {written}")
