"""Pipeline and config: streaming, time jumps, one scanner, empty input, TOML round trip."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest

from crowdscan.config import Config
from crowdscan.errors import ConfigError, InputError
from crowdscan.pipeline import Pipeline, frames_of
from crowdscan.simulation import simulate
from crowdscan.tomlio import dumps_toml
from crowdscan.types import Frame, Scan


@pytest.fixture(scope="module")
def lab():
    return simulate("lab", duration=5.0, seed=4, scanners=1)


def _cfg(mode: str = "legs") -> Config:
    cfg = Config().with_pipeline(mode=mode)
    return cfg.replace(reference=dataclasses.replace(cfg.reference, learn_time=1.0))


def test_config_round_trip_and_errors() -> None:
    cfg = Config().with_pipeline(mode="bodies")
    text = dumps_toml(cfg.to_dict())
    assert Config.from_dict(tomllib.loads(text)) == cfg
    with pytest.raises(ConfigError, match="unknown table 'trackers'"):
        Config.from_dict({"trackers": {}})
    with pytest.raises(ConfigError, match=r"\[tracker\] unknown key 'qq'"):
        Config.from_dict({"tracker": {"qq": 1.0}})
    with pytest.raises(ConfigError, match="mode"):
        Config.from_dict({"pipeline": {"mode": "feet"}})
    with pytest.raises(ConfigError, match="must be a table"):
        Config.from_dict({"tracker": 3})


def test_one_scanner_bodies_mode_streams(lab) -> None:
    pipe = Pipeline.from_config(_cfg("bodies"), lab.scanners)
    n = 0
    errors = []
    t0 = lab.scans[0].stamp_ns / 1e9
    for res in pipe.run(frames_of(lab.scans, lab.frames)):
        n += 1
        t = res.frame.stamp_ns / 1e9
        if t - t0 > 2.5:   # learnt (1 s) and confirmed: the tracks count the people present
            present = int(np.isclose(lab.gt.time, t, atol=1e-6).sum())
            errors.append(abs(len(res.tracks) - present))
    assert n == len(lab.frames)
    # measured: 0.97 people off on average (never more than 3) of 6, over 31 frames
    assert len(errors) > 25 and np.mean(errors) < 1.15 and max(errors) <= 3
    assert pipe.scanner_counts and pipe.fused_count is not None


def test_empty_input_and_no_scanners(lab) -> None:
    pipe = Pipeline.from_config(_cfg(), lab.scanners)
    assert list(pipe.run([])) == []
    with pytest.raises(InputError, match="no scanners"):
        Pipeline.from_config(_cfg(), [])


def test_time_jumps(lab) -> None:
    pipe = Pipeline.from_config(_cfg("bodies"), lab.scanners)
    frames = list(frames_of(lab.scans, lab.frames))
    for f in frames:
        pipe.step(f)
    last = frames[-1]

    def shifted(frame: Frame, dt_ns: int, index: int) -> Frame:
        scans = tuple(Scan(s.scanner, s.stamp_ns + dt_ns, s.ranges, s.index) for s in frame.scans)
        return Frame(frame.stamp_ns + dt_ns, scans, index)

    # a duplicate frame is skipped, nothing restarts
    res = pipe.step(shifted(last, 0, 10_000))
    assert len(res.detections) == 0 and pipe.restarts == 0
    # a big step back restarts the stateful stages (ids keep counting up)
    ids_before = pipe.tracker.initiator.next_id
    pipe.step(shifted(frames[0], 0, 10_001))
    assert pipe.restarts == 1 and pipe.tracker.initiator.next_id >= ids_before
    # a jump forward by a minute: tracks coast, then end; no crash
    for k, f in enumerate(frames[:5]):
        pipe.step(shifted(f, 60_000_000_000, 10_002 + k))
    assert all(np.isfinite(t.state).all() for t in pipe.tracker.estimates())
