"""The papers' figures, each drawn from results (never re-computed here).

Every function takes what a stage produced — points, masks, grids, segments,
objects, counts, trajectories — and returns a :class:`matplotlib.figure.Figure`
drawn with the Agg canvas (no display, no ``pyplot`` global state), so the
functions are safe in tests, servers and threads.  :func:`figure_png` and
:func:`save_png` turn a figure into PNG bytes or an atomically written file.

The figures follow the sources:

========================================  =====================================
function                                  source
========================================  =====================================
:func:`plot_scene`                        [C] Fig. 15 (scene, scanners, tracks)
:func:`plot_accumulation`                 [C] Fig. 7–9 (accumulated image, Parzen)
:func:`plot_occupancy_grid`               [R] Fig. 1 (polar occupancy grid)
:func:`plot_static_dynamic`               [R] Fig. 2 (static / dynamic returns)
:func:`plot_segments`                     [R] Fig. 6 (fuzzy segments, P(p_i))
:func:`plot_objects`                      [R] Fig. 8 (fused objects)
:func:`plot_count_error`                  [R] Fig. 5 (Δn over scans)
:func:`plot_count_comparison`             [C] Fig. 11 and 20 (true vs. estimated)
:func:`plot_timings`                      per-stage cost (ms per frame)
========================================  =====================================
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse
from matplotlib.projections.polar import PolarAxes

from crowdscan.colors import id_colors
from crowdscan.errors import InputError
from crowdscan.io.atomic import atomic_write
from crowdscan.types import BoolArray, ExtendedObject, FloatArray, IntArray, Scanner, Segment
from crowdscan.viz.data import Trajectories

__all__ = [
    "draw_scanners",
    "draw_trajectories",
    "figure_png",
    "id_colors",
    "new_figure",
    "plot_accumulation",
    "plot_count_comparison",
    "plot_count_error",
    "plot_objects",
    "plot_occupancy_grid",
    "plot_scene",
    "plot_segments",
    "plot_static_dynamic",
    "plot_timings",
    "polylines",
    "save_png",
]

_SCANNER_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#8c564b", "#e377c2")


def new_figure(width: float = 7.0, height: float = 6.0, *, layout: bool = True) -> Figure:
    """A figure bound to the Agg canvas (nothing is ever shown).

    ``layout=False`` skips the constrained layout (for animations: the layout
    would be recomputed for every frame).
    """
    fig = Figure(figsize=(width, height), layout="constrained" if layout else None)
    FigureCanvasAgg(fig)
    return fig


def figure_png(fig: Figure, dpi: int = 100) -> bytes:
    """Render ``fig`` to PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def save_png(fig: Figure, path: str | os.PathLike[str], dpi: int = 100) -> None:
    """Write ``fig`` as a PNG file atomically (temp file + rename)."""
    atomic_write(path, figure_png(fig, dpi))


def _equal_axes(ax: Axes, title: str, adjustable: str = "datalim") -> None:
    ax.set_aspect("equal", adjustable=adjustable)  # type: ignore[arg-type]
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.grid(True, linewidth=0.3, alpha=0.5)


def _legend(ax: Axes) -> None:
    """A small legend with readable markers whatever the points' own size."""
    from matplotlib.collections import PathCollection

    if not ax.get_legend_handles_labels()[0]:
        return
    leg = ax.legend(loc="upper right", fontsize=7)
    for handle in leg.legend_handles:
        if isinstance(handle, PathCollection):
            handle.set_sizes([16.0])


def draw_scanners(ax: Axes, scanners: Sequence[Scanner], fov_length: float = 1.0) -> None:
    """Mark each scanner's position and the edges of its field of view."""
    for k, sc in enumerate(scanners):
        color = _SCANNER_COLORS[k % len(_SCANNER_COLORS)]
        p = sc.pose
        ends = np.array([sc.angle_min, sc.angle_max]) + p.yaw
        for a in ends:
            ax.plot([p.x, p.x + fov_length * math.cos(a)], [p.y, p.y + fov_length * math.sin(a)],
                    color=color, linewidth=0.8, alpha=0.8)
        ax.plot([p.x], [p.y], marker="^", color=color, markersize=8, markeredgecolor="k",
                linestyle="none", label=f"scanner {sc.name}", zorder=5)


