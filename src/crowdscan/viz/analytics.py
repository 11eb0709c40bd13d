"""The figures of ``crowdscan analyze``: density map, crossings per bin, occupancy, dwell times.

Each function takes an :class:`~crowdscan.analytics.analysis.Analysis` (and
optionally the ground truth's, drawn in black / dashed beside it) and
returns a :class:`matplotlib.figure.Figure` on the Agg canvas, like
:mod:`crowdscan.viz.plots`.  :func:`analytics_figures` makes all four as
report figures, :func:`analytics_section` the report section around them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from crowdscan.analytics.analysis import Analysis
from crowdscan.analytics.zones import ZoneSet
from crowdscan.types import ScannerPose
from crowdscan.viz.plots import new_figure
from crowdscan.viz.report import ReportFigure, ReportSection

ScannerMarks = Sequence[tuple[str, ScannerPose]]
"""Scanners to draw on the floor plan: ``(topic, pose)``."""

_ZONE_COLORS = ("#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")
_LINE_COLORS = ("#d62728", "#ff7f0e", "#bcbd22", "#7f7f7f", "#e377c2", "#17becf")


def draw_floor_plan(ax: Axes, zs: ZoneSet, scanners: ScannerMarks = ()) -> None:
    """The floor's outline, the zones (outlined, named), the lines (arrow a → b, forward tick)."""
    if zs.floor is not None:
        f = np.vstack((zs.floor, zs.floor[:1]))
        ax.plot(f[:, 0], f[:, 1], color="k", linewidth=1.0)
    for k, z in enumerate(zs.zones):
        c = _ZONE_COLORS[k % len(_ZONE_COLORS)]
        p = np.vstack((z.points, z.points[:1]))
        ax.plot(p[:, 0], p[:, 1], color=c, linewidth=1.4)
        cx, cy = z.points.mean(axis=0)
        ax.annotate(z.name, (cx, cy), color=c, fontsize=8, ha="center", va="center",
                    fontweight="bold")
    for k, ln in enumerate(zs.lines):
        c = _LINE_COLORS[k % len(_LINE_COLORS)]
        ax.annotate("", xy=tuple(ln.b), xytext=tuple(ln.a),
                    arrowprops={"arrowstyle": "-|>", "color": c, "linewidth": 1.6})
        mid = 0.5 * (ln.a + ln.b)
        d = (ln.b - ln.a) / ln.length
        left = np.array([-d[1], d[0]]) * min(1.0, 0.25 * ln.length)
        # the forward direction: towards the left-hand side of a → b
        ax.annotate("", xy=tuple(mid + left), xytext=tuple(mid),
                    arrowprops={"arrowstyle": "->", "color": c, "linewidth": 1.0})
        ax.annotate(ln.name, tuple(ln.a), color=c, fontsize=8, xytext=(3, 3),
                    textcoords="offset points")
    for name, pose in scanners:
        ax.plot([pose.x], [pose.y], marker="^", color="#d62728", markersize=8,
                markeredgecolor="k", linestyle="none", zorder=5)
        ax.plot([pose.x, pose.x + 0.8 * math.cos(pose.yaw)],
                [pose.y, pose.y + 0.8 * math.sin(pose.yaw)], color="k", linewidth=0.8)
        ax.annotate(name, (pose.x, pose.y), fontsize=6, xytext=(4, -8),
                    textcoords="offset points")


def plot_density(a: Analysis, scanners: ScannerMarks = (), *,
                 title: str = "Density (person-seconds per m²)") -> Figure:
    """Heat map of the density map over the floor plan with the scanners."""
    dm = a.density
    width = float(dm.x_edges[-1] - dm.x_edges[0])
    height = float(dm.y_edges[-1] - dm.y_edges[0])
    fig = new_figure(7.5, max(2.5, min(7.0, 7.0 * height / max(width, 1e-9) + 1.2)),
                     layout=False)
    fig.subplots_adjust(left=0.09, right=0.97, bottom=0.09, top=0.93)
    ax = fig.add_subplot()
    shown = np.where(dm.value > 0, dm.value, np.nan)
    top = float(np.nanmax(shown)) if np.isfinite(shown).any() else 1.0
    # log scale: a person standing for a minute makes one cell 100× a walked-through one
    norm = LogNorm(vmin=min(top, max(top / 1000.0, float(np.nanmin(shown)))), vmax=top) \
        if np.isfinite(shown).any() else None
    mesh = ax.pcolormesh(dm.x_edges, dm.y_edges, shown, cmap="magma_r", shading="flat",
                         norm=norm)
    fig.colorbar(mesh, ax=ax, label="person-seconds per m²", shrink=0.8)
    draw_floor_plan(ax, a.zoneset, scanners)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{title}, {a.bins.seconds.sum():.0f} s")
    return fig


