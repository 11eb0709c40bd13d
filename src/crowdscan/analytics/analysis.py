"""One analysis: every measure of a zones file over one set of rows, and two analyses compared.

:func:`analyze_samples` runs the measures (crossings, flow, occupancy,
visits, density) over the rows of one source — the tracks of a results
folder, or the ground truth — on one timeline; :func:`compare` gives the
errors of the tracked analysis against the true one on the same bins and
frames.  :func:`tables` turns an analysis into the columns of the files
``crowdscan analyze`` writes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from crowdscan.analytics.crossings import Crossings, crossings
from crowdscan.analytics.density import DensityMap, density_map
from crowdscan.analytics.occupancy import Occupancy, Visits, inside_zones, occupancy, visits
from crowdscan.analytics.samples import Bins, Samples, Timeline
from crowdscan.analytics.zones import ZoneSet
from crowdscan.types import FloatArray, IntArray

Table = dict[str, Any]
"""Columns of one output table: name → (N,) array or list of str."""


@dataclass(frozen=True, eq=False)
class Analysis:
    """Every measure of one source.

    Parameters
    ----------
    zoneset : ZoneSet
    timeline : Timeline
    bins : Bins
    crossings : Crossings
        Every crossing event.
    counts : (L, B, 2) int64
        Crossings per line, bin, direction (0 forward, 1 backward).
    speeds : (L, B, 2) float64
        Mean speed of those crossings (NaN: none).
    occupancy : Occupancy
    visits : Visits
    density : DensityMap
    people : int
        Distinct people (track ids, person ids) in the analysed rows.
    """

    zoneset: ZoneSet
    timeline: Timeline
    bins: Bins
    crossings: Crossings
    counts: IntArray
    speeds: FloatArray
    occupancy: Occupancy
    visits: Visits
    density: DensityMap
    people: int

    @property
    def flow(self) -> FloatArray:
        """(L, B, 2) people per metre of line per second, per direction."""
        lengths = np.array([ln.length for ln in self.zoneset.lines]).reshape(-1, 1, 1)
        secs = np.maximum(self.bins.seconds, 1e-12).reshape(1, -1, 1)
        return np.asarray(self.counts / lengths / secs, np.float64)

    def totals(self) -> dict[str, Any]:
        """Per line and per zone, the whole span's numbers (``summary.json``)."""
        zs = self.zoneset
        span = float(self.bins.seconds.sum())
        lines = {}
        for k, ln in enumerate(zs.lines):
            fwd, bwd = (int(v) for v in self.counts[k].sum(axis=0))
            sel = self.crossings.line == k
            lines[ln.name] = {"forward": fwd, "backward": bwd, "length_m": ln.length,
                              "flow_per_m_s": (fwd + bwd) / ln.length / span if span else 0.0,
                              "mean_speed": _mean(self.crossings.speed[sel])}
        zones = {}
        occ, vis = self.occupancy, self.visits
        for k, z in enumerate(zs.zones):
            sel = vis.zone == k
            done = sel & vis.complete
            zones[z.name] = {"area_m2": z.area, "mean": _mean(occ.per_frame[k]),
                             "max": int(occ.per_frame[k].max()) if occ.per_frame.size else 0,
                             "person_seconds": float(occ.person_seconds[k].sum()),
                             "visits": int(sel.sum()), "complete_visits": int(done.sum()),
                             "mean_dwell_s": _mean(vis.duration[done])}
        return {"start": self.timeline.start, "end": self.timeline.end, "seconds": span,
                "frames": len(self.timeline), "people": self.people, "lines": lines,
                "zones": zones,
                "density_person_seconds": self.density.person_seconds}


def _mean(values: np.ndarray) -> float | None:
    """The mean, or None (JSON null) for no values."""
    return float(np.mean(values)) if np.size(values) else None


def analyze_samples(samples: Samples, timeline: Timeline, zoneset: ZoneSet,
                    extent: tuple[float, float, float, float]) -> Analysis:
    """Every measure of ``samples`` (rows outside the timeline's span are dropped first)."""
    keep = (samples.time >= timeline.start) & (samples.time <= timeline.times[-1])
    s = samples.select(keep)
    p = zoneset.params
    bins = Bins.of(timeline, p.bin)
    cr = crossings(s, zoneset.lines, p.hysteresis)
    inside = inside_zones(s, zoneset.zones)
    return Analysis(zoneset, timeline, bins, cr, cr.binned(len(zoneset.lines), bins),
                    cr.binned_speed(len(zoneset.lines), bins),
                    occupancy(s, inside, timeline, bins), visits(s, inside, p.visit_gap),
                    density_map(s, timeline, extent, p.cell), int(np.unique(s.person).size))


def _relative(est: float, true: float) -> float | None:
    return (est - true) / true if true else None