def polylines(rows: Trajectories) -> tuple[list[FloatArray], IntArray, BoolArray]:
    """One (n_i, 2) polyline per id, in time order; index of each id's first row; last-row mask.

    Indices and mask refer to the rows sorted by ``(id, time)``.  One path per
    id (not per segment) keeps drawing cheap for long runs.
    """
    order = np.lexsort((rows.time, rows.ids))
    ids, xy = rows.ids[order], rows.xy[order]
    cuts = np.flatnonzero(ids[1:] != ids[:-1]) + 1
    first = np.r_[0, cuts].astype(np.int64) if ids.size else np.zeros(0, np.int64)
    last = np.zeros(ids.size, bool)
    if ids.size:
        last[np.r_[cuts - 1, ids.size - 1]] = True
    return (np.split(xy, cuts) if ids.size else []), first, last


def draw_trajectories(ax: Axes, tracks: Trajectories, *, linewidth: float = 1.4,
                      label_ids: bool = True, alpha: float = 0.95) -> None:
    """Draw every id's path as one line coloured by id (one LineCollection, no loop per row)."""
    if len(tracks) == 0:
        return
    lines, first, last = polylines(tracks)
    order = np.lexsort((tracks.time, tracks.ids))
    ids, xy = tracks.ids[order], tracks.xy[order]
    ax.add_collection(LineCollection(lines, colors=id_colors(ids[first]),
                                     linewidths=linewidth, alpha=alpha))
    # last position of each id: a dot and its label
    ax.scatter(xy[last, 0], xy[last, 1], s=14, c=id_colors(ids[last]), zorder=4)
    if label_ids and last.sum() <= 120:
        for (x, y), i in zip(xy[last], ids[last], strict=True):
            ax.annotate(str(int(i)), (x, y), xytext=(3, 3), textcoords="offset points",
                        fontsize=6)
    ax.update_datalim(xy)
    ax.autoscale_view()


def plot_scene(*, background: np.ndarray, foreground: np.ndarray,
               scanners: Sequence[Scanner] = (), tracks: Trajectories | None = None,
               truth: Trajectories | None = None, title: str = "Scene") -> Figure:
    """The scene as in [C] Fig. 15: static and moving returns, scanners, trajectories by id.

    Parameters
    ----------
    background : (N, 2) ndarray
        World-frame static returns (e.g. of one frame, or several stacked).
    foreground : (M, 2) ndarray
        World-frame moving returns.
    scanners : sequence of Scanner
        Drawn at their poses with their field-of-view edges.
    tracks : Trajectories, optional
        Estimated trajectories (``tracks.csv``), one colour per id.
    truth : Trajectories, optional
        Ground-truth paths, drawn thin and grey beneath the tracks.
    title : str

    Returns
    -------
    Figure
    """
    bg = np.asarray(background, np.float64).reshape(-1, 2)
    fg = np.asarray(foreground, np.float64).reshape(-1, 2)
    fig = new_figure(7.5, 7.0)
    ax = fig.add_subplot()
    if truth is not None and len(truth):
        lines, _, _ = polylines(truth)
        ax.add_collection(LineCollection(lines, colors="0.6", linewidths=3.0, alpha=0.35,
                                         label="ground truth"))
        ax.update_datalim(truth.xy)
    if len(bg):
        ax.scatter(bg[:, 0], bg[:, 1], s=1.0, c="0.35",
                   label="returns" if not len(fg) else "background returns", rasterized=True)
    if len(fg):
        ax.scatter(fg[:, 0], fg[:, 1], s=3.0, c="#ff7f0e", label="foreground returns",
                   zorder=3, rasterized=True)
    draw_scanners(ax, scanners)
    if tracks is not None:
        draw_trajectories(ax, tracks)
        n_ids = len(tracks.unique_ids)
        title = f"{title} — {n_ids} trajectories"
    _equal_axes(ax, title)
    _legend(ax)
    return fig


