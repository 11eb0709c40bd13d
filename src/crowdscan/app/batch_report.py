"""The batch folder's own files: the index, the aggregates over recordings, ``report.html``.

``index.csv`` (and ``index.parquet`` with pyarrow): one row per recording of
the run (:data:`~crowdscan.app.batch_jobs.COLUMNS`), rewritten after every
finished recording.  With zones, over the recordings done (``ok`` or
``skipped``): ``crossings_per_hour.csv`` — every line's crossings per hour
of the recordings' clock, summed over recordings — and ``zones.csv`` — per
zone the person-seconds, mean and max occupancy, visits and mean dwell,
busiest (most person-seconds) first.  ``report.html`` shows all three.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from crowdscan.app.batch_jobs import COLUMNS
from crowdscan.errors import InputError
from crowdscan.io.tables import read_csv_table, write_table
from crowdscan.viz.analytics import plot_hourly
from crowdscan.viz.plots import figure_png
from crowdscan.viz.report import ReportFigure, ReportSection, write_report

HOUR = 3600.0
DONE = ("ok", "skipped")
_INTS = ("scanners", "frames", "tracks", "max_count", "crossings_forward", "crossings_backward")
_FLOATS = ("duration_s", "mean_count", "wall_s")


def write_index(out_dir: Path, rows: Sequence[Mapping[str, Any]]) -> list[Path]:
    """``index.csv`` (+ ``index.parquet``) of ``rows``, in order."""
    cols: dict[str, Any] = {}
    for c in COLUMNS:
        values = [r[c] for r in rows]
        if c in _INTS:
            cols[c] = np.array(values, np.int64).reshape(-1)
        elif c in _FLOATS:
            cols[c] = np.array(values, np.float64).reshape(-1)
        else:
            cols[c] = [str(v).replace(",", ";").replace("\n", " ") for v in values]
    return write_table(out_dir / "index.csv", cols)


def _hourly(out_dir: Path, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Crossings per line per hour (recording clock) over the recordings' events."""
    acc: dict[tuple[str, int], list[int]] = {}
    seen: dict[tuple[str, int], set[str]] = {}
    for r in rows:
        ev = read_csv_table(out_dir / r["name"] / "analytics" / "crossing_events.csv",
                            ("line", "time", "direction"))
        for line, t, d in zip(ev["line"], ev["time"], ev["direction"], strict=True):
            key = (line, math.floor(float(t) / HOUR))
            acc.setdefault(key, [0, 0])[0 if d == "forward" else 1] += 1
            seen.setdefault(key, set()).add(r["name"])
    keys = sorted(acc)
    return {"line": [k[0] for k in keys],
            "hour_start": np.array([k[1] * HOUR for k in keys], np.float64),
            "hour_end": np.array([(k[1] + 1) * HOUR for k in keys], np.float64),
            "forward": np.array([acc[k][0] for k in keys], np.int64),
            "backward": np.array([acc[k][1] for k in keys], np.int64),
            "recordings": np.array([len(seen[k]) for k in keys], np.int64)}