def plot_crossings(a: Analysis, truth: Analysis | None = None, *,
                   title: str = "Crossings per bin") -> Figure:
    """Bars per line: forward up, backward down, per time bin; the truth as black steps."""
    lines = a.zoneset.lines
    n = max(len(lines), 1)
    fig = new_figure(8.0, 1.2 + 1.8 * n, layout=False)
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.6 / (1.2 + 1.8 * n) + 0.02,
                        top=1 - 0.5 / (1.2 + 1.8 * n), hspace=0.15)
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0])
    mid = 0.5 * (a.bins.start + a.bins.end)
    w = 0.8 * a.bins.seconds
    for k, ax in enumerate(axes):
        if k >= len(lines):
            ax.set_axis_off()
            continue
        ax.bar(mid, a.counts[k, :, 0], width=w, color="#1f77b4", label="forward")
        ax.bar(mid, -a.counts[k, :, 1], width=w, color="#ff7f0e", label="backward")
        if truth is not None:
            for d, sign in ((0, 1), (1, -1)):
                ax.bar(mid, sign * truth.counts[k, :, d], width=w, fill=False, edgecolor="k",
                       linewidth=1.0, label="truth" if d == 0 else None)
        ax.axhline(0, color="k", linewidth=0.5)
        ax.set_ylabel(f"{lines[k].name}\n← back | fwd →", fontsize=8)
        ax.grid(True, axis="y", linewidth=0.3)
    if lines:
        axes[0].legend(fontsize=7, loc="upper right")
    axes[0].set_title(f"{title} ({a.bins.width:g} s)")
    axes[-1].set_xlabel("time [s]")
    return fig


def plot_occupancy(a: Analysis, truth: Analysis | None = None, *,
                   title: str = "Occupancy over time") -> Figure:
    """People in each zone per frame; the truth dashed."""
    fig = new_figure(8.0, 3.8, layout=False)
    fig.subplots_adjust(left=0.08, right=0.97, bottom=0.13, top=0.91)
    ax = fig.add_subplot()
    for k, z in enumerate(a.zoneset.zones):
        c = _ZONE_COLORS[k % len(_ZONE_COLORS)]
        ax.plot(a.timeline.times, a.occupancy.per_frame[k], color=c, linewidth=1.0,
                drawstyle="steps-post", label=z.name)
        if truth is not None:
            ax.plot(truth.timeline.times, truth.occupancy.per_frame[k], color=c,
                    linewidth=0.8, linestyle="--", drawstyle="steps-post")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("people in the zone")
    ax.set_ylim(bottom=0)
    ax.grid(True, linewidth=0.3)
    if a.zoneset.zones:
        ax.legend(fontsize=7, loc="upper right", title="dashed: truth" if truth else None,
                  title_fontsize=7)
    ax.set_title(title)
    return fig


def plot_dwell(a: Analysis, truth: Analysis | None = None, *,
               title: str = "Dwell time per complete visit") -> Figure:
    """Histogram of complete visits' durations per zone; the truth dashed."""
    fig = new_figure(7.0, 3.8, layout=False)
    fig.subplots_adjust(left=0.09, right=0.97, bottom=0.13, top=0.91)
    ax = fig.add_subplot()
    v = a.visits
    durations = [v.duration[v.complete]] + ([truth.visits.duration[truth.visits.complete]]
                                            if truth is not None else [])
    top = max([float(d.max()) for d in durations if d.size] + [1.0])
    edges = np.linspace(0.0, top, 21).tolist()
    for k, z in enumerate(a.zoneset.zones):
        c = _ZONE_COLORS[k % len(_ZONE_COLORS)]
        sel = (v.zone == k) & v.complete
        ax.hist(v.duration[sel], bins=edges, histtype="step", color=c, linewidth=1.3,
                label=f"{z.name} ({int(sel.sum())})")
        if truth is not None:
            tv = truth.visits
            ts = (tv.zone == k) & tv.complete
            ax.hist(tv.duration[ts], bins=edges, histtype="step", color=c, linewidth=0.9,
                    linestyle="--")
    ax.set_xlabel("duration [s]")
    ax.set_ylabel("visits")
    if a.zoneset.zones:
        ax.legend(fontsize=7, loc="upper right", title="dashed: truth" if truth else None,
                  title_fontsize=7)
    ax.set_title(title)
    return fig