def plot_accumulation(*, image: np.ndarray, density: np.ndarray,
                      extent: tuple[float, float, float, float], maxima: np.ndarray,
                      new: np.ndarray | None = None, foreground: np.ndarray | None = None,
                      title: str = "Accumulated distribution") -> Figure:
    """The accumulated image and its Parzen density with the stance feet ([C] Fig. 7–9).

    Parameters
    ----------
    image : (H, W) ndarray
        Counts of foreground points per cell over the sliding window ([C] §4.2);
        row 0 is the lowest ``y``.
    density : (H, W) ndarray
        The Parzen density ``p̂`` on the same cells ([C] eq. 1–2).
    extent : (xmin, xmax, ymin, ymax)
        World coordinates of the image's outer cell edges.
    maxima : (K, 2) ndarray
        Local maxima of the density (world frame).
    new : (K,) ndarray of bool, optional
        True for newly appeared maxima — the stance-foot measurements ([C] Fig. 9).
    foreground : (N, 2) ndarray, optional
        The current frame's foreground points, overlaid on the image.
    title : str

    Returns
    -------
    Figure
    """
    img = np.asarray(image, np.float64)
    den = np.asarray(density, np.float64)
    if img.ndim != 2 or img.shape != den.shape:
        raise InputError(f"accumulation: image {img.shape} and density {den.shape} must be "
                         "equal 2-D shapes")
    mx = np.asarray(maxima, np.float64).reshape(-1, 2)
    is_new = np.ones(len(mx), bool) if new is None else np.asarray(new, bool)
    fig = new_figure(12.0, 5.6)
    ax1, ax2 = fig.subplots(1, 2, sharex=True, sharey=True)
    im1 = ax1.imshow(img, origin="lower", extent=extent, cmap="gray_r", interpolation="nearest")
    fig.colorbar(im1, ax=ax1, shrink=0.8, label="points per cell")
    if foreground is not None:
        fg = np.asarray(foreground, np.float64).reshape(-1, 2)
        ax1.scatter(fg[:, 0], fg[:, 1], s=4, c="#ff7f0e", label="current frame")
        ax1.legend(loc="upper right", fontsize=7)
    _equal_axes(ax1, "accumulated image ([C] Fig. 7)", "box")
    im2 = ax2.imshow(den, origin="lower", extent=extent, cmap="viridis", interpolation="bilinear")
    fig.colorbar(im2, ax=ax2, shrink=0.8, label="Parzen density p̂")
    if mx.size:
        ax2.scatter(mx[~is_new, 0], mx[~is_new, 1], s=40, facecolors="none", edgecolors="w",
                    linewidths=1.0, label="persisting maximum")
        ax2.scatter(mx[is_new, 0], mx[is_new, 1], s=90, marker="*", c="#d62728",
                    edgecolors="k", linewidths=0.5, label="new maximum = stance foot")
        ax2.legend(loc="upper right", fontsize=7)
    _equal_axes(ax2, "Parzen density and stance feet ([C] Fig. 8–9)", "box")
    # overlays outside the image must not widen the view
    for ax in (ax1, ax2):
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
    fig.suptitle(title)
    return fig


