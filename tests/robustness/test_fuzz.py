"""Fuzzing: damaged recordings and hostile LaserScan fields give a result or a CrowdscanError.

Never another exception, never a traceback: the bytes of a real bag (the
leg_tracker demo bag, when ``../shared`` is there) and of a simulated
``.mcap`` are overwritten, cut and spliced, and LaserScan messages are
written with any field values; each is read through ``open_recording`` and
tracked by ``crowdscan track``'s library call (the demo bag is only read:
tracking it takes seconds).  ``make test`` runs a few hundred
examples (seconds); ``make fuzz`` sets ``CROWDSCAN_FUZZ`` to run that many
times more, randomised.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crowdscan import app
from crowdscan.config import Config
from crowdscan.errors import CrowdscanError
from crowdscan.io.results import read_tracks_csv
from crowdscan.io.rosbag import open_recording

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "io"))
from io_helpers import write_raw_ros2

DEMO_BAG = (Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
            / "demo_stationary_simple_environment.bag")
SCALE = int(os.environ.get("CROWDSCAN_FUZZ", "1"))
S = 10**9


def examples(n: int) -> Any:
    """``n`` examples in ``make test``; ``CROWDSCAN_FUZZ`` times more, randomised (make fuzz)."""
    return settings(max_examples=n * SCALE, derandomize=SCALE == 1, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


# a short learning window, so that a few seconds of scans reach every stage
CONFIG = Config().replace(reference=dataclasses.replace(Config().reference, learn_time=0.5))


def read_and_run(path: Path) -> int:
    """``crowdscan track`` (the library call) on ``path``: frames tracked, or a CrowdscanError.

    The error must be one line naming the file, and the output folder must be
    complete (tracks.csv, counts.csv, config.toml) or absent.
    """
    out = path.with_name(path.name + ".out")
    try:
        summary = app.track(CONFIG, path, out)
    except CrowdscanError as err:
        text = str(err)
        assert text and "\n" not in text, text
        assert text.startswith(str(path)), text  # the file is named
        assert not out.exists()
        return 0
    assert sorted(p.name for p in out.iterdir()) == ["config.toml", "counts.csv", "tracks.csv"]
    tracks = read_tracks_csv(out / "tracks.csv")
    assert np.isfinite(tracks.x).all() and np.isfinite(tracks.y).all()
    return summary.frames


def read(path: Path) -> int:
    """Only the reader: every frame of ``path`` (or a CrowdscanError naming the file)."""
    try:
        with open_recording(path) as rec:
            return sum(1 for _ in rec.frames())
    except CrowdscanError as err:
        text = str(err)
        assert text and "\n" not in text and text.startswith(str(path)), text
        return 0


@pytest.fixture(scope="module")
def sim_mcap(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    out = tmp_path_factory.mktemp("fuzz") / "sim"
    app.simulate("crowd", out, duration=1.0, seed=4, people=6, scanners=2)
    data = (out / "recording.mcap").read_bytes()
    assert read_and_run(out / "recording.mcap") > 20
    return data


@pytest.fixture(scope="module")
def demo_bytes() -> bytes:
    if not DEMO_BAG.exists():
        pytest.skip(f"{DEMO_BAG} not available")
    return DEMO_BAG.read_bytes()


def damage(data: bytes, draw: st.DrawFn) -> bytes:
    """Overwrite, cut, splice or zero bytes (positions anywhere in the file)."""
    buf = bytearray(data)
    n = len(buf)
    kind = draw(st.sampled_from(["overwrite", "truncate", "splice", "zero", "flip"]))
    if kind == "truncate":
        return bytes(buf[:draw(st.integers(0, n - 1))])
    if kind == "splice":
        a = draw(st.integers(0, n - 1))
        b = draw(st.integers(a, min(n, a + 4096)))
        return bytes(buf[:a] + draw(st.binary(max_size=64)) + buf[b:])
    if kind == "zero":
        a = draw(st.integers(0, n - 1))
        m = draw(st.integers(1, 512))
        buf[a:a + m] = bytes(len(buf[a:a + m]))
        return bytes(buf)
    for _ in range(draw(st.integers(1, 16))):
        k = draw(st.integers(0, n - 1))
        buf[k] = draw(st.integers(0, 255)) if kind == "overwrite" else buf[k] ^ (1 << draw(
            st.integers(0, 7)))
    return bytes(buf)


@examples(80)
@given(data=st.data())
def test_damaged_simulated_mcap(sim_mcap: bytes, tmp_path_factory: pytest.TempPathFactory,
                                data: st.DataObject) -> None:
    path = tmp_path_factory.mktemp("m") / "damaged.mcap"
    path.write_bytes(damage(sim_mcap, data.draw))
    read_and_run(path)


@examples(40)
@given(data=st.data())
def test_damaged_demo_bag(demo_bytes: bytes, tmp_path_factory: pytest.TempPathFactory,
                          data: st.DataObject) -> None:
    path = tmp_path_factory.mktemp("b") / "damaged.bag"
    path.write_bytes(damage(demo_bytes, data.draw))
    read(path)   # the pipeline is fuzzed by the other two (a whole run here takes 2 s)


FLOATS = st.one_of(st.floats(width=32), st.sampled_from([0.0, -0.0, 1e-30, 1e30, math.pi,
                                                         -math.pi, 2 * math.pi]))


@st.composite
def laserscans(draw: st.DrawFn) -> list[tuple[str, int, dict[str, object]]]:
    """Messages of one or two topics with any field values (and any ranges)."""
    n = draw(st.integers(1, 40))
    base: dict[str, object] = {}
    for name in ("angle_min", "angle_max", "angle_increment", "time_increment", "scan_time",
                 "range_min", "range_max"):
        if draw(st.booleans()):
            base[name] = draw(FLOATS)
    ranges = st.lists(st.one_of(st.floats(0.0, 30.0, width=32), FLOATS), min_size=n,
                      max_size=n)
    period = draw(st.sampled_from([S // 10, S // 40, S, 1, 20 * S]))
    msgs = []
    for topic in draw(st.sampled_from([("/scan_0",), ("/scan_0", "/scan_1")])):
        for i in range(draw(st.integers(1, 25))):
            over = dict(base, ranges=np.array(draw(ranges), np.float32))
            if draw(st.integers(0, 30)) == 0:   # now and then a message that changes
                over[draw(st.sampled_from(["angle_min", "angle_increment", "frame_id"]))] = \
                    draw(st.one_of(FLOATS, st.text(max_size=5)))
                if isinstance(over.get("frame_id"), float):
                    over["frame_id"] = str(over["frame_id"])
                if isinstance(over.get("angle_min"), str) or isinstance(
                        over.get("angle_increment"), str):
                    continue
            jitter = draw(st.integers(-period, period)) if draw(st.integers(0, 10)) == 0 else 0
            msgs.append((topic, max(0, S + i * period + jitter), over))
    return msgs


@examples(80)
@given(msgs=laserscans())
def test_any_laserscan_fields(tmp_path_factory: pytest.TempPathFactory,
                              msgs: list[tuple[str, int, dict[str, object]]]) -> None:
    path = tmp_path_factory.mktemp("f") / "bag"
    write_raw_ros2(path, msgs, tf=[("world", "scan_0_link", (0, 0, 0), (0, 0, 0, 1)),
                                   ("world", "scan_1_link", (1, 2, 0), (0, 0, 0, 1))])
    read_and_run(path)