def compare(tracked: Analysis, truth: Analysis) -> dict[str, Any]:
    """Errors of ``tracked`` against ``truth`` (same zones, bins; frames of ``tracked``).

    Per line and direction: the totals, their difference and relative
    error, and the mean absolute error per bin; per zone: the mean
    absolute occupancy error per frame (truth taken at the tracked frames),
    the mean occupancy, person-seconds and complete visits of both and
    their mean dwell; the density map's L1 difference relative to the true
    person-seconds.
    """
    zs = tracked.zoneset
    lines: dict[str, Any] = {}
    for k, ln in enumerate(zs.lines):
        per: dict[str, Any] = {}
        for d, name in enumerate(("forward", "backward")):
            est, true = tracked.counts[k, :, d], truth.counts[k, :, d]
            per[name] = {"tracked": int(est.sum()), "truth": int(true.sum()),
                         "error": int(est.sum() - true.sum()),
                         "relative_error": _relative(float(est.sum()), float(true.sum())),
                         "bin_mae": float(np.mean(np.abs(est - true)))}
        lines[ln.name] = per
    at = truth.timeline.frame_of(tracked.timeline.times)
    zones: dict[str, Any] = {}
    t_tot, g_tot = tracked.totals()["zones"], truth.totals()["zones"]
    for k, z in enumerate(zs.zones):
        est, true = tracked.occupancy.per_frame[k], truth.occupancy.per_frame[k][at]
        zones[z.name] = {"frame_mae": float(np.mean(np.abs(est - true))),
                         **{f"{key}_{side}": tot[z.name][key]
                            for key in ("mean", "person_seconds", "complete_visits",
                                        "mean_dwell_s")
                            for side, tot in (("tracked", t_tot), ("truth", g_tot))}}
    g_ps = truth.density.person_seconds
    l1 = float(np.abs(tracked.density.value - truth.density.value).sum()
               * tracked.density.cell_area)
    return {"lines": lines, "zones": zones,
            "density": {"person_seconds_tracked": tracked.density.person_seconds,
                        "person_seconds_truth": g_ps,
                        "l1_relative": l1 / g_ps if g_ps else None}}


def tables(a: Analysis) -> dict[str, Table]:
    """The output tables of one analysis, by file stem (formats in ``docs/formats.md``)."""
    zs, bins = a.zoneset, a.bins
    n_l, n_b, n_z = len(zs.lines), len(bins), len(zs.zones)
    line_names = [ln.name for ln in zs.lines]
    zone_names = [z.name for z in zs.zones]
    per_line = {"line": [n for n in line_names for _ in range(n_b)],
                "bin_start": np.tile(bins.start, n_l), "bin_end": np.tile(bins.end, n_l)}
    flow, sp = a.flow, a.speeds
    per_zone = {"zone": [n for n in zone_names for _ in range(n_b)],
                "bin_start": np.tile(bins.start, n_z), "bin_end": np.tile(bins.end, n_z)}
    occ, vis, cr, dm = a.occupancy, a.visits, a.crossings, a.density
    xc = 0.5 * (dm.x_edges[1:] + dm.x_edges[:-1])
    yc = 0.5 * (dm.y_edges[1:] + dm.y_edges[:-1])
    gx, gy = np.meshgrid(xc, yc)
    return {
        "crossings": {**per_line, "forward": a.counts[..., 0].ravel(),
                      "backward": a.counts[..., 1].ravel()},
        "crossing_events": {"line": [line_names[k] for k in cr.line.tolist()],
                            "time": cr.time, "person": cr.person,
                            "direction": ["forward" if f else "backward"
                                          for f in cr.forward.tolist()],
                            "speed": cr.speed},
        "flow": {**per_line, "length": np.repeat([ln.length for ln in zs.lines], n_b),
                 "flow_forward": flow[..., 0].ravel(), "flow_backward": flow[..., 1].ravel(),
                 "flow": flow.sum(axis=2).ravel(), "speed_forward": sp[..., 0].ravel(),
                 "speed_backward": sp[..., 1].ravel()},
        "occupancy": {"zone": [n for n in zone_names for _ in range(len(a.timeline))],
                      "time": np.tile(a.timeline.times, n_z), "people": occ.per_frame.ravel()},
        "occupancy_bins": {**per_zone, "max": occ.bin_max.ravel(), "mean": occ.bin_mean.ravel(),
                           "person_seconds": occ.person_seconds.ravel()},
        "dwell": {"zone": [zone_names[k] for k in vis.zone.tolist()], "person": vis.person,
                  "entry": vis.entry, "exit": vis.exit, "duration": vis.duration,
                  "complete": vis.complete},
        "density": {"x": gx.ravel(), "y": gy.ravel(), "person_s_per_m2": dm.value.ravel()},
    }