def plot_occupancy_grid(*, probability: np.ndarray, angles: np.ndarray,
                        range_edges: np.ndarray, ranges: np.ndarray | None = None,
                        static_threshold: float = 0.999, max_bins: int = 150,
                        title: str = "Polar occupancy grid") -> Figure:
    """One scanner's polar occupancy grid, in its own frame ([R] Fig. 1).

    Parameters
    ----------
    probability : (B, R) ndarray
        ``p(c | z_1..t)`` per beam (or angle bin) and range bin ([R] eq. 1–2).
    angles : (B,) ndarray
        Beam (bin centre) angles in the scanner frame, radians, equally spaced.
    range_edges : (R + 1,) ndarray
        Range bin edges, metres.
    ranges : (B,) ndarray, optional
        The latest scan's ranges, overlaid as points.
    static_threshold : float
        Cells above it are static ([R]: 0.999); marked in the colour bar.
    max_bins : int
        For display, range bins are max-pooled down to at most about this many
        (a wall one 5 cm bin thick would be thinner than a pixel).
    title : str

    Returns
    -------
    Figure
    """
    prob = np.asarray(probability, np.float64)
    ang = np.asarray(angles, np.float64)
    edges = np.asarray(range_edges, np.float64)
    if prob.shape != (ang.size, edges.size - 1):
        raise InputError(f"occupancy grid: probability {prob.shape} does not match "
                         f"{ang.size} angles × {edges.size - 1} range bins")
    step = float(np.median(np.diff(ang))) if ang.size > 1 else 0.01
    theta = np.r_[ang - step / 2, ang[-1] + step / 2] if step > 0 else np.r_[ang + step / 2,
                                                                             ang[-1] - step / 2]
    # display only: pool range bins (max) so that one-bin-thin walls stay visible
    pool = max(1, math.ceil(prob.shape[1] / max_bins))
    if pool > 1:
        nb = math.ceil(prob.shape[1] / pool)
        padded = np.zeros((prob.shape[0], nb * pool))
        padded[:, :prob.shape[1]] = prob
        prob = padded.reshape(prob.shape[0], nb, pool).max(axis=2)
        edges = np.r_[edges[::pool][:nb], edges[-1]]
    fig = new_figure(7.5, 6.0)
    ax = fig.add_subplot(projection="polar")
    assert isinstance(ax, PolarAxes)
    mesh = ax.pcolormesh(theta, edges, prob.T, cmap="RdYlBu_r", vmin=0.0, vmax=1.0,
                         shading="flat", rasterized=True)
    cbar = fig.colorbar(mesh, ax=ax, shrink=0.8, label="p(occupied)")
    cbar.ax.axhline(static_threshold, color="k", linewidth=1.5)
    if ranges is not None:
        r = np.asarray(ranges, np.float64)
        ok = np.isfinite(r)
        ax.scatter(ang[ok], r[ok], s=0.8, c="#1f77b4", alpha=0.7, label="latest scan")
        ax.legend(loc="lower left", fontsize=7)
    lo, hi = float(min(theta[0], theta[-1])), float(max(theta[0], theta[-1]))
    ax.set_thetamin(math.degrees(lo))
    ax.set_thetamax(math.degrees(hi))
    ax.set_rmax(float(edges[-1]))
    ax.set_title(title)
    return fig


def plot_static_dynamic(*, xy: np.ndarray, static: np.ndarray,
                        scanners: Sequence[Scanner] = (),
                        title: str = "Static and dynamic returns") -> Figure:
    """A scan's returns split into static and dynamic ([R] Fig. 2).

    Parameters
    ----------
    xy : (N, 2) ndarray
        Returns (world frame or a scanner's frame).
    static : (N,) ndarray of bool
        The background model's decision per return.
    scanners : sequence of Scanner
    title : str

    Returns
    -------
    Figure
    """
    p = np.asarray(xy, np.float64).reshape(-1, 2)
    st = np.asarray(static, bool)
    if st.shape != (p.shape[0],):
        raise InputError(f"static/dynamic: mask {st.shape} does not match {p.shape[0]} points")
    fig = new_figure(7.0, 6.0)
    ax = fig.add_subplot()
    ax.scatter(p[st, 0], p[st, 1], s=2, c="0.3", label=f"static ({int(st.sum())})",
               rasterized=True)
    ax.scatter(p[~st, 0], p[~st, 1], s=8, c="#d62728", label=f"dynamic ({int((~st).sum())})",
               zorder=3)
    draw_scanners(ax, scanners)
    _equal_axes(ax, title)
    _legend(ax)
    return fig


def _zoom(ax: Axes, xy: np.ndarray, margin: float) -> None:
    """Limit the view to the bounding box of ``xy`` (K, 2) grown by ``margin``."""
    lo, hi = xy.min(axis=0) - margin, xy.max(axis=0) + margin
    # equal aspect on a fixed view: the box adapts, not the limits
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlim(float(lo[0]), float(hi[0]))
    ax.set_ylim(float(lo[1]), float(hi[1]))


