"""One recording of ``crowdscan batch``: the task a Dask worker runs, and what makes it unique.

:func:`run_job` is the whole task: :func:`crowdscan.app.track` into a hidden
folder ``DIR/.NAME.partial`` (then :func:`crowdscan.app.analyze.analyze` into
its ``analytics/`` when there are zones), ``batch.json`` last, and one rename
to ``DIR/NAME`` — a results folder is there complete or not at all.  It
returns the recording's row of the index and never raises for a bad
recording: the row says ``failed`` with the one-line error.

A recording is *done* when ``DIR/NAME/batch.json`` names the same input hash
and configuration hash and every file it lists exists
(:func:`completed_row`).  The input hash (:func:`input_hash`) is cheap, not a
content hash: per file (a bag folder: every file in it, by relative path)
its size, modification time (ns) and the first and last MiB.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crowdscan import __version__
from crowdscan.analytics.zones import zones_from_dict
from crowdscan.app.analyze import analyze
from crowdscan.app.tracking import track
from crowdscan.config import Config
from crowdscan.errors import CrowdscanError
from crowdscan.io.atomic import atomic_write
from crowdscan.pipeline import Pipeline
from crowdscan.tomlio import dumps_toml
from crowdscan.types import StepResult

MIB = 1 << 20
MARKER = "batch.json"
PARTIAL = ".{name}.partial"
OLD = ".{name}.old"

COLUMNS = ("recording", "name", "status", "error", "duration_s", "scanners", "frames",
           "tracks", "mean_count", "max_count", "crossings_forward", "crossings_backward",
           "wall_s", "input_hash", "config_hash", "results")
"""The index's columns, in order (docs/formats.md, ``index.csv``)."""


@dataclass(frozen=True)
class Job:
    """What one task needs: plain data, so that it pickles to any worker.

    Parameters
    ----------
    recording : str
        Absolute path.
    name : str
        The results folder's name in ``out_dir``.
    out_dir : str
        The batch folder.
    config : dict
        ``Config.to_dict()`` of the effective configuration.
    zones : dict or None
        ``ZoneSet.to_dict()``, or None (no analysis).
    scanners_toml : str or None
    input_hash, config_hash : str
    """

    recording: str
    name: str
    out_dir: str
    config: dict[str, Any]
    zones: dict[str, Any] | None
    scanners_toml: str | None
    input_hash: str
    config_hash: str

    @property
    def final(self) -> Path:
        """``DIR/NAME``."""
        return Path(self.out_dir) / self.name

    @property
    def partial(self) -> Path:
        """``DIR/.NAME.partial``, where the task writes."""
        return Path(self.out_dir) / PARTIAL.format(name=self.name)

    @property
    def old(self) -> Path:
        """``DIR/.NAME.old``: the previous results while the new ones move in."""
        return Path(self.out_dir) / OLD.format(name=self.name)


def input_hash(path: str | os.PathLike[str]) -> str:
    """SHA-256 of size, mtime and the first and last MiB of every file of the recording.

    Raises
    ------
    OSError
        The recording cannot be read (e.g. it does not exist).
    """
    p = Path(path)
    files = [p] if not p.is_dir() else sorted(f for f in p.rglob("*") if f.is_file())
    if not files:
        raise OSError(f"{p} is an empty folder")
    h = hashlib.sha256()
    for f in files:
        st = f.stat()
        rel = f.name if f == p else str(f.relative_to(p))
        h.update(f"{rel}\0{st.st_size}\0{st.st_mtime_ns}\0".encode())
        with f.open("rb") as fh:
            h.update(fh.read(MIB))
            if st.st_size > MIB:
                fh.seek(max(MIB, st.st_size - MIB))
                h.update(fh.read(MIB))
    return h.hexdigest()


def config_hash(config: Config, zones: Mapping[str, Any] | None,
                scanners_toml: str | os.PathLike[str] | None) -> str:
    """SHA-256 of everything that decides the outputs besides the recording."""
    scanners = Path(scanners_toml).read_bytes().hex() if scanners_toml is not None else ""
    text = dumps_toml({"version": __version__, "config": config.to_dict(),
                       "zones": dict(zones or {}), "scanners": scanners})
    return hashlib.sha256(text.encode()).hexdigest()