def _zones(out_dir: Path, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Per zone over the recordings: busiest (most person-seconds) first."""
    acc: dict[str, dict[str, Any]] = {}
    for r in rows:
        d = out_dir / r["name"] / "analytics"
        occ = read_csv_table(d / "occupancy_bins.csv",
                             ("zone", "bin_start", "bin_end", "max", "person_seconds"))
        for z, a, b, m, ps in zip(occ["zone"], occ["bin_start"], occ["bin_end"], occ["max"],
                                  occ["person_seconds"], strict=True):
            e = acc.setdefault(z, {"recordings": set(), "seconds": 0.0, "person_seconds": 0.0,
                                   "max": 0, "visits": 0, "complete": 0, "dwell": 0.0})
            e["recordings"].add(r["name"])
            e["seconds"] += float(b) - float(a)
            e["person_seconds"] += float(ps)
            e["max"] = max(e["max"], int(m))
        dwell = read_csv_table(d / "dwell.csv", ("zone", "duration", "complete"))
        for z, dur, c in zip(dwell["zone"], dwell["duration"], dwell["complete"], strict=True):
            acc[z]["visits"] += 1
            if c == "1":
                acc[z]["complete"] += 1
                acc[z]["dwell"] += float(dur)
    names = sorted(acc, key=lambda z: (-acc[z]["person_seconds"], z))
    per = [acc[z] for z in names]
    return {"zone": names,
            "recordings": np.array([len(x["recordings"]) for x in per], np.int64),
            "seconds": np.array([x["seconds"] for x in per], np.float64),
            "person_seconds": np.array([x["person_seconds"] for x in per], np.float64),
            "mean_occupancy": np.array([x["person_seconds"] / x["seconds"] if x["seconds"]
                                        else math.nan for x in per], np.float64),
            "max_occupancy": np.array([x["max"] for x in per], np.int64),
            "visits": np.array([x["visits"] for x in per], np.int64),
            "complete_visits": np.array([x["complete"] for x in per], np.int64),
            "mean_dwell_s": np.array([x["dwell"] / x["complete"] if x["complete"]
                                      else math.nan for x in per], np.float64)}


def write_aggregates(out_dir: Path, rows: Sequence[Mapping[str, Any]], *, zones: bool
                     ) -> dict[str, dict[str, Any]]:
    """``crossings_per_hour.csv`` and ``zones.csv`` (with zones) and ``report.html``."""
    done = [r for r in rows if r["status"] in DONE]
    tables: dict[str, dict[str, Any]] = {}
    if zones:
        try:
            tables = {"crossings_per_hour": _hourly(out_dir, done),
                      "zones": _zones(out_dir, done)}
        except InputError as err:
            raise InputError(f"{out_dir}: cannot aggregate the analyses: {err}") from err
        for stem, cols in tables.items():
            write_table(out_dir / f"{stem}.csv", cols)
    _report(out_dir, rows, tables)
    return tables


def _report(out_dir: Path, rows: Sequence[Mapping[str, Any]],
            tables: Mapping[str, Mapping[str, Any]]) -> None:
    done = [r for r in rows if r["status"] in DONE]
    status = [r["status"] for r in rows]
    metrics: dict[str, object] = {
        "recordings": len(rows), "processed now": status.count("ok"),
        "skipped (done before)": status.count("skipped"), "failed": status.count("failed"),
        "recorded time [h]": sum(float(r["duration_s"]) for r in done) / HOUR,
        "frames": sum(int(r["frames"]) for r in done),
        "tracks": sum(int(r["tracks"]) for r in done)}
    per_rec: dict[str, object] = {
        r["name"]: [r["status"], r["duration_s"], r["frames"], r["tracks"], r["mean_count"],
                    r["error"]] for r in rows}
    sections = [ReportSection("recordings", "Recordings", "One row per recording (index.csv).",
                              table=per_rec, columns=("status", "duration [s]", "frames",
                                                      "tracks", "mean people", "error"))]
    if tables:
        h, z = tables["crossings_per_hour"], tables["zones"]
        fig = plot_hourly(h["line"], h["hour_start"], h["forward"], h["backward"])
        sections.append(ReportSection(
            "hourly", "Crossings per line per hour",
            "Every line's crossings per hour of the recordings' clock, summed over the "
            "recordings (crossings_per_hour.csv).",
            (ReportFigure("batch-hourly", "Crossings per hour",
                          "Forward up, backward down, per line.", figure_png(fig, 100)),)))
        sections.append(ReportSection(
            "zones", "Busiest zones", "Per zone over all recordings, most person-seconds first "
            "(zones.csv).",
            table={name: [z["person_seconds"][k], z["mean_occupancy"][k],
                          int(z["max_occupancy"][k]), int(z["visits"][k]), z["mean_dwell_s"][k]]
                   for k, name in enumerate(z["zone"])},
            columns=("person-seconds", "mean people", "max people", "visits",
                     "mean dwell [s]")))
    write_report(out_dir / "report.html", title=f"crowdscan batch — {out_dir}",
                 summary=f"{len(done)} of {len(rows)} recordings done, "
                         f"{status.count('failed')} failed.",
                 metrics=metrics, sections=sections)