def _ellipse_of(xy: np.ndarray, pad: float) -> tuple[FloatArray, float, float, float]:
    """Centre, semi-axes (long, short) and angle of the PCA ellipse of ``xy`` (K, 2)."""
    c = xy.mean(axis=0)
    if len(xy) < 2:
        return c, pad, pad, 0.0
    vals, vecs = np.linalg.eigh(np.cov((xy - c).T))
    # spread of a uniform run along an axis is length/√12 → semi-axis √3·σ
    a = math.sqrt(3.0 * max(float(vals[1]), 0.0)) + pad
    b = math.sqrt(3.0 * max(float(vals[0]), 0.0)) + pad
    return c, a, b, math.atan2(float(vecs[1, 1]), float(vecs[0, 1]))


def plot_segments(segments: Sequence[Segment], *, returns: np.ndarray | None = None,
                  scanners: Sequence[Scanner] = (), min_probability: float = 0.02,
                  pad: float = 0.04, margin: float = 0.8,
                  title: str = "Fuzzy segments") -> Figure:
    """The split tree's segments as ellipses labelled with ``P(p_i)`` ([R] Fig. 6).

    Parameters
    ----------
    segments : sequence of Segment
        Every node of one scan's split tree (or threshold segments).
    returns : (N, 2) ndarray, optional
        All returns of the scan (static ones included), drawn as context.
    scanners : sequence of Scanner
    min_probability : float
        Segments with a lower ``P(p_i)`` are drawn dashed and unlabelled.
    pad : float
        Added to every semi-axis (metres) so a one-return segment stays visible.
    margin : float
        The view is the segments' bounding box grown by this (metres).
    title : str

    Returns
    -------
    Figure

    Notes
    -----
    The ellipse is the PCA ellipse of the segment's returns, for display only;
    the probabilities are the segments' own ([R] eq. 20), not re-computed.
    """
    fig = new_figure(7.0, 6.0)
    ax = fig.add_subplot()
    if returns is not None:
        r = np.asarray(returns, np.float64).reshape(-1, 2)
        ax.scatter(r[:, 0], r[:, 1], s=2, c="0.55", label="returns", rasterized=True)
    # depth in the split tree: parents get a larger margin so they enclose their children
    depth = np.zeros(len(segments), np.int64)
    for k, seg in enumerate(segments):
        if 0 <= seg.parent < k:
            depth[k] = depth[seg.parent] + 1
    max_depth = int(depth.max()) if len(depth) else 0
    total = 0.0
    for k, seg in enumerate(segments):
        if len(seg.xy) == 0:
            continue
        color = _SCANNER_COLORS[seg.scanner % len(_SCANNER_COLORS)]
        c, a, b, ang = _ellipse_of(np.asarray(seg.xy), pad * (1 + max_depth - depth[k]))
        strong = seg.probability >= min_probability
        ax.add_patch(Ellipse((float(c[0]), float(c[1])), 2 * a, 2 * b, angle=math.degrees(ang),
                             fill=False, edgecolor=color, linestyle="-" if strong else ":",
                             linewidth=0.6 + 2.0 * seg.probability))
        ax.scatter(seg.xy[:, 0], seg.xy[:, 1], s=5, color=color, zorder=3)
        if strong:
            ax.annotate(f"{seg.probability:.2f}", (float(c[0]), float(c[1]) + b),
                        ha="center", va="bottom", fontsize=8, color=color,
                        xytext=(0, 1), textcoords="offset points")
        total += seg.probability
        ax.update_datalim(np.asarray(seg.xy))
    draw_scanners(ax, scanners, fov_length=0.5)
    _equal_axes(ax, f"{title} — Σ P(p_i) = {total:.2f}")
    pts = [np.asarray(seg.xy) for seg in segments if len(seg.xy)]
    if pts:
        _zoom(ax, np.concatenate(pts), margin)
    return fig


