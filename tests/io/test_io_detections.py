"""The ``detections.csv`` reader and writer: round trip and every malformed row."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdscan.errors import InputError
from crowdscan.io.detections import DetectionTable, read_detections_csv, write_detections_csv
from crowdscan.types import Detections


def one_foot_frames(n_frames: int) -> list[Detections]:
    """Frame 0 without detections (no row), then one new detection per frame."""
    out = []
    for k in range(n_frames):
        xy = np.array([[0.0, 0.12]] if k else np.zeros((0, 2))).reshape(-1, 2)
        out.append(Detections.build(round(k * 0.1 * 1e9), xy, 0.05,
                                    new=np.ones(xy.shape[0], bool)))
    return out


def test_csv_round_trip_and_errors(tmp_path: Path) -> None:
    frames = one_foot_frames(20)
    path = tmp_path / "detections.csv"
    write_detections_csv(path, frames)
    back = read_detections_csv(path)
    want = DetectionTable.from_detections(frames)
    np.testing.assert_allclose(back.time, want.time, atol=1e-9)
    np.testing.assert_allclose(back.xy, want.xy, atol=1e-6)
    assert np.array_equal(back.new, want.new)
    for text, msg in [
        ("t,x,y\n", "line 1: expected header"),
        ("time,x,y,intensity,new\n1.0,2.0\n", "line 2: expected 5 columns"),
        ("time,x,y,intensity,new\n1.0,a,2.0,1,1\n", "line 2: could not convert"),
        ("time,x,y,intensity,new\n1.0,nan,2.0,1,1\n", "line 2: non-finite"),
        ("time,x,y,intensity,new\n1.0,1.0,2.0,0,1\n", "line 2: intensity = '0'"),
        ("time,x,y,intensity,new\n2.0,1,2,1,1\n1.0,1,2,1,1\n", "line 3: time goes backwards"),
    ]:
        path.write_text(text)
        with pytest.raises(InputError, match=msg):
            read_detections_csv(path)
