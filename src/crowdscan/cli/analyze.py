"""``crowdscan analyze RESULTS_DIR --zones zones.toml --out DIR``: crossings, occupancy, dwell."""

from __future__ import annotations

from pathlib import Path

import click

from crowdscan.cli.base import handle_errors, main


@main.command()
@handle_errors
@click.argument("results_dir", type=click.Path(path_type=Path))
@click.option("--zones", "zones", type=click.Path(path_type=Path), required=True,
              help="zones.toml: [[zone]] name, points; [[line]] name, a, b (docs/formats.md).")
@click.option("--out", "out", type=click.Path(path_type=Path), required=True,
              help="Output folder: crossings.csv, occupancy*.csv, dwell.csv, density.csv, "
                   "flow.csv, summary.json, figures, report.html.")
@click.option("--gt", "gt", type=click.Path(path_type=Path), default=None,
              help="Ground truth gt.csv: the same measures of it (DIR/gt/) and the errors.")
@click.option("--start", type=click.FloatRange(min=0.0), default=0.0, show_default=True,
              help="Skip this many seconds after the first frame (e.g. background learning).")
@click.option("--bin", "bin_s", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="Time bin of crossings and occupancy, seconds [default: [analysis] bin of "
                   "the zones file, else 60].")
@click.option("--cell", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="Density map cell, metres [default: [analysis] cell, else 0.5].")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML, drawn on the density map.")
@click.option("--no-figures", "no_figures", is_flag=True,
              help="Write the tables and summary.json only (no PNGs, no report.html).")
def analyze(results_dir: Path, zones: Path, out: Path, gt: Path | None, start: float,
            bin_s: float | None, cell: float | None, scanners_toml: Path | None,
            no_figures: bool) -> None:
    """Count line crossings, zone occupancy, dwell and density from RESULTS_DIR's tracks.csv."""
    from crowdscan.app.analyze import analyze as run_analyze

    s = run_analyze(results_dir, zones, out, gt=gt, start=start, bin=bin_s, cell=cell,
                    scanners=scanners_toml, figures=not no_figures)
    for w in s.warnings:
        click.echo(f"crowdscan: warning: {w}", err=True)
    err = s.errors or {}
    click.echo(f"{s.totals['seconds']:.1f} s, {s.totals['frames']} frames, "
               f"{s.totals['people']} tracks")
    for name, t in s.totals["lines"].items():
        truth = ""
        if err:
            e = err["lines"][name]
            truth = (f"   (truth {e['forward']['truth']} / {e['backward']['truth']})")
        click.echo(f"line {name}: forward {t['forward']}, backward {t['backward']}, "
                   f"flow {t['flow_per_m_s']:.4f} people/m/s{truth}")
    for name, z in s.totals["zones"].items():
        dwell = "n/a" if z["mean_dwell_s"] is None else f"{z['mean_dwell_s']:.1f} s"
        truth = f"   (truth mean {err['zones'][name]['mean_truth']:.2f})" if err else ""
        click.echo(f"zone {name}: mean {z['mean']:.2f}, max {z['max']} people, "
                   f"{z['complete_visits']} complete visits, mean dwell {dwell}{truth}")
    click.echo(f"→ {s.out_dir}", err=True)
