"""``crowdscan batch RECORDINGS… --out DIR``: track (and analyse) many recordings on Dask."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import click

from crowdscan.cli.base import handle_errors, main


def _line(row: dict[str, Any], done: int, total: int) -> str:
    head = f"[{done}/{total}] {row['name']}: {row['status']}"
    if row["status"] == "failed":
        return f"{head}: {row['error']}"
    mean = row["mean_count"]
    people = f"{mean:.1f}" if isinstance(mean, float) and math.isfinite(mean) else "n/a"
    return (f"{head}, {row['duration_s']:.1f} s, {row['frames']} frames, {row['tracks']} "
            f"tracks, {people} people on average, {row['wall_s']:.1f} s")


@main.command()
@handle_errors
@click.argument("recordings", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--out", "out", type=click.Path(path_type=Path), required=True,
              help="Batch folder: one results folder per recording, index.csv "
                   "(+ index.parquet), aggregates, report.html.")
@click.option("--scheduler", default=None,
              help="Address of a running Dask scheduler (tcp://host:8786); default: a local "
                   "cluster.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Worker processes of the local cluster [default: one per core].")
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="Configuration TOML for every recording (as crowdscan track --config).")
@click.option("--zones", type=click.Path(path_type=Path), default=None,
              help="zones.toml: also run crowdscan analyze on every recording's tracks.")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML for every recording (default: each one's /tf_static).")
@click.option("--connect-timeout", type=click.FloatRange(min=0.0, min_open=True),
              default=10.0, show_default=True,
              help="Seconds to wait for --scheduler and its first worker.")
def batch(recordings: tuple[Path, ...], out: Path, scheduler: str | None,
          workers: int | None, config: Path | None, zones: Path | None,
          scanners_toml: Path | None, connect_timeout: float) -> None:
    """Track every one of RECORDINGS (one Dask task each); resumable, one index row each.

    A recording whose results in DIR are complete for the same input and
    configuration is skipped; one that fails is recorded with its error and
    the others go on. Exit code 1 when a recording failed.
    """
    from crowdscan.app.batch import batch as run_batch
    from crowdscan.cli.base import load_config

    cfg = load_config(config)

    def report(row: dict[str, Any], done: int, total: int) -> None:
        click.echo(_line(row, done, total), err=True)

    s = run_batch(cfg, list(recordings), out, zones=zones, scheduler=scheduler,
                  workers=workers, scanners_toml=scanners_toml,
                  connect_timeout=connect_timeout, on_row=report)
    click.echo(f"{len(s.rows)} recordings: {s.count('ok')} processed, {s.count('skipped')} "
               f"skipped (done before), {s.count('failed')} failed; {s.wall_s:.1f} s on "
               f"{s.workers} workers → {s.index[0]}")
    if s.count("failed"):
        sys.exit(1)
