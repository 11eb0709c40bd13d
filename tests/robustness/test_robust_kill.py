"""Kill-safety: a command stopped mid-run leaves its outputs complete or absent, no temp files.

Each run is signalled once its progress bar shows it under way and not done
(``kill_helpers.signal_mid_run``), and the exit code proves it did not finish.
SIGINT, SIGTERM and SIGHUP unwind: one line on stderr, the documented exit
code, no output and no temp file.  SIGKILL cannot be handled: its temps stay,
and the next run into the same folder removes them.
"""

from __future__ import annotations

import math
import signal
from pathlib import Path

import pytest
from click.testing import CliRunner
from kill_helpers import CROWDSCAN, EXIT_CODE, Interrupted, signal_mid_run, temps
from robust_gen import World, generate, hokuyo, standard_people

from crowdscan.cli import main

pytestmark = pytest.mark.skipif(not Path(CROWDSCAN).exists(),
                                reason="console script not installed")
SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("robust_kill")
    world = World([hokuyo("/scan", "laser", (0.3, 0.3, math.pi / 4))], standard_people(3),
                  duration=60.0, start_s=1.7e9)
    return generate(world, root / "rec", fmt="ros1", tf="flat").path


@pytest.fixture(scope="module")
def results(recording: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("robust_kill_results") / "res"
    res = CliRunner().invoke(main, ["track", str(recording), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def _stopped_cleanly(run_sig: int, got: Interrupted, out: Path, parent: Path) -> None:
    # interrupted mid-run: the bar showed done < total, and the command did not finish
    assert 0 < got.done < got.total, got
    assert got.returncode == EXIT_CODE[signal.Signals(run_sig)], got.stderr[-500:]
    assert len(got.error_lines) == 1, got.stderr[-500:]
    assert got.stderr.strip().splitlines()[-1].strip() == got.error_lines[0]
    # the output folder was this run's: gone, and nothing beside it
    assert not out.exists(), sorted(p.name for p in out.iterdir())
    assert temps(parent) == []


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_track_stopped_mid_run(recording: Path, tmp_path: Path, sig: int) -> None:
    out = tmp_path / "out"
    got = signal_mid_run(["track", str(recording), "--out", str(out)], sig, stage="track",
                         at_least=200)
    _stopped_cleanly(sig, got, out, tmp_path)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP],
                         ids=lambda s: signal.Signals(s).name)
def test_export_stopped_mid_run(recording: Path, results: Path, tmp_path: Path,
                                sig: int) -> None:
    out = tmp_path / "view" / "viz.mcap"
    got = signal_mid_run(["export", str(results), str(recording), "--mcap", str(out)], sig,
                         stage="export")
    _stopped_cleanly(sig, got, out.parent, tmp_path)


def test_simulate_stopped_while_writing(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    got = signal_mid_run(["simulate", "hall", "--out", str(out), "--duration", "20"],
                         signal.SIGTERM, stage="writing")
    _stopped_cleanly(signal.SIGTERM, got, out, tmp_path)


def test_a_killed_runs_temps_are_removed_by_the_next_run(recording: Path,
                                                         tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    got = signal_mid_run(["track", str(recording), "--out", str(out), "--causal"],
                         signal.SIGKILL,
                         stage="track", at_least=200)
    assert 0 < got.done < got.total and got.returncode == -9
    left = temps(out)
    # SIGKILL cannot be handled: the half-written files are temps named by the dead pid
    assert {n.split(".")[1] for n in left} >= {"tracks", "counts"}, left
    assert not (out / "tracks.csv").exists()
    res = CliRunner().invoke(main, ["detect", str(recording), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert temps(out) == []
    assert sorted(p.name for p in out.iterdir()) == ["config.toml", "detections.csv"]