def plot_objects(objects: Sequence[ExtendedObject], *, points: np.ndarray | None = None,
                 point_scanner: np.ndarray | None = None, scanners: Sequence[Scanner] = (),
                 truth: np.ndarray | None = None, margin: float = 0.8,
                 title: str = "Fused objects") -> Figure:
    """Fused extended objects as ellipses with their probabilities ([R] Fig. 8).

    Parameters
    ----------
    objects : sequence of ExtendedObject
        Centre, semi-axes, orientation and ``P(a, b)`` ([R] eq. 23).
    points : (N, 2) ndarray, optional
        The dynamic returns of all scanners in the world frame.
    point_scanner : (N,) ndarray of int, optional
        Which scanner saw each point (colours them).
    scanners : sequence of Scanner
    truth : (P, 2) ndarray, optional
        True positions of the people, drawn as crosses.
    margin : float
        The view is the bounding box of the objects and the truth (of the
        points when there are no objects) grown by this.
    title : str

    Returns
    -------
    Figure
    """
    fig = new_figure(7.0, 6.0)
    ax = fig.add_subplot()
    if points is not None:
        p = np.asarray(points, np.float64).reshape(-1, 2)
        who = (np.zeros(len(p), np.int64) if point_scanner is None
               else np.asarray(point_scanner, np.int64))
        colors = np.array(_SCANNER_COLORS)[who % len(_SCANNER_COLORS)]
        ax.scatter(p[:, 0], p[:, 1], s=5, c=list(colors), label="dynamic returns")
        ax.update_datalim(p)
    total = 0.0
    for obj in objects:
        a, b = float(obj.axes[0]), float(obj.axes[1])
        ax.add_patch(Ellipse((float(obj.center[0]), float(obj.center[1])), 2 * a, 2 * b,
                             angle=math.degrees(obj.angle), fill=True, facecolor="#2ca02c",
                             alpha=0.15 + 0.5 * min(max(obj.probability, 0.0), 1.0),
                             edgecolor="k"))
        ax.annotate(f"{obj.probability:.2f}", (float(obj.center[0]), float(obj.center[1])),
                    ha="center", va="center", fontsize=8)
        ax.update_datalim(np.asarray([obj.center - a, obj.center + a]))
        total += obj.probability
    if truth is not None:
        t = np.asarray(truth, np.float64).reshape(-1, 2)
        ax.scatter(t[:, 0], t[:, 1], marker="x", c="k", s=40, label="ground truth")
    draw_scanners(ax, scanners, fov_length=0.8)
    _equal_axes(ax, f"{title} — {len(objects)} objects, Σ P = {total:.2f}")
    # the view: objects and people (stray returns elsewhere do not widen it)
    extent = [np.asarray([o.center - o.axes[0], o.center + o.axes[0]]) for o in objects]
    if points is not None and not objects:
        extent.append(np.asarray(points, np.float64).reshape(-1, 2))
    if truth is not None:
        extent.append(np.asarray(truth, np.float64).reshape(-1, 2))
    if extent and np.concatenate(extent).size:
        _zoom(ax, np.concatenate(extent), margin)
    if points is not None or truth is not None:
        ax.legend(loc="upper right", fontsize=7)
    return fig


