"""``crowdscan analyze`` as a library function: a results folder + zones → counts, maps, figures.

:func:`analyze` reads ``tracks.csv`` (and ``counts.csv``'s frames) of a
results folder, measures what ``zones.toml`` asks for
(:mod:`crowdscan.analytics`: crossings per line and direction, flow and
speed, occupancy per zone, dwell per visit, the density map) and writes, each
file atomically, the tables (CSV, and Parquet with pyarrow), ``summary.json``,
``analysis.toml`` (the effective zones and parameters), the four figures and
``report.html``.  With ground truth the same measures of it go to ``gt/`` and
the errors into ``summary.json``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from crowdscan.analytics.analysis import Analysis, analyze_samples, compare, tables
from crowdscan.analytics.density import grid_extent
from crowdscan.analytics.reading import tracks_samples, truth_samples
from crowdscan.analytics.samples import Samples, Timeline
from crowdscan.analytics.zones import ZoneSet, load_zones
from crowdscan.app.common import Progress, tell
from crowdscan.errors import InputError
from crowdscan.io.atomic import atomic_write, ensure_dir, writes_outputs
from crowdscan.io.results import FUSED, read_counts_csv
from crowdscan.io.scanners import load_scanners_toml
from crowdscan.io.tables import write_table
from crowdscan.tomlio import dumps_toml
from crowdscan.types import Scanner
from crowdscan.viz.analytics import ScannerMarks, analytics_figures, analytics_section
from crowdscan.viz.plots import figure_png
from crowdscan.viz.report import write_report

FIGURE_DPI = 100


@dataclass(frozen=True)
class AnalyzeSummary:
    """What :func:`analyze` did.

    Parameters
    ----------
    out_dir : Path
    totals : dict
        ``summary.json``'s ``tracks`` object: per line and zone, the span's numbers.
    errors : dict or None
        Against the ground truth (``summary.json``'s ``errors``), when given.
    warnings : tuple of str
        E.g. a zone outside the tracked area (see ``docs/cli.md``).
    figures : dict of str to Path
        The PNG files by name (``density``, ``crossings``, ``occupancy``, ``dwell``).
    wall_s : float
    tracked, truth : Analysis
        The analyses themselves (truth: None without ground truth).
    """

    out_dir: Path
    totals: dict[str, Any]
    errors: dict[str, Any] | None
    warnings: tuple[str, ...]
    figures: dict[str, Path]
    wall_s: float
    tracked: Analysis = field(repr=False)
    truth: Analysis | None = field(default=None, repr=False)


def results_samples(results_dir: str | PathLike[str]) -> tuple[Samples, Timeline]:
    """The rows of ``tracks.csv`` and the frames (``counts.csv``'s ``fused`` rows, else the rows').

    Raises
    ------
    InputError
        No such folder, no ``tracks.csv`` (the message lists what the folder
        holds), a malformed file, no frame at all.
    """
    d = Path(results_dir)
    if not d.is_dir():
        raise InputError(f"{d}: results folder does not exist")
    if not (d / "tracks.csv").is_file():
        present = ", ".join(sorted(p.name for p in d.iterdir())) or "nothing"
        raise InputError(f"{d}: no tracks.csv: not a results folder of crowdscan track "
                         f"(it holds: {present})")
    samples = tracks_samples(d / "tracks.csv")
    frames = samples.time
    if (d / "counts.csv").is_file():
        c = read_counts_csv(d / "counts.csv")
        fused = c.time[np.array(c.scanner, dtype=object) == FUSED]
        frames = np.concatenate((fused, samples.time))
    if frames.size == 0:
        raise InputError(f"{d}: no frames: tracks.csv has no rows and there is no "
                         "counts.csv with the frame times")
    return samples, Timeline.of(frames)


def _scanner_marks(scanners: str | PathLike[str] | Sequence[Scanner] | None) -> ScannerMarks:
    if scanners is None:
        return ()
    if isinstance(scanners, str | PathLike):
        _, poses = load_scanners_toml(scanners)
        return tuple(poses.items())
    return tuple((s.name, s.pose) for s in scanners)


def _outside_warnings(zs: ZoneSet, samples: Samples) -> tuple[str, ...]:
    """Without a ``[floor]``: zones whose box misses the box of every track row."""
    if zs.floor is not None or not len(samples):
        return ()
    lo = np.array([samples.x.min(), samples.y.min()])
    hi = np.array([samples.x.max(), samples.y.max()])
    out = []
    for z in zs.zones:
        if (z.points.max(axis=0) < lo).any() or (z.points.min(axis=0) > hi).any():
            out.append(f"zone {z.name!r} lies outside the tracked area (x {lo[0]:.1f} … "
                       f"{hi[0]:.1f} m, y {lo[1]:.1f} … {hi[1]:.1f} m): it stays empty")
    return tuple(out)


def _truth(gt: str | PathLike[str], tracked: Timeline) -> tuple[Samples, Timeline]:
    """The ground truth's rows within the tracked span, on its frames and the tracked ones."""
    g = truth_samples(gt)
    keep = (g.time >= tracked.start) & (g.time <= tracked.times[-1])
    if len(g) and not keep.any():
        raise InputError(f"{gt}: the ground truth ({g.time.min():.3f} … {g.time.max():.3f} s) "
                         f"does not overlap the results ({tracked.start:.3f} … "
                         f"{tracked.times[-1]:.3f} s)")
    samples = g.select(keep)
    return samples, Timeline.of(np.concatenate((tracked.times, samples.time)))


def _write_tables(out: Path, a: Analysis) -> list[Path]:
    files: list[Path] = []
    for stem, cols in tables(a).items():
        files += write_table(out / f"{stem}.csv", cols)
    return files


def report_table(totals: Mapping[str, Any], truth: Mapping[str, Any] | None
                 ) -> dict[str, object]:
    """Rows of the report's analytics table: one value, or [tracks, truth]."""
    def row(get: Any) -> object:
        v = get(totals)
        return v if truth is None else [v, get(truth)]

    rows: dict[str, object] = {"people": row(lambda t: t["people"])}
    for name in totals["lines"]:
        for d in ("forward", "backward"):
            rows[f"line {name}: {d}"] = row(lambda t, n=name, d=d: t["lines"][n][d])
        rows[f"line {name}: flow [people/m/s]"] = row(
            lambda t, n=name: t["lines"][n]["flow_per_m_s"])
    for name in totals["zones"]:
        for key, label in (("mean", "mean people"), ("max", "max people"),
                           ("complete_visits", "complete visits"),
                           ("mean_dwell_s", "mean dwell [s]")):
            rows[f"zone {name}: {label}"] = row(
                lambda t, n=name, k=key: math.nan if t["zones"][n][k] is None
                else t["zones"][n][k])
    return rows


@writes_outputs("out")
def analyze(results_dir: str | PathLike[str], zones: str | PathLike[str] | ZoneSet,
            out: str | PathLike[str], *, gt: str | PathLike[str] | None = None,
            start: float = 0.0, bin: float | None = None, cell: float | None = None,
            scanners: str | PathLike[str] | Sequence[Scanner] | None = None,
            figures: bool = True, progress: Progress | None = None) -> AnalyzeSummary:
    """Measure a results folder's tracks in the zones and lines of ``zones``; write ``out``.

    Parameters
    ----------
    results_dir : path-like
        What ``crowdscan track`` wrote (``tracks.csv``; ``counts.csv`` gives
        every frame, also those without anybody).
    zones : path-like or ZoneSet
        ``zones.toml`` (``crowdscan.analytics.zones``).
    out : path-like
        Output folder (created).
    gt : path-like, optional
        Ground truth (``gt.csv``): the same measures of it in ``out/gt/``,
        the errors in ``summary.json``.
    start : float
        Seconds after the first frame to skip (e.g. the background's learning
        window), for the tracks and the ground truth alike.
    bin, cell : float, optional
        Override ``[analysis] bin`` / ``cell`` of the zones file.
    scanners : path-like or sequence of Scanner, optional
        Drawn on the density map (a scanners TOML, or the recording's scanners).
    figures : bool
        Write the PNG figures and ``report.html`` (default True).
    progress : callable, optional

    Raises
    ------
    InputError, ConfigError
        A missing or malformed results folder, zones file or ground truth.
    """
    t0 = time.perf_counter()
    zs = (zones if isinstance(zones, ZoneSet) else load_zones(zones)).with_params(bin=bin,
                                                                                 cell=cell)
    if not math.isfinite(start) or start < 0:
        raise InputError(f"start = {start}: must be >= 0 seconds")
    tell(progress, "analyze", 0, 3)
    samples, timeline = results_samples(results_dir)
    if start > 0:
        kept = timeline.times[timeline.times >= timeline.start + start]
        if kept.size == 0:
            raise InputError(f"{results_dir}: start = {start:g} s skips every frame "
                             f"(the results span {timeline.end - timeline.start:.1f} s)")
        timeline = Timeline.of(kept)
    truth_in = _truth(gt, timeline) if gt is not None else None
    extent = grid_extent(zs, samples, *([truth_in[0]] if truth_in else []))
    tracked = analyze_samples(samples, timeline, zs, extent)
    truth = analyze_samples(*truth_in, zs, extent) if truth_in else None
    tell(progress, "analyze", 1, 3)
    out_dir = ensure_dir(out)
    _write_tables(out_dir, tracked)
    if truth is not None:
        _write_tables(ensure_dir(out_dir / "gt"), truth)
    errors = compare(tracked, truth) if truth is not None else None
    warnings = _outside_warnings(zs, samples)
    totals = tracked.totals()
    doc = {"results": str(results_dir), "tracks": totals,
           "truth": truth.totals() if truth is not None else None, "errors": errors,
           "warnings": list(warnings)}
    atomic_write(out_dir / "summary.json", json.dumps(doc, indent=2) + "\n")
    atomic_write(out_dir / "analysis.toml", dumps_toml(zs.to_dict()))
    tell(progress, "analyze", 2, 3)
    pngs = _figures(out_dir, tracked, truth, _scanner_marks(scanners), doc) if figures else {}
    tell(progress, "analyze", 3, 3)
    return AnalyzeSummary(out_dir, totals, errors, warnings, pngs,
                          time.perf_counter() - t0, tracked, truth)


def _figures(out_dir: Path, tracked: Analysis, truth: Analysis | None, marks: ScannerMarks,
             doc: Mapping[str, Any]) -> dict[str, Path]:
    """The PNG figures and ``report.html`` (the analytics section alone)."""
    pngs: dict[str, bytes] = {name: figure_png(fig, FIGURE_DPI)
                              for name, fig in analytics_figures(tracked, truth, marks).items()}
    files = {}
    for name, png in pngs.items():
        atomic_write(out_dir / f"{name}.png", png)
        files[name] = out_dir / f"{name}.png"
    columns = ("tracks", "ground truth") if truth is not None else ("tracks",)
    section = analytics_section(tracked, truth, {}, pngs)
    write_report(out_dir / "report.html", title=f"crowdscan analyze — {doc['results']}",
                 summary=section.intro, metrics=report_table(doc["tracks"], doc["truth"]),
                 columns=columns, sections=[section])
    return files

