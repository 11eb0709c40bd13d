"""``crowdscan batch`` as a library function: many recordings, one Dask task each.

:func:`batch` plans the run (a results folder name and the input and
configuration hashes per recording; recordings already done are skipped,
missing ones recorded as failed), runs the others on Dask distributed — a
:class:`distributed.LocalCluster` of one single-threaded worker process per
core, or the scheduler at ``scheduler`` — each task being
:func:`crowdscan.app.batch_jobs.run_job`, and writes the index after every
finished recording and the aggregates at the end
(:mod:`crowdscan.app.batch_report`).

One recording is one task: a long recording is not split (its tracks would
have to be stitched across the chunks' borders), so the parallelism is over
recordings, and one recording's wall time is that of ``crowdscan track``.

An interrupt (Ctrl-C) cancels the tasks, stops the local cluster, removes
every unfinished ``DIR/.NAME.partial`` folder, writes the index of what had
finished and re-raises: the results folders there are complete ones.
Dask is imported only here, inside the functions (``crowdscan[batch]``).
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

from crowdscan.analytics.zones import ZoneSet, load_zones
from crowdscan.app.batch_jobs import (
    Job,
    completed_row,
    config_hash,
    empty_row,
    input_hash,
    remove_partial,
    run_job,
)
from crowdscan.app.batch_report import write_aggregates, write_index
from crowdscan.app.common import Progress, tell
from crowdscan.config import Config
from crowdscan.errors import ConfigError, InputError
from crowdscan.io.atomic import ensure_dir

Row = dict[str, Any]
RowCallback = Callable[[Row, int, int], None]
"""``on_row(row, done, total)`` after every recording (skipped and failed ones too)."""

CONNECT_TIMEOUT = 10.0
"""Seconds to wait for an existing scheduler (and for its first worker)."""


@dataclass(frozen=True)
class BatchSummary:
    """What :func:`batch` did.

    Parameters
    ----------
    out_dir : Path
    rows : tuple of dict
        The index, one row per recording in the order given.
    index : tuple of Path
        ``index.csv`` (and ``index.parquet``).
    workers : int
        Dask workers the tasks ran on (0 when nothing ran).
    wall_s : float
    """

    out_dir: Path
    rows: tuple[Row, ...]
    index: tuple[Path, ...]
    workers: int
    wall_s: float

    def count(self, status: str) -> int:
        """Recordings with this status (``ok``, ``skipped``, ``failed``)."""
        return sum(r["status"] == status for r in self.rows)


def result_name(recording: str | PathLike[str]) -> str:
    """``STEM-XXXXXXXX``: the recording's stem and 8 hex digits of its absolute path's SHA-1.

    Stable across runs (resumable) and unique however many recordings share
    a name (every ``crowdscan simulate`` folder holds a ``recording.mcap``).
    """
    p = Path(recording).absolute()
    stem = p.name if p.is_dir() else p.stem
    digest = hashlib.sha1(str(p).encode()).hexdigest()[:8]
    return f"{stem}-{digest}"


def plan(config: Config, recordings: Sequence[str | PathLike[str]], out_dir: Path,
         zones: ZoneSet | None, scanners_toml: str | PathLike[str] | None
         ) -> tuple[list[Job], dict[str, Row]]:
    """The jobs of every recording, and the rows already known (done before, or unreadable).

    Raises
    ------
    InputError
        A recording given twice (the same file by two paths too).
    """
    seen: dict[Path, int] = {}
    for k, rec in enumerate(recordings):
        real = Path(rec).resolve()
        if real in seen:
            raise InputError(f"batch: recording {k + 1} ({rec}) is recording "
                             f"{seen[real] + 1} ({recordings[seen[real]]}) given twice")
        seen[real] = k
    zd = zones.to_dict() if zones is not None else None
    chash = config_hash(config, zd, scanners_toml)
    jobs, known = [], {}
    for rec in recordings:
        path = Path(rec).absolute()
        try:
            ihash = input_hash(path)
        except OSError as err:
            ihash = ""
            reason = "no such file" if not path.exists() else (err.strerror or str(err))
        job = Job(str(path), result_name(path), str(out_dir), config.to_dict(), zd,
                  None if scanners_toml is None else str(Path(scanners_toml).absolute()),
                  ihash, chash)
        jobs.append(job)
        if not ihash:
            known[job.name] = empty_row(job, "failed", f"{rec}: cannot read: {reason}")
        elif (row := completed_row(job)) is not None:
            known[job.name] = row
    return jobs, known


def _ignore_interrupts() -> None:
    """On a local worker: Ctrl-C reaches the whole process group, but it is the client's.

    The client cancels the tasks and stops the cluster; a worker that died of
    the interrupt on its own would only print its tracebacks.  So would a
    worker whose cluster is closed under it (heartbeat warnings with
    tracebacks): its ``distributed`` logs say errors only.
    """
    logging.getLogger("distributed").setLevel(logging.ERROR)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def _dask(scheduler: str | None, workers: int | None, timeout: float) -> Iterator[Any]:
    """A Dask client: of a new LocalCluster, or connected to ``scheduler``."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as err:
        raise InputError("crowdscan batch needs Dask distributed: "
                         "pip install 'crowdscan[batch]'") from err
    if scheduler is None:
        cluster = LocalCluster(  # type: ignore[no-untyped-call]
            n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
            dashboard_address=":0", silence_logs=logging.ERROR)
        with cluster, Client(cluster,  # type: ignore[no-untyped-call]
                             set_as_default=False) as client:
            client.run(_ignore_interrupts)
            yield client
        return
    logging.getLogger("distributed").setLevel(logging.ERROR)
    try:
        client = Client(scheduler, timeout=timeout,  # type: ignore[no-untyped-call]
                        set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        raise InputError(f"{scheduler}: cannot reach the Dask scheduler within {timeout:g} s "
                         f"({type(err).__name__})") from err
    with client:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except (OSError, TimeoutError) as err:
            raise InputError(f"{scheduler}: the Dask scheduler has no worker (waited "
                             f"{timeout:g} s; start one with: dask worker {scheduler})") from err
        yield client


def _run(client: Any, todo: Sequence[Job], on_done: Callable[[Row], None]) -> None:
    """Submit every job; hand each row over as it finishes; cancel all on an interrupt."""
    from distributed import as_completed

    futures = {client.submit(run_job, job, key=f"crowdscan-batch-{job.name}-"
                             f"{os.urandom(4).hex()}", pure=False): job for job in todo}
    try:
        for fut in as_completed(futures, loop=client.loop):  # type: ignore[no-untyped-call]
            job = futures[fut]
            try:
                row = fut.result()
            except Exception as err:   # the worker died or the task was lost: record it
                first = (str(err).strip().splitlines() or [""])[0]
                row = empty_row(job, "failed", f"worker: {type(err).__name__}: {first}")
            on_done(row)
    except BaseException:
        client.cancel(list(futures), force=True)
        raise


def _check(zones: str | PathLike[str] | ZoneSet | None, scheduler: str | None,
           workers: int | None, scanners_toml: str | PathLike[str] | None) -> ZoneSet | None:
    """The arguments that can be wrong before anything runs; the zones read."""
    if scheduler is not None and workers is not None:
        raise ConfigError("batch: --workers sets the local cluster's size; a --scheduler "
                          "brings its own workers")
    if workers is not None and workers < 1:
        raise ConfigError(f"batch: workers = {workers} must be >= 1")
    if scanners_toml is not None and not Path(scanners_toml).is_file():
        raise InputError(f"{scanners_toml}: no such file")
    return zones if isinstance(zones, ZoneSet) or zones is None else load_zones(zones)


def batch(config: Config, recordings: Sequence[str | PathLike[str]], out: str | PathLike[str],
          *, zones: str | PathLike[str] | ZoneSet | None = None, scheduler: str | None = None,
          workers: int | None = None, scanners_toml: str | PathLike[str] | None = None,
          connect_timeout: float = CONNECT_TIMEOUT, on_row: RowCallback | None = None,
          progress: Progress | None = None) -> BatchSummary:
    """Track (and analyse) every recording on Dask; results, index and aggregates in ``out``.

    Parameters
    ----------
    config : Config
        The effective configuration, the same for every recording.
    recordings : sequence of path-like
    out : path-like
        The batch folder: ``NAME/`` per recording (what ``crowdscan track``
        writes, ``analytics/`` with zones, ``batch.json``), ``index.csv``
        (+ ``.parquet``), the aggregates and ``report.html``.
    zones : path-like or ZoneSet, optional
        Analyse every recording's tracks (``crowdscan analyze``).
    scheduler : str, optional
        ``tcp://host:8786`` of a running ``dask scheduler``; default: a
        LocalCluster of ``workers`` processes (default: one per core).
    workers : int, optional
        Local cluster only.
    scanners_toml : path-like, optional
        The same scanner poses for every recording.
    connect_timeout : float
        Seconds to wait for the scheduler and its first worker.
    on_row : callable, optional
        ``on_row(row, done, total)`` after every recording.
    progress : callable, optional
        ``progress("batch", done, total)``.

    Raises
    ------
    InputError, ConfigError
        A recording given twice, a bad zones or scanners file, an unreachable
        scheduler, Dask not installed, an unwritable ``out``.  A recording
        that fails is not an error: its row says ``failed`` and why.
    """
    t0 = time.perf_counter()
    zs = _check(zones, scheduler, workers, scanners_toml)
    out_dir = Path(out).absolute()
    jobs, known = plan(config, recordings, out_dir, zs, scanners_toml)
    todo = [j for j in jobs if j.name not in known]
    rows: dict[str, Row] = {}

    def done(row: Row) -> None:
        rows[row["name"]] = row
        write_index(out_dir, [rows[j.name] for j in jobs if j.name in rows])
        tell(progress, "batch", len(rows), len(jobs))
        if on_row is not None:
            on_row(row, len(rows), len(jobs))

    n_workers = 0
    try:
        with contextlib.ExitStack() as stack:
            # connect first: an unreachable scheduler leaves nothing behind
            client = stack.enter_context(_dask(scheduler, workers, connect_timeout)) \
                if todo else None
            ensure_dir(out_dir)
            for row in known.values():
                done(row)
            if client is not None:
                n_workers = len(client.scheduler_info()["workers"])
                _run(client, todo, done)
    finally:
        # after the local cluster is gone: no task can write any more
        for job in todo:
            if job.name not in rows or rows[job.name]["status"] == "failed":
                remove_partial(job)
        if out_dir.is_dir():
            write_index(out_dir, [rows[j.name] for j in jobs if j.name in rows])
    ordered = tuple(rows[j.name] for j in jobs)
    index = (out_dir / "index.csv", *([out_dir / "index.parquet"]
                                      if (out_dir / "index.parquet").is_file() else []))
    write_aggregates(out_dir, ordered, zones=zs is not None)
    return BatchSummary(out_dir, ordered, index, n_workers, time.perf_counter() - t0)