def analytics_figures(a: Analysis, truth: Analysis | None = None,
                      scanners: ScannerMarks = (), *, tag: str = "") -> dict[str, Figure]:
    """The four figures by file stem: ``density``, ``crossings``, ``occupancy``, ``dwell``."""
    suffix = f" — {tag}" if tag else ""
    out = {"density": plot_density(a, scanners, title=f"Density{suffix}")}
    if a.zoneset.lines:
        out["crossings"] = plot_crossings(a, truth, title=f"Crossings per bin{suffix}")
    if a.zoneset.zones:
        out["occupancy"] = plot_occupancy(a, truth, title=f"Occupancy over time{suffix}")
        out["dwell"] = plot_dwell(a, truth, title=f"Dwell time per complete visit{suffix}")
    return out


def plot_hourly(line: Sequence[str], hour_start: np.ndarray, forward: np.ndarray,
                backward: np.ndarray, *, title: str = "Crossings per hour") -> Figure:
    """Bars of crossings per hour, one panel per line (forward up, backward down)."""
    names = list(dict.fromkeys(line))
    n = max(len(names), 1)
    fig = new_figure(8.0, 1.2 + 1.6 * n)
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0])
    ln = np.array(line, dtype=object)
    hours = np.asarray(hour_start, np.float64) / 3600.0
    for k, ax in enumerate(axes):
        if k >= len(names):
            ax.set_axis_off()
            continue
        sel = ln == names[k]
        ax.bar(hours[sel] + 0.5, np.asarray(forward)[sel], width=0.8, color="#1f77b4",
               label="forward")
        ax.bar(hours[sel] + 0.5, -np.asarray(backward)[sel], width=0.8, color="#ff7f0e",
               label="backward")
        ax.axhline(0, color="k", linewidth=0.5)
        ax.set_ylabel(f"{names[k]}\n← back | fwd →", fontsize=8)
        ax.grid(True, axis="y", linewidth=0.3)
    if names:
        axes[0].legend(fontsize=7, loc="upper right")
    axes[0].set_title(title)
    axes[-1].set_xlabel("hour of the recordings' clock")
    return fig


_CAPTIONS = {
    "density": "Person-seconds per m² on the analysis grid (log scale; white: nobody), over "
               "the floor plan: the zones (outlined), the lines (arrow a → b; the small "
               "arrow points to the forward side) and the scanners (triangles).",
    "crossings": "People crossing each line per time bin: forward (right → left of a → b) "
                 "up, backward down; the ground truth's counts as black outlines.",
    "occupancy": "People in each zone, frame by frame (ground truth dashed).",
    "dwell": "Duration of each complete visit (entered and left while tracked), per zone "
             "(ground truth dashed).",
}


def analytics_section(a: Analysis, truth: Analysis | None, table: Mapping[str, Any],
                      pngs: Mapping[str, bytes], *, key: str = "analytics", tag: str = "",
                      columns: Sequence[str] = ("value",)) -> ReportSection:
    """The report section: a table of the totals and the figures (PNG bytes by name)."""
    suffix = f" — {tag}" if tag else ""
    truth_note = "; beside the same from the ground truth." if truth is not None else "."
    return ReportSection(
        key, f"Crowd analytics{suffix}",
        f"Counts from the tracks over {a.bins.seconds.sum():.0f} s "
        f"({len(a.zoneset.lines)} lines, {len(a.zoneset.zones)} zones; crowdscan analyze)"
        + truth_note,
        tuple(ReportFigure(f"{key}-{name}", name.capitalize() + suffix, _CAPTIONS[name], png)
              for name, png in pngs.items()),
        dict(table), tuple(columns))
