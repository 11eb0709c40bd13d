"""``crowdscan batch`` against processes of its own: a `dask scheduler` + `dask worker`, Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("distributed", reason="crowdscan[batch] is not installed")

from crowdscan.app.batch import result_name
from crowdscan.app.tracking import track
from crowdscan.config import Config
from crowdscan.io.tables import read_csv_table

BIN = Path(sys.executable).parent
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(
    [str(Path(__file__).resolve().parents[2] / "src"), os.environ.get("PYTHONPATH", "")])}


def _crowdscan(*args: object, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(BIN / "crowdscan"), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=ENV, check=False)


@pytest.fixture
def scheduler(free_port: int) -> Iterator[str]:
    """A scheduler and one single-threaded worker, as a user starts them (docs/cli.md)."""
    port = free_port
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--no-dashboard"], env=ENV,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    procs.append(subprocess.Popen([str(BIN / "dask"), "worker", address, "--nthreads", "1",
                                   "--nworkers", "1", "--no-dashboard"], env=ENV,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    try:
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


def test_batch_on_an_existing_scheduler(scheduler: str, recordings: list[Path],
                                        config_file: Path, config: Config,
                                        tmp_path: Path) -> None:
    done = _crowdscan("batch", *recordings[:2], "--out", tmp_path / "out", "--config",
                      config_file, "--scheduler", scheduler, "--connect-timeout", "60")
    assert done.returncode == 0, done.stderr
    assert "2 processed, 0 skipped (done before), 0 failed" in done.stdout
    assert "on 1 workers" in done.stdout
    index = read_csv_table(tmp_path / "out" / "index.csv")
    assert index["status"] == ["ok", "ok"]
    for rec in recordings[:2]:
        track(config, rec, tmp_path / "alone")
        for name in ("tracks.csv", "counts.csv", "config.toml"):
            assert (tmp_path / "out" / result_name(rec) / name).read_bytes() == \
                (tmp_path / "alone" / name).read_bytes()


def test_an_unreachable_scheduler_is_one_line(recordings: list[Path], tmp_path: Path,
                                              free_port: int) -> None:
    address = f"tcp://127.0.0.1:{free_port}"              # nobody listens there
    done = _crowdscan("batch", recordings[0], "--out", tmp_path / "out", "--scheduler",
                      address, "--connect-timeout", "2", timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip() == (f"crowdscan: error: {address}: cannot reach the Dask "
                                   "scheduler within 2 s (OSError)")
    assert not (tmp_path / "out").exists()


def test_ctrl_c_leaves_no_partial_results(recordings: list[Path], config_file: Path,
                                          tmp_path: Path) -> None:
    out = tmp_path / "out"
    # a terminal's Ctrl-C: SIGINT to the whole process group, the workers included
    p = subprocess.Popen([str(BIN / "crowdscan"), "batch", *recordings, "--out", str(out),
                          "--config", str(config_file), "--workers", "2"], env=ENV,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 300:
            if out.is_dir() and any(f.name.endswith(".partial") for f in out.iterdir()):
                break
            time.sleep(0.05)
        else:
            pytest.fail("no task started within 300 s")
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=300)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 2
    assert err.strip().splitlines()[-1] == "crowdscan: error: interrupted"
    assert "Traceback" not in err
    left = sorted(f.name for f in out.iterdir())
    assert not [n for n in left if n.startswith(".")], left
    for name in left:
        if (out / name).is_dir():                  # finished before the interrupt: complete
            assert (out / name / "batch.json").is_file()
            assert (out / name / "tracks.csv").is_file()
    assert "index.csv" in left
