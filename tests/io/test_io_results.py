"""tracks.csv / counts.csv / config.toml: exact round trips, atomicity, bad files."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdscan.errors import InputError
from crowdscan.io.results import (
    FUSED,
    CountsWriter,
    CountTable,
    TracksWriter,
    TrackTable,
    format_time,
    parse_time,
    read_counts_csv,
    read_tracks_csv,
    write_config_toml,
    write_counts_csv,
    write_tracks_csv,
)
from crowdscan.types import TrackEstimate

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
stamps = st.integers(min_value=0, max_value=4 * 10**18)


@given(st.integers(min_value=-(10**18), max_value=4 * 10**18))
def test_time_text_round_trip(ns: int) -> None:
    text = format_time(ns)
    assert len(text.split(".")[1]) == 9  # >= 6 decimals, in fact nanoseconds
    assert parse_time(text) == ns


def test_parse_time_other_forms() -> None:
    assert parse_time("1.5") == 1_500_000_000
    assert parse_time("12") == 12 * 10**9
    assert parse_time("1e-3") == 1_000_000
    with pytest.raises(ValueError, match="not a number"):
        parse_time("1.x")


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(stamps, st.integers(0, 10**9), finite, finite, finite, finite,
                          st.floats(0, 1)), max_size=20))
def test_tracks_round_trip_exact(tmp_path_factory: pytest.TempPathFactory,
                                 rows: list[tuple[int, int, float, float, float, float, float]]
                                 ) -> None:
    path = tmp_path_factory.mktemp("t") / "tracks.csv"
    cols = list(zip(*rows, strict=True)) if rows else [[]] * 7
    table = TrackTable(*(np.array(c) for c in cols))
    assert write_tracks_csv(path, table) == len(rows)
    back = read_tracks_csv(path)
    for name in ("stamp_ns", "track_id", "x", "y", "vx", "vy", "existence"):
        assert np.array_equal(getattr(back, name), getattr(table, name)), name


def test_tracks_header_and_streaming_writer(tmp_path: Path) -> None:
    path = tmp_path / "out" / "tracks.csv"
    est = [TrackEstimate(3, np.array([1.0, 2.0, 0.5, -0.5]), np.eye(4), 0.9),
           TrackEstimate(7, np.array([-1.0, 0.25, 0.0, 0.0]), np.eye(4), 1.0)]
    with TracksWriter(path) as w:
        w.write_estimates(1_403_201_183_698_857_000, est)
        w.write_estimates(1_403_201_183_798_857_000, [])
        w.write_estimates(1_403_201_183_898_857_001, est[:1])
    lines = path.read_text().splitlines()
    assert lines[0] == "time,track_id,x,y,vx,vy,existence"
    assert lines[1] == "1403201183.698857000,3,1.0,2.0,0.5,-0.5,0.9"
    assert lines[3].startswith("1403201183.898857001,3,")
    t = read_tracks_csv(path)
    assert t.track_id.tolist() == [3, 7, 3]
    assert t.time[0] == pytest.approx(1403201183.698857)


def test_writer_is_atomic_on_error(tmp_path: Path) -> None:
    path = tmp_path / "tracks.csv"
    path.write_text("old\n")
    with pytest.raises(RuntimeError), TracksWriter(path) as w:
        w.write(TrackTable([1], [1], [0.0], [0.0], [0.0], [0.0], [1.0]))
        raise RuntimeError("boom")
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["tracks.csv"]  # temp file removed


def test_counts_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "counts.csv"
    table = CountTable(np.array([10**9, 10**9 + 5, 2 * 10**9]), ("/scan_0", FUSED, "/scan_1"),
                       np.array([2.0, 2.4375, 0.1]))
    assert write_counts_csv(path, [table, table]) == 6
    assert path.read_text().splitlines()[:3] == [
        "time,scanner,count", "1.000000000,/scan_0,2.0", "1.000000005,fused,2.4375"]
    back = read_counts_csv(path)
    both = CountTable.concat([table, table])
    assert np.array_equal(back.stamp_ns, both.stamp_ns)
    assert back.scanner == both.scanner
    assert np.array_equal(back.count, both.count)
    with CountsWriter(tmp_path / "c2.csv") as w:
        w.write_count(5, FUSED, 3.0)
    assert read_counts_csv(tmp_path / "c2.csv").scanner == ("fused",)


def test_bad_result_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_tracks_csv(tmp_path / "missing.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("time,id\n")
    with pytest.raises(InputError, match=r"bad.csv: line 1: expected header"):
        read_tracks_csv(bad)
    bad.write_text("time,scanner,count\n1.0,/s,abc\n")
    with pytest.raises(InputError, match=r"line 2: could not convert"):
        read_counts_csv(bad)
    bad.write_text("time,scanner,count\n1.0,/s\n")
    with pytest.raises(InputError, match=r"line 2: expected 3 columns, got 2"):
        read_counts_csv(bad)
    with pytest.raises(InputError, match="column x has 2 rows, expected 1"):
        TrackTable([1], [1], [0.0, 1.0], [0.0], [0.0], [0.0], [1.0])
    with pytest.raises(InputError, match="cannot be written"):
        CountTable([1], ("a,b",), [1.0])


def test_config_toml(tmp_path: Path) -> None:
    cfg = {"mode": "legs", "tracker": {"gate": 3.5, "max_missed": 5, "ids": [1, 2]},
           "frames": {"period_s": 0.0}}
    path = write_config_toml(tmp_path / "run", cfg)
    assert path == tmp_path / "run" / "config.toml"
    assert tomllib.loads(path.read_text()) == cfg
    with pytest.raises(InputError, match="cannot write configuration"):
        write_config_toml(tmp_path, {"bad": object()})


def test_concat() -> None:
    assert len(TrackTable.concat([])) == 0
    a = TrackTable([1], [2], [0.0], [0.0], [0.0], [0.0], [1.0])
    assert TrackTable.concat([a, a]).track_id.tolist() == [2, 2]
    assert len(CountTable.concat([])) == 0


def test_interpolated_column_round_trip_and_old_header(tmp_path: Path) -> None:
    # the offline stage's eighth column: written as 0/1, read back; a file of the
    # causal tracker (seven columns) reads with interpolated None, and taking or
    # concatenating rows keeps the flag
    table = TrackTable([1, 2, 3], [4, 4, 4], [0.0, 0.5, 1.0], [0.0] * 3, [1.0] * 3, [0.0] * 3,
                       [0.9, 0.8, 0.9], interpolated=[False, True, False])
    path = tmp_path / "tracks.csv"
    assert write_tracks_csv(path, table, interpolated=True) == 3
    lines = path.read_text().splitlines()
    assert lines[0] == "time,track_id,x,y,vx,vy,existence,interpolated"
    assert lines[2] == "0.000000002,4,0.5,0.0,1.0,0.0,0.8,1"
    back = read_tracks_csv(path)
    assert back.interpolated is not None and back.interpolated.tolist() == [False, True, False]
    assert back.x.tolist() == [0.0, 0.5, 1.0]
    old = tmp_path / "old.csv"
    write_tracks_csv(old, table)
    assert old.read_text().splitlines()[0] == "time,track_id,x,y,vx,vy,existence"
    assert read_tracks_csv(old).interpolated is None
    assert table.take(np.array([1])).interpolated.tolist() == [True]  # type: ignore[union-attr]
    plain = TrackTable([5], [1], [0.0], [0.0], [0.0], [0.0], [1.0])
    both = TrackTable.concat([plain, table])
    assert both.interpolated is not None and both.interpolated.tolist() == [False, False,
                                                                            True, False]
    assert TrackTable.concat([plain, plain]).interpolated is None


def test_bad_interpolated_column(tmp_path: Path) -> None:
    bad = tmp_path / "tracks.csv"
    bad.write_text("time,track_id,x,y,vx,vy,existence,interpolated\n1.0,1,0,0,0,0,1,yes\n")
    with pytest.raises(InputError, match=r"line 2: interpolated 'yes' is not 0 or 1"):
        read_tracks_csv(bad)
    bad.write_text("time,track_id,x,y,vx,vy,existence,interpolated\n1.0,1,0,0,0,0,1\n")
    with pytest.raises(InputError, match=r"line 2: expected 8 columns, got 7"):
        read_tracks_csv(bad)
    with pytest.raises(InputError, match="column interpolated has 2 rows, expected 1"):
        TrackTable([1], [1], [0.0], [0.0], [0.0], [0.0], [1.0], interpolated=[True, False])
