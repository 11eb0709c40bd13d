"""The offline stage's input with ``[pipeline] tentative_history``: each confirmed track's
rows from its birth on (issue 17: most misses on the family were people's first second)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdscan import app
from crowdscan.app.tracking import with_history
from crowdscan.config import Config
from crowdscan.io.results import read_tracks_csv
from crowdscan.pipeline import Pipeline
from crowdscan.tracking.offline import CausalRows
from crowdscan.types import StepResult


def _rows(stamps: np.ndarray, frame: list[int], ids: list[int]) -> CausalRows:
    n = len(frame)
    mean = np.column_stack([np.array(frame, float), np.array(ids, float), np.zeros(n),
                            np.zeros(n)])
    return CausalRows.build(stamps, np.array(frame), np.array(ids), mean,
                            np.tile(np.eye(4), (n, 1, 1)), np.full(n, 0.5))


def test_with_history_adds_the_tentative_rows_of_confirmed_tracks_only() -> None:
    stamps = np.arange(6, dtype=np.int64) * 10**8
    confirmed = _rows(stamps, [3, 4, 5, 4, 5], [1, 1, 1, 7, 7])
    tentative = _rows(stamps, [0, 1, 2, 1, 2, 0], [1, 1, 1, 2, 2, 7])
    out = with_history(confirmed, tentative)
    np.testing.assert_array_equal(out.stamp_ns, stamps)
    # track 2 was never confirmed: its rows stay out; 1 and 7 start at their birth
    np.testing.assert_array_equal(out.track_id, [1, 1, 1, 1, 1, 1, 7, 7, 7])
    np.testing.assert_array_equal(out.frame, [0, 1, 2, 3, 4, 5, 0, 4, 5])
    np.testing.assert_array_equal(out.mean[:, 0], out.frame)      # rows kept whole
    assert with_history(confirmed, _rows(stamps, [0], [2])) is confirmed


@pytest.fixture(scope="module")
def hall(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("history") / "hall"
    app.simulate("hall", root, duration=8.0, seed=3)
    return root


def test_tentative_estimates_are_the_unconfirmed_tracks(hall: Path, tmp_path: Path) -> None:
    seen: list[tuple[set[int], set[int]]] = []

    def observe(pipe: Pipeline, res: StepResult) -> None:
        seen.append(({t.id for t in res.tracks},
                     {t.id for t in pipe.tracker.estimates(tentative=True)}))

    app.track(Config(), hall / "recording.mcap", tmp_path / "o", observers=[observe])
    assert all(not (conf & tent) for conf, tent in seen)
    confirmed = set().union(*(c for c, _ in seen))
    tentative = set().union(*(t for _, t in seen))
    # most confirmed tracks were tentative (and reported) first; some never got confirmed
    assert len(confirmed & tentative) >= 0.8 * len(confirmed)
    assert tentative - confirmed


def test_history_starts_trajectories_earlier_and_misses_less(hall: Path,
                                                             tmp_path: Path) -> None:
    cfg = Config()
    off = cfg.with_pipeline(tentative_history=False)
    app.track(cfg, hall / "recording.mcap", tmp_path / "h", keep_causal=True)
    app.track(off, hall / "recording.mcap", tmp_path / "n", keep_causal=True)
    # the causal rows do not change
    assert (tmp_path / "h" / "tracks_causal.csv").read_bytes() == (
        tmp_path / "n" / "tracks_causal.csv").read_bytes()
    h, n = (read_tracks_csv(tmp_path / k / "tracks.csv") for k in ("h", "n"))
    assert len(h) > len(n)
    assert h.time.min() <= n.time.min()
    mh, mn = (app.evaluate(cfg, tmp_path / k / "tracks.csv", hall / "gt.csv")
              for k in ("h", "n"))
    assert mh.misses < mn.misses
    assert mh.mota > mn.mota
