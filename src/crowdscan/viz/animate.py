"""An animated GIF of scans and tracks over time, written by Pillow.

No system ffmpeg is needed: Pillow is a pip dependency (the frames are what
matplotlib's ``PillowWriter`` would hand it; writing them directly avoids a
``savefig`` per frame).  Long recordings are frame-skipped to at most
``max_frames`` evenly spaced frames, so a GIF stays small (a few MB) whatever
the recording's length.

Speed: the static part (axes, walls, scanners) is drawn once and kept as a
bitmap; each frame restores it and draws only the moving artists (points,
tracks, tails, labels, title) — matplotlib's blitting — so a frame costs a few
milliseconds instead of a full figure render.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.text import Text

from crowdscan.errors import InputError
from crowdscan.io.atomic import atomic_write
from crowdscan.params import check
from crowdscan.types import FloatArray, IntArray, Scanner
from crowdscan.viz.data import Trajectories
from crowdscan.viz.plots import draw_scanners, id_colors, new_figure, polylines

__all__ = ["AnimationParams", "ScanAnimation", "pick_frames"]


@dataclass(frozen=True)
class AnimationParams:
    """How the animation is drawn.

    Parameters
    ----------
    max_frames : int
        At most this many frames are drawn; longer inputs are sub-sampled
        evenly (default 150).
    fps : int
        Playback rate of the GIF, frames per second (default 10).
    tail : float
        Seconds of each track's past drawn behind it (default 3).
    size : float
        Figure width and height in inches (default 6).
    dpi : int
        Pixels per inch of the GIF (default 80 → 480 × 480 px).
    """

    max_frames: int = 150
    fps: int = 10
    tail: float = 3.0
    size: float = 6.0
    dpi: int = 80

    def __post_init__(self) -> None:
        check(self.max_frames >= 1, f"max_frames = {self.max_frames} must be >= 1")
        check(self.fps > 0, f"fps = {self.fps} must be > 0")
        check(self.tail >= 0, f"tail = {self.tail} must be >= 0")
        check(self.size > 0, f"size = {self.size} must be > 0")
        check(10 <= self.dpi <= 400, f"dpi = {self.dpi} must be in [10, 400]")


def pick_frames(n: int, max_frames: int) -> IntArray:
    """Indices of at most ``max_frames`` evenly spaced frames of ``n`` (first and last kept)."""
    if n <= 0:
        return np.zeros(0, np.int64)
    if n <= max_frames:
        return np.arange(n, dtype=np.int64)
    return np.unique(np.round(np.linspace(0, n - 1, max_frames)).astype(np.int64))


class ScanAnimation:
    """Scans and tracks over time on one figure, drawable frame by frame.

    Parameters
    ----------
    times : (F,) ndarray
        Frame times, seconds of the recording's clock, increasing.
    points : sequence of (N_f, 2) ndarray
        Per frame, the world-frame returns to draw (e.g. the foreground).
    tracks : Trajectories
        The tracker's output (``tracks.csv``); a frame shows the rows whose
        time is the latest at or before the frame's time, with tails.
    scanners : sequence of Scanner
    background : (B, 2) ndarray, optional
        Static returns drawn once, in grey (e.g. all returns of one frame).
    truth : Trajectories, optional
        Ground-truth positions, drawn as grey crosses.
    extent : (xmin, xmax, ymin, ymax), optional
        Axis limits; by default everything given, with a margin.
    params : AnimationParams, optional
    """

    def __init__(self, times: np.ndarray, points: Sequence[np.ndarray], tracks: Trajectories, *,
                 scanners: Sequence[Scanner] = (), background: np.ndarray | None = None,
                 truth: Trajectories | None = None,
                 extent: tuple[float, float, float, float] | None = None,
                 params: AnimationParams | None = None) -> None:
        self.params = params or AnimationParams()
        self.times: FloatArray = np.asarray(times, np.float64)
        if self.times.ndim != 1 or len(points) != self.times.shape[0]:
            raise InputError(f"animation: {len(points)} point sets for "
                             f"{self.times.shape} frame times")
        if self.times.size and np.any(np.diff(self.times) < 0):
            raise InputError("animation: frame times must not decrease")
        self.points = points
        self.tracks = tracks
        self.truth = truth
        self.frames = pick_frames(self.times.shape[0], self.params.max_frames)
        bg = (np.zeros((0, 2)) if background is None
              else np.asarray(background, np.float64).reshape(-1, 2))
        self._track_times = tracks.times
        p = self.params
        self.figure: Figure = new_figure(p.size, p.size, layout=False)
        self.figure.subplots_adjust(left=0.1, right=0.97, bottom=0.08, top=0.94)
        ax = self.figure.add_subplot()
        self._ax = ax
        ax.scatter(bg[:, 0], bg[:, 1], s=1, c="0.6", rasterized=True)
        draw_scanners(ax, scanners)
        self._truth_art = ax.scatter([], [], marker="x", s=20, c="0.45", linewidths=0.8)
        self._points_art = ax.scatter([], [], s=3, c="#ff7f0e")
        self._tails = LineCollection([], linewidths=1.5)
        ax.add_collection(self._tails)
        self._heads = ax.scatter([], [], s=36, edgecolors="k", linewidths=0.5, zorder=4)
        self._labels: list[Text] = []
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        self._title = ax.set_title("")
        ax.set_xlim(*(extent[:2] if extent else self._auto_extent(bg, scanners)[:2]))
        ax.set_ylim(*(extent[2:] if extent else self._auto_extent(bg, scanners)[2:]))
        self._moving: list[Artist] = [self._truth_art, self._points_art, self._tails,
                                      self._heads, self._title]
        for a in self._moving:
            a.set_animated(True)
        self._background: object | None = None

    def _auto_extent(self, bg: np.ndarray,
                     scanners: Sequence[Scanner]) -> tuple[float, float, float, float]:
        parts = [bg, self.tracks.xy, np.array([[s.pose.x, s.pose.y] for s in scanners]
                                              ).reshape(-1, 2)]
        if self.truth is not None:
            parts.append(self.truth.xy)
        stride = max(1, len(self.points) // 50)
        parts.extend(np.asarray(p, np.float64).reshape(-1, 2) for p in self.points[::stride])
        allp = np.concatenate(parts)
        if allp.size == 0:
            return (-1.0, 1.0, -1.0, 1.0)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        pad = 0.05 * float(max(hi - lo)) + 0.5
        return (float(lo[0] - pad), float(hi[0] + pad), float(lo[1] - pad), float(hi[1] + pad))

    def __len__(self) -> int:
        return int(self.frames.shape[0])

    def draw(self, k: int) -> None:
        """Update the figure's artists to show drawn frame ``k`` (0 ≤ k < len(self))."""
        f = int(self.frames[k])
        t = float(self.times[f])
        pts = np.asarray(self.points[f], np.float64).reshape(-1, 2)
        self._points_art.set_offsets(pts)
        for label in self._labels:
            label.remove()
        self._labels = []
        # the track rows shown are those of the latest track time at or before t
        i = int(np.searchsorted(self._track_times, t + 1e-6, side="right")) - 1
        if i >= 0:
            t_tr = float(self._track_times[i])
            now = self.tracks.at(t_tr)
            past = self.tracks.between(t_tr - self.params.tail, t_tr)
        else:
            now = past = Trajectories.empty()
        self._heads.set_offsets(now.xy)
        self._heads.set_facecolor(id_colors(now.ids) if len(now) else "none")  # type: ignore[arg-type]
        lines, first, _ = polylines(past)
        ids = past.ids[np.lexsort((past.time, past.ids))]
        self._tails.set_segments(lines)
        self._tails.set_color(id_colors(ids[first]) if len(lines) else "none")  # type: ignore[arg-type]
        if len(now) <= 80:
            for (x, y), tid in zip(now.xy, now.ids, strict=True):
                self._labels.append(self._ax.text(float(x) + 0.15, float(y) + 0.15,
                                                  str(int(tid)), fontsize=6, animated=True))
        if self.truth is not None:
            j = self.truth.times
            jj = int(np.searchsorted(j, t + 1e-6, side="right")) - 1
            gt = self.truth.at(float(j[jj])) if jj >= 0 else Trajectories.empty()
            self._truth_art.set_offsets(gt.xy)
        self._title.set_text(f"t = {t:7.2f} s   {len(now)} tracks   {len(pts)} points")

    def render(self, k: int) -> np.ndarray:
        """Draw frame ``k`` onto the kept static bitmap; (H, W, 4) RGBA uint8 pixels."""
        assert isinstance(self.figure.canvas, FigureCanvasAgg)
        # Any: the Agg canvas' blitting methods carry no type annotations
        canvas: Any = self.figure.canvas
        if self._background is None or self.figure.dpi != self.params.dpi:
            self.figure.set_dpi(self.params.dpi)
            canvas.draw()  # everything not animated
            self._background = canvas.copy_from_bbox(self.figure.bbox)
        canvas.restore_region(self._background)
        self.draw(k)
        for artist in [*self._moving, *self._labels]:
            self.figure.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba()).copy()

    def frame_png(self, k: int) -> bytes:
        """PNG of drawn frame ``k`` (for docs and the report)."""
        from PIL import Image

        buf = io.BytesIO()
        Image.fromarray(self.render(k)).convert("RGB").save(buf, format="PNG")
        return buf.getvalue()

    def gif(self) -> bytes:
        """Render every drawn frame into an animated GIF (looping) and return its bytes."""
        from PIL import Image

        if len(self) == 0:
            raise InputError("animation: no frames to draw")
        frames = [Image.fromarray(self.render(k)).convert("RGB") for k in range(len(self))]
        buf = io.BytesIO()
        frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:],
                       duration=round(1000 / self.params.fps), loop=0)
        return buf.getvalue()

    def write_gif(self, path: str | os.PathLike[str]) -> bytes:
        """Write the GIF to ``path`` atomically and return its bytes."""
        data = self.gif()
        atomic_write(path, data)
        return data
