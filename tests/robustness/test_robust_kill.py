"""Kill-safety: a killed or interrupted command leaves its outputs complete or absent."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from robust_gen import World, generate, hokuyo, standard_people

CROWDSCAN = str(Path(sys.executable).with_name("crowdscan"))


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("robust_kill")
    world = World([hokuyo("/scan", "laser", (0.3, 0.3, math.pi / 4))], standard_people(3),
                  duration=120.0, start_s=1.7e9)
    return generate(world, root / "rec", fmt="ros1", tf="flat").path


def _complete_or_absent(out: Path, names: tuple[str, ...]) -> None:
    for name in names:
        f = out / name
        if f.exists():  # complete: ends with a newline, header and rows of equal width
            text = f.read_text()
            assert text.endswith("\n"), name
            if name.endswith(".csv"):
                widths = {line.count(",") for line in text.splitlines()}
                assert len(widths) == 1, (name, widths)


@pytest.mark.skipif(not Path(CROWDSCAN).exists(), reason="console script not installed")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_interrupted_track_leaves_no_partial_output(recording: Path, tmp_path: Path,
                                                    sig: signal.Signals) -> None:
    out = tmp_path / "out"
    proc = subprocess.Popen([CROWDSCAN, "track", str(recording), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    # well inside the run (~6 s for the 120 s recording on this machine; a faster one
    # that finishes first leaves everything complete, which is checked too)
    time.sleep(2.0)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    names = ("tracks.csv", "counts.csv", "config.toml")
    _complete_or_absent(out, names)
    if proc.returncode != 0 and out.exists():
        # nothing visible half-written; an interrupt also removes its temp files
        assert not any((out / n).exists() for n in ("tracks.csv", "counts.csv"))
        if sig == signal.SIGINT:
            assert proc.returncode == 2
            assert err.decode().strip().splitlines()[-1].startswith("crowdscan: error:")
            assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]