def plot_count_error(series: Mapping[str, tuple[np.ndarray, np.ndarray]], *,
                     title: str = "Count error Δn = n̂ − n over scans") -> Figure:
    """Δn over scans for fuzzy and threshold segmentation ([R] Fig. 5).

    Parameters
    ----------
    series : mapping of label → ((S,) times, (S,) Δn)
        Per method (e.g. ``"fuzzy"``, ``"threshold 0.25 m"``) the scan times
        (seconds) and ``Δn = n̂ − n_true`` of each scan; methods may have
        different scans (e.g. per scanner and ``fused``).
    title : str

    Returns
    -------
    Figure
    """
    fig = new_figure(10.0, 4.5)
    ax1, ax2 = fig.subplots(1, 2, width_ratios=[3, 1])
    for k, (label, (time, d)) in enumerate(series.items()):
        t = np.asarray(time, np.float64)
        dn = np.asarray(d, np.float64)
        if dn.shape != t.shape:
            raise InputError(f"count error: {label}: {dn.shape} values for {t.shape} scans")
        if dn.size:
            stats = f"{label}: mean|Δn| {np.mean(np.abs(dn)):.3f}, var {np.var(dn):.3f}"
        else:
            stats = f"{label}: no scans"
        ax1.plot(t, dn, linewidth=0.8 if k else 1.2, alpha=0.85, label=stats,
                 drawstyle="steps-mid")
        ax2.hist(dn, bins=np.arange(-3.5, 3.6, 0.25), histtype="step", label=label,
                 linewidth=1.2)
    ax1.axhline(0.0, color="k", linewidth=0.5)
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("Δn")
    ax1.legend(fontsize=7, loc="upper right")
    ax1.set_title(title)
    ax2.set_xlabel("Δn")
    ax2.set_ylabel("scans")
    ax2.set_title("distribution")
    return fig


def plot_count_comparison(frames: np.ndarray, true: np.ndarray, estimated: np.ndarray, *,
                          correct: np.ndarray | None = None, what: str = "persons",
                          estimated_label: str = "estimated", xlabel: str = "frame",
                          title: str = "True vs. estimated count") -> Figure:
    """True vs. estimated count over frames ([C] Fig. 11 for detection, Fig. 20 for tracking).

    Parameters
    ----------
    frames : (F,) ndarray
        Frame indices (or times) of the samples ([C] samples every 50 frames).
    true : (F,) ndarray
        True number of persons (or trajectories) at each sample.
    estimated : (F,) ndarray
        Number the system reported (detected persons, or confirmed tracks).
    correct : (F,) ndarray, optional
        Number of those that are correct (matched to a true person / tracked
        without failure); the ratio ``correct / true`` is printed in the title.
    what : str
        Noun for the y axis.
    estimated_label : str
    xlabel : str
        Label of the x axis (``frame``, or ``time [s]`` when ``frames`` are times).
    title : str

    Returns
    -------
    Figure
    """
    f = np.asarray(frames, np.float64)
    tr = np.asarray(true, np.float64)
    est = np.asarray(estimated, np.float64)
    if tr.shape != f.shape or est.shape != f.shape:
        raise InputError(f"count comparison: {f.shape} frames, {tr.shape} true, "
                         f"{est.shape} estimated")
    fig = new_figure(9.0, 4.2)
    ax = fig.add_subplot()
    ax.plot(f, tr, "k-o", markersize=3, label=f"true number of {what}")
    ax.plot(f, est, "-s", color="#1f77b4", markersize=3, label=estimated_label)
    if correct is not None:
        cor = np.asarray(correct, np.float64)
        ax.plot(f, cor, "-^", color="#2ca02c", markersize=3, label=f"correct {what}")
        ok = tr > 0
        if ok.any():
            ratio = cor[ok] / tr[ok]
            title = (f"{title} — ratio avg {100 * ratio.mean():.1f} %, "
                     f"min {100 * ratio.min():.1f} %, max {100 * ratio.max():.1f} %")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"number of {what}")
    ax.set_ylim(bottom=0)
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title, fontsize=10)
    return fig


def plot_timings(timings: Mapping[str, float], *, title: str = "Cost per frame") -> Figure:
    """Horizontal bars of per-stage cost (ms per frame).

    Parameters
    ----------
    timings : mapping of stage → milliseconds per frame
    title : str

    Returns
    -------
    Figure
    """
    names = list(timings)
    values = np.array([float(timings[n]) for n in names])
    fig = new_figure(7.0, 1.5 + 0.3 * max(len(names), 1))
    ax = fig.add_subplot()
    ax.barh(names, values, color="#1f77b4")
    for y, v in enumerate(values):
        ax.annotate(f"{v:.2f}", (v, y), xytext=(3, 0), textcoords="offset points",
                    va="center", fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("ms per frame")
    ax.set_title(title)
    return fig
