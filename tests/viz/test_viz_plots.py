"""Each figure draws from a small synthetic result and produces a non-empty image."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
from PIL import Image

from crowdscan.errors import InputError
from crowdscan.types import ExtendedObject, Scanner, ScannerPose, Segment
from crowdscan.viz import plots
from crowdscan.viz.data import Trajectories


def _png_array(fig: object) -> np.ndarray:
    png = plots.figure_png(fig, dpi=60)  # type: ignore[arg-type]
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def _color_pixels(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> int:
    return int((np.abs(img - np.array(rgb)).sum(axis=2) < tol).sum())


def _has_color(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> bool:
    return _color_pixels(img, rgb, tol) > 0


def _non_empty(img: np.ndarray) -> None:
    assert img.shape[0] > 100 and img.shape[1] > 100
    # more than a blank canvas: many distinct colours
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20


def _scanners() -> list[Scanner]:
    return [
        Scanner("/scan_0", "laser_0", -math.pi / 2, math.radians(0.5), 361, 0.05, 30.0,
                ScannerPose(0.0, 0.0, math.pi / 4)),
        Scanner("/scan_1", "laser_1", -math.pi / 2, math.radians(0.5), 361, 0.05, 30.0,
                ScannerPose(10.0, 0.0, 3 * math.pi / 4)),
    ]


def _tracks() -> Trajectories:
    t = np.repeat(np.arange(20) * 0.1, 3)
    ids = np.tile([1, 2, 5], 20)
    xy = np.stack((t + ids, 0.5 * t * ids), axis=1)
    return Trajectories.build(t, ids, xy)


def test_scene_draws_points_scanners_and_tracks() -> None:
    rng = np.random.default_rng(0)
    bg = rng.uniform(0, 10, (300, 2))
    fg = rng.uniform(3, 5, (40, 2))
    img = _png_array(plots.plot_scene(background=bg, foreground=fg, scanners=_scanners(),
                                      tracks=_tracks(), truth=_tracks()))
    _non_empty(img)
    assert _has_color(img, (255, 127, 14))  # foreground orange


def test_scene_foreground_colour_grows_with_foreground() -> None:
    rng = np.random.default_rng(0)
    fg = rng.uniform(3, 5, (200, 2))
    kw = {"background": np.zeros((0, 2)), "scanners": _scanners()}
    empty = _png_array(plots.plot_scene(foreground=np.zeros((0, 2)), **kw))  # type: ignore[arg-type]
    full = _png_array(plots.plot_scene(foreground=fg, **kw))  # type: ignore[arg-type]
    assert _color_pixels(full, (255, 127, 14)) > _color_pixels(empty, (255, 127, 14)) + 100


def test_accumulation_marks_new_maxima() -> None:
    y, x = np.mgrid[0:60, 0:80]
    img = np.exp(-((x - 20) ** 2 + (y - 30) ** 2) / 8.0) * 30
    den = img / img.sum()
    fig = plots.plot_accumulation(image=img, density=den, extent=(0, 0.8, 0, 0.6),
                                  maxima=np.array([[0.2, 0.3], [0.6, 0.3]]),
                                  new=np.array([True, False]),
                                  foreground=np.array([[0.21, 0.3]]))
    out = _png_array(fig)
    _non_empty(out)
    assert _has_color(out, (214, 39, 40))  # red star of the new maximum
    with pytest.raises(InputError, match="image"):
        plots.plot_accumulation(image=img, density=den[:10], extent=(0, 1, 0, 1),
                                maxima=np.zeros((0, 2)))


def test_occupancy_grid_polar() -> None:
    angles = np.linspace(-1.0, 1.0, 91)
    edges = np.linspace(0, 5, 51)
    prob = np.full((91, 50), 0.5)
    prob[:, :30] = 0.1
    prob[:, 30] = 0.9995
    img = _png_array(plots.plot_occupancy_grid(probability=prob, angles=angles,
                                               range_edges=edges, ranges=np.full(91, 3.05)))
    _non_empty(img)
    with pytest.raises(InputError, match="does not match"):
        plots.plot_occupancy_grid(probability=prob[:, :10], angles=angles, range_edges=edges)


def test_static_dynamic_colours_dynamic_returns() -> None:
    xy = np.stack((np.linspace(0, 5, 100), np.ones(100)), axis=1)
    static = np.arange(100) > 10
    img = _png_array(plots.plot_static_dynamic(xy=xy, static=static, scanners=_scanners()[:1]))
    _non_empty(img)
    assert _has_color(img, (214, 39, 40))
    img2 = _png_array(plots.plot_static_dynamic(xy=xy, static=np.ones(100, bool)))
    assert _color_pixels(img, (214, 39, 40)) > _color_pixels(img2, (214, 39, 40)) + 20
    with pytest.raises(InputError, match="mask"):
        plots.plot_static_dynamic(xy=xy, static=static[:5])


def test_segments_ellipses_with_probabilities() -> None:
    xy = np.stack((np.linspace(1, 1.6, 12), np.full(12, 2.0)), axis=1)
    segs = [
        Segment(0, np.arange(12), xy, 0.3, 0.3 * 0.9, -1, 0.6),
        Segment(0, np.arange(6), xy[:6], 1.0, 0.7 * 0.95, 0, 0.3),
        Segment(0, np.arange(6, 12), xy[6:], 1.0, 0.7 * 0.95, 0, 0.3),
    ]
    fig = plots.plot_segments(segs, returns=xy, scanners=_scanners()[:1])
    assert "Σ P(p_i) = 1.60" in fig.axes[0].get_title()
    _non_empty(_png_array(fig))


def test_objects_ellipses() -> None:
    objs = [ExtendedObject(np.array([2.0, 2.0]), np.array([0.3, 0.15]), 0.5, 0.8),
            ExtendedObject(np.array([2.6, 2.1]), np.array([0.25, 0.2]), -0.3, 0.4)]
    pts = np.array([[1.8, 1.9], [2.1, 2.0], [2.5, 2.0], [2.7, 2.2]])
    fig = plots.plot_objects(objs, points=pts, point_scanner=np.array([0, 0, 1, 1]),
                             scanners=_scanners(), truth=np.array([[2.0, 2.0], [2.6, 2.1]]))
    assert "2 objects" in fig.axes[0].get_title()
    _non_empty(_png_array(fig))


def test_count_error_reports_stats() -> None:
    t = np.arange(200) / 12.5
    rng = np.random.default_rng(1)
    fuzzy = rng.normal(0, 0.2, 200)
    thr = rng.integers(-1, 2, 100).astype(float)
    fig = plots.plot_count_error({"fuzzy": (t, fuzzy), "threshold 0.25 m": (t[::2], thr)})
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels[0] == f"fuzzy: mean|Δn| {np.mean(np.abs(fuzzy)):.3f}, var {np.var(fuzzy):.3f}"
    _non_empty(_png_array(fig))
    with pytest.raises(InputError, match="fuzzy"):
        plots.plot_count_error({"fuzzy": (t, fuzzy[:3])})


def test_count_comparison_ratio_in_title() -> None:
    f = np.arange(0, 500, 50)
    true = np.full(10, 40)
    est = np.full(10, 42)
    correct = np.full(10, 38)
    fig = plots.plot_count_comparison(f, true, est, correct=correct)
    assert "ratio avg 95.0 %" in fig.axes[0].get_title()
    _non_empty(_png_array(fig))


def test_timings_bars() -> None:
    fig = plots.plot_timings({"background": 0.2, "detector": 1.1, "tracker": 0.7})
    img = _png_array(fig)
    assert img.shape[1] > 100 and _has_color(img, (31, 119, 180))


def test_save_png_atomic(tmp_path: object) -> None:
    from pathlib import Path

    out = Path(str(tmp_path)) / "sub" / "f.png"
    plots.save_png(plots.plot_timings({"a": 1.0}), out)
    assert out.read_bytes()[:4] == b"\x89PNG"
    assert [p.name for p in out.parent.iterdir()] == ["f.png"]


def test_id_colors_stable() -> None:
    a = plots.id_colors(np.array([3, 4, 3]))
    assert np.array_equal(a[0], a[2]) and not np.array_equal(a[0], a[1])


def test_occupancy_pooling_keeps_thin_walls_visible() -> None:
    angles = np.linspace(-1.5, 1.5, 361)
    edges = np.arange(601) * 0.05  # 30 m in 5 cm bins: one bin is thinner than a pixel
    prob = np.full((361, 600), 0.5)
    prob[:, 300] = 1.0  # a wall at 15 m, one bin thick
    red = (165, 0, 38)  # RdYlBu_r at 1.0
    pooled = _png_array(plots.plot_occupancy_grid(probability=prob, angles=angles,
                                                  range_edges=edges))
    raw = _png_array(plots.plot_occupancy_grid(probability=prob, angles=angles,
                                               range_edges=edges, max_bins=10_000))
    # (both include the colour bar's red end; the difference is the wall)
    assert _color_pixels(pooled, red, 60) > _color_pixels(raw, red, 60) + 60
