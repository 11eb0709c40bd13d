"""The GIF animation: frame skipping, frame count, and that frames show the tracks."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from crowdscan.errors import ConfigError, InputError
from crowdscan.viz.animate import AnimationParams, ScanAnimation, pick_frames
from crowdscan.viz.data import Trajectories


def _synthetic(n: int = 40) -> tuple[np.ndarray, list[np.ndarray], Trajectories]:
    times = np.arange(n) / 10.0
    pts = [np.array([[t, 1.0], [t + 0.1, 1.1], [2.0, t]]) for t in times]
    t = np.repeat(times, 2)
    ids = np.tile([3, 8], n)
    xy = np.stack((t, np.where(ids == 3, 1.0, 2.0)), axis=1)
    return times, pts, Trajectories.build(t, ids, xy)


def test_pick_frames_even_and_bounded() -> None:
    assert pick_frames(5, 10).tolist() == [0, 1, 2, 3, 4]
    idx = pick_frames(1000, 100)
    assert idx.size == 100 and idx[0] == 0 and idx[-1] == 999
    assert np.all(np.diff(idx) >= 9) and np.all(np.diff(idx) <= 11)
    assert pick_frames(0, 5).size == 0


def test_gif_has_the_skipped_frame_count(tmp_path: Path) -> None:
    times, pts, tracks = _synthetic(40)
    anim = ScanAnimation(times, pts, tracks, background=np.array([[0.0, 0.0], [4.0, 3.0]]),
                         truth=tracks, params=AnimationParams(max_frames=8, dpi=40))
    assert len(anim) == 8
    data = anim.write_gif(tmp_path / "a.gif")
    assert (tmp_path / "a.gif").read_bytes() == data
    gif = Image.open(io.BytesIO(data))
    assert gif.format == "GIF" and gif.n_frames == 8
    # frames differ: the scene moves
    gif.seek(0)
    first = np.asarray(gif.convert("RGB")).copy()
    gif.seek(7)
    last = np.asarray(gif.convert("RGB"))
    assert np.abs(first.astype(int) - last.astype(int)).sum() > 0


def test_frame_shows_tracks_and_title() -> None:
    times, pts, tracks = _synthetic(20)
    anim = ScanAnimation(times, pts, tracks, params=AnimationParams(dpi=40))
    png = anim.frame_png(10)
    img = Image.open(io.BytesIO(png))
    assert img.size == (240, 240)
    assert "2 tracks" in anim._title.get_text()
    assert "t =    1.00 s" in anim._title.get_text()
    assert sorted(t.get_text() for t in anim._labels) == ["3", "8"]


def test_frame_before_any_track_shows_none() -> None:
    times, pts, tracks = _synthetic(20)
    late = tracks.select(tracks.time >= 1.0)
    anim = ScanAnimation(times, pts, late, params=AnimationParams(dpi=40))
    anim.draw(0)
    assert "0 tracks" in anim._title.get_text()


def test_bad_inputs() -> None:
    times, pts, tracks = _synthetic(5)
    with pytest.raises(InputError, match="point sets"):
        ScanAnimation(times, pts[:2], tracks)
    with pytest.raises(InputError, match="decrease"):
        ScanAnimation(times[::-1], pts, tracks)
    with pytest.raises(ConfigError, match="max_frames"):
        AnimationParams(max_frames=0)
    with pytest.raises(InputError, match="no frames"):
        ScanAnimation(np.zeros(0), [], tracks).gif()