def empty_row(job: Job, status: str, error: str = "") -> dict[str, Any]:
    """A row with no results (``failed``; numbers 0 / NaN)."""
    return {"recording": job.recording, "name": job.name, "status": status, "error": error,
            "duration_s": math.nan, "scanners": 0, "frames": 0, "tracks": 0,
            "mean_count": math.nan, "max_count": 0, "crossings_forward": 0,
            "crossings_backward": 0, "wall_s": 0.0, "input_hash": job.input_hash,
            "config_hash": job.config_hash, "results": ""}


def completed_row(job: Job) -> dict[str, Any] | None:
    """The stored row when ``DIR/NAME`` is complete for this input and configuration."""
    try:
        stored = json.loads((job.final / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(stored, dict) or stored.get("input_hash") != job.input_hash \
            or stored.get("config_hash") != job.config_hash:
        return None
    files = stored.get("files", [])
    if not isinstance(files, list) or not all((job.final / f).is_file() for f in files):
        return None
    row = stored.get("row")
    if not isinstance(row, dict) or set(row) != set(COLUMNS):
        return None
    return {**row, "status": "skipped", "recording": job.recording,
            "results": str(job.final)}


class _Stats:
    """What the index says of a run: first and last frame, people per frame."""

    def __init__(self) -> None:
        self.first: int | None = None
        self.last = 0
        self.count_sum = 0
        self.count_max = 0
        self.frames = 0

    def __call__(self, pipe: Pipeline, res: StepResult) -> None:
        stamp = res.frame.stamp_ns
        self.first = stamp if self.first is None else self.first
        self.last = stamp
        n = len(res.tracks)
        self.count_sum += n
        self.count_max = max(self.count_max, n)
        self.frames += 1


def _one_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    first = text[0] if text else ""
    return first if isinstance(err, CrowdscanError) else f"{type(err).__name__}: {first}"


def _produce(job: Job) -> dict[str, Any]:
    """Track (and analyse) into ``job.partial``; returns the row."""
    t0 = time.perf_counter()
    stats = _Stats()
    run = track(Config.from_dict(job.config), job.recording, job.partial,
                scanners_toml=job.scanners_toml, observers=[stats])
    row = empty_row(job, "ok")
    fwd = bwd = 0
    if job.zones is not None:
        a = analyze(job.partial, zones_from_dict(job.zones, f"{job.name}: zones"),
                    job.partial / "analytics", scanners=run.scanners)
        fwd = sum(t["forward"] for t in a.totals["lines"].values())
        bwd = sum(t["backward"] for t in a.totals["lines"].values())
    duration = (stats.last - stats.first) / 1e9 if stats.first is not None else 0.0
    row.update(duration_s=duration, scanners=len(run.scanners), frames=run.frames,
               tracks=run.track_ids, max_count=stats.count_max,
               mean_count=stats.count_sum / stats.frames if stats.frames else math.nan,
               crossings_forward=fwd, crossings_backward=bwd,
               wall_s=time.perf_counter() - t0, results=str(job.final))
    files = sorted(str(f.relative_to(job.partial)) for f in job.partial.rglob("*")
                   if f.is_file())
    atomic_write(job.partial / MARKER, json.dumps(
        {"input_hash": job.input_hash, "config_hash": job.config_hash, "files": files,
         "row": row}, indent=2) + "\n")
    return row


def _move_in(job: Job) -> None:
    """``partial`` → ``final``; a previous ``final`` goes aside first and is removed after."""
    if job.final.exists():
        os.replace(job.final, job.old)
    os.replace(job.partial, job.final)
    shutil.rmtree(job.old, ignore_errors=True)


def remove_partial(job: Job) -> None:
    """Remove what an unfinished task left; put back previous results caught mid-move."""
    shutil.rmtree(job.partial, ignore_errors=True)
    if job.old.exists():
        if job.final.exists():
            shutil.rmtree(job.old, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                os.replace(job.old, job.final)


def run_job(job: Job) -> dict[str, Any]:
    """The task: one recording → ``DIR/NAME`` and its index row (``ok`` or ``failed``)."""
    remove_partial(job)
    try:
        row = _produce(job)
        _move_in(job)
        return row
    except Exception as err:   # one bad recording must not stop the others: its row says why
        remove_partial(job)
        return empty_row(job, "failed", _one_line(err))
    except BaseException:
        remove_partial(job)
        raise
