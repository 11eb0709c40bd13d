"""Run ``crowdscan`` in a subprocess, watch its progress bar, signal it mid-run.

The progress bar is drawn only on a terminal, so the child's stderr is a
pseudo-terminal: the test reads the bar's ``done/total`` counts from it and
sends the signal once the run is provably under way and not finished — the
interruption is asserted from the progress seen, not hoped for after a sleep.
"""

from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

CROWDSCAN = str(Path(sys.executable).with_name("crowdscan"))
_COUNT = re.compile(rb"(\d+)/(\d+)")
_ANSI = re.compile(rb"\x1b\[[0-9;?]*[A-Za-z]")


@dataclass(frozen=True)
class Interrupted:
    """What :func:`signal_mid_run` saw: the exit code, the progress at the signal, stderr."""

    returncode: int
    done: int
    total: int
    stderr: str

    @property
    def error_lines(self) -> list[str]:
        """The ``crowdscan: error:`` lines of stderr (the bar's escape codes removed)."""
        return [line.strip() for line in self.stderr.splitlines()
                if "crowdscan: error:" in line]


def signal_mid_run(args: list[str], sig: int, *, stage: str, at_least: int = 1,
                   timeout: float = 300.0) -> Interrupted:
    """Start ``crowdscan ARGS``; send ``sig`` once stage ``stage`` shows ``done >= at_least``.

    ``done < total`` is required at that moment, so the run was interrupted
    mid-way (the caller asserts it did not exit 0).
    """
    master, slave = os.openpty()
    env = {**os.environ, "COLUMNS": "120", "LINES": "40"}
    proc = subprocess.Popen([CROWDSCAN, *args], stdout=subprocess.DEVNULL, stderr=slave,
                            stdin=subprocess.DEVNULL, env=env)
    os.close(slave)
    seen = b""
    done = total = -1
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.05)
            if ready:
                try:
                    seen += os.read(master, 65536)
                except OSError:
                    break
            # the latest frame of the bar for this stage: "<stage> … done/total"
            plain = _ANSI.sub(b"", seen)
            line = plain.replace(b"\r", b"\n").split(b"\n")
            hits = [_COUNT.search(x) for x in line if stage.encode() in x]
            counts = [(int(m[1]), int(m[2])) for m in hits if m]
            if counts and at_least <= counts[-1][0] < counts[-1][1]:
                done, total = counts[-1]
                proc.send_signal(sig)
                break
            if proc.poll() is not None:
                break
        proc.wait(timeout=timeout)
        while True:
            ready, _, _ = select.select([master], [], [], 0.1)
            if not ready:
                break
            try:
                chunk = os.read(master, 65536)
            except OSError:
                break
            if not chunk:
                break
            seen += chunk
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(master)
    text = _ANSI.sub(b"", seen).replace(b"\r", b"\n").decode("utf-8", "replace")
    return Interrupted(proc.returncode, done, total, text)


EXIT_CODE = {signal.SIGINT: 2, signal.SIGTERM: 143, signal.SIGHUP: 129, signal.SIGKILL: -9}
"""The documented exit code of a command stopped by each signal (docs/cli.md)."""


def temps(folder: Path) -> list[str]:
    """The temp files and folders crowdscan leaves while writing (``.<name>.<pid>.….tmp``)."""
    if not folder.is_dir():
        return []
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))
