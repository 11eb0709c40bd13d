"""The demo's report: the papers' figures, the metrics tables, the animation, ``report.html``.

Everything here is drawn from what the runs produced (their results files,
snapshots and series in :class:`~crowdscan.app.demo_runs.RunResult`); no
stage is run again.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from crowdscan.app.analyze import report_table
from crowdscan.app.common import Progress, tell
from crowdscan.app.demo_runs import DemoParams, RunResult, pct
from crowdscan.viz import plots
from crowdscan.viz.analytics import analytics_section
from crowdscan.viz.animate import AnimationParams, ScanAnimation
from crowdscan.viz.data import count_series
from crowdscan.viz.figures import detection_count_figure
from crowdscan.viz.report import ReportFigure, ReportSection, write_report
from crowdscan.viz.snapshot import Snapshot

Add = Callable[[str, str, str, Figure], None]
"""``add(key, title, caption, figure)``: one figure of the report."""


def _snapshot_figures(r: RunResult, s: Snapshot, tag: str, add: Add) -> None:
    """Scene, accumulation, static/dynamic returns and occupancy grid of the snapshot frame."""
    add(f"scene-{r.preset}", f"Scene — {tag}",
        f"[C] Fig. 15: static returns (grey) and moving returns (orange) of the frame at "
        f"t = {s.time - r.truth.time[0]:.1f} s, the scanners (triangles, with their "
        "field-of-view edges), every confirmed trajectory of the run coloured by id, "
        "and the true paths (thick grey).",
        plots.plot_scene(background=s.returns[s.static], foreground=s.foreground,
                         scanners=r.scanners, tracks=r.tracks, truth=r.truth,
                         title=f"Scene — {r.preset}"))
    if s.accumulation is not None:
        img, den, ext = s.accumulation
        add("accumulation", "Accumulated image and Parzen density",
            "[C] Fig. 7–9: foreground points accumulated over the sliding window (left; the "
            "current frame in orange) and their Parzen density (right) in a 1.5 × 1.5 m window "
            "around a stance foot; red stars are newly appeared maxima (the tracker's "
            "measurements), white circles persisting maxima.",
            plots.plot_accumulation(image=img, density=den, extent=ext,
                                    maxima=s.detections_xy, new=s.detections_new,
                                    foreground=s.foreground))
    add(f"static-{r.preset}", f"Static and dynamic returns — {tag}",
        "[R] Fig. 2: the returns of one frame split by the background model into static "
        "(grey) and dynamic (red).",
        plots.plot_static_dynamic(xy=s.returns, static=s.static, scanners=r.scanners))
    if s.occupancy is not None:
        prob, ang, edges, _scan_ranges = s.occupancy
        add("occupancy", f"Polar occupancy grid — {r.scanners[0].name}",
            f"[R] Fig. 1: the adaptive polar occupancy grid of scanner {r.scanners[0].name} "
            "(run alongside the pipeline for this figure) in the scanner's frame: "
            "p(occupied) per beam and range bin (display pooled to 20 cm); the black mark in "
            "the colour bar is the static threshold 0.999.",
            plots.plot_occupancy_grid(probability=prob, angles=ang, range_edges=edges))


def _bodies_figures(r: RunResult, s: Snapshot | None, add: Add) -> None:
    """[R]'s segments, fused objects and count error."""
    if s is not None and s.segments:
        add("segments", "Fuzzy segments",
            "[R] Fig. 6: every node of the split tree of one scan of scanner "
            f"{r.scanners[0].name}, drawn as the PCA ellipse of its returns and labelled "
            "with its probability P(p_i) (eq. 20); nested ellipses are parents.",
            plots.plot_segments(s.segments, returns=s.segment_returns,
                                scanners=r.scanners[:1]))
    if s is not None and r.mode == "bodies":
        add("objects", "Fused objects",
            "[R] Fig. 8: the extended objects fused from both scanners (ellipses labelled "
            "with P(a, b), eq. 23), the dynamic returns coloured by scanner, the true "
            "positions as crosses.",
            plots.plot_objects(s.objects, points=s.foreground,
                               point_scanner=s.foreground_scanner, scanners=r.scanners,
                               truth=s.truth_xy))
    if r.count_delta:
        first = r.scanners[0].name
        series = {k: v for k, v in r.count_delta.items()
                  if k.endswith(f" {first}") or k == "fuzzy fused"}
        add("count-error", "Count error over scans",
            f"[R] Fig. 5: Δn = estimated − true number of people for every scan of {first} "
            "with the fuzzy count n_ped(root) and with threshold segmentation "
            "(d_max = 0.25 m), and for the fused count of each frame; truth = people with "
            f"at least {r.counting.get('min_hits', 5)} returns from that scanner (from all "
            "scanners for fused), as `crowdscan evaluate-count` judges it.",
            plots.plot_count_error(series))


def _count_figures(r: RunResult, tag: str, add: Add) -> None:
    """True vs. detected and tracked people, and the cost per stage."""
    if r.detection_per_frame:
        add("detections-count", "True vs. detected people",
            f"[C] Fig. 11: on ground-truth frames sampled every {r.every}: the true "
            "number of people (situation I: at least one return), the maxima in the frame, "
            "and the people with a maximum within 0.15 m of a foot.",
            detection_count_figure(r.detection_per_frame, r.detection_times,
                                   float(r.truth.time[0])))
    after = r.truth.select(r.truth.time >= r.truth.time[0] + r.learn_time)
    frames, true, est, cor = count_series(r.tracks, after, every=r.every)
    sample_t = after.times[frames] - r.truth.time[0]
    add(f"tracks-count-{r.preset}", f"True vs. tracked people — {tag}",
        f"[C] Fig. 20: on ground-truth frames sampled every {r.every} (from the "
        f"start of evaluation): the true number of people, the confirmed tracks, "
        "and the people matched one-to-one to a track within 0.5 m.",
        plots.plot_count_comparison(sample_t, true, est, correct=cor, what="people",
                                    estimated_label="confirmed tracks", xlabel="time [s]",
                                    title=f"True vs. tracked people — {r.preset}"))
    add(f"timings-{r.preset}", f"Cost per frame — {tag}",
        "Mean wall time per frame of each pipeline stage on this machine.",
        plots.plot_timings(r.timings_ms, title=f"Cost per frame — {r.preset}"))


def figures(runs: list[RunResult]) -> list[ReportFigure]:
    """Every figure of the report, run by run."""
    figs: list[ReportFigure] = []

    def add(key: str, title: str, caption: str, fig: Figure) -> None:
        figs.append(ReportFigure.from_figure(key, title, caption, fig))

    for r in runs:
        tag = f"{r.preset} ({r.mode})"
        if r.snapshot is not None:
            _snapshot_figures(r, r.snapshot, tag, add)
        _bodies_figures(r, r.snapshot, add)
        _count_figures(r, tag, add)
    return figs


COMPARED = (("mota", "MOTA"), ("idf1", "IDF1"), ("hota", "HOTA"), ("id_switches", "ID switches"),
            ("false_positives", "FP"), ("misses", "FN"), ("success_ratio", "[C] success ratio"))
"""The tracking metrics the report sets side by side for the causal and the offline output."""


def comparison_table(runs: list[RunResult]) -> tuple[dict[str, object], list[str]]:
    """Causal vs offline tracking of every run that has both: metric → values, and the headers."""
    both = [r for r in runs if r.causal_metrics is not None]
    headers = [f"{r.preset} {kind}" for r in both for kind in ("causal", "offline")]
    table: dict[str, object] = {}
    for key, label in COMPARED:
        values: list[object] = []
        for r in both:
            for m in (r.causal_metrics or {}, r.metrics):
                v = m.get(key)
                values.append(math.nan if v is None else v)
        table[label] = values
    if both:
        table["offline stage CPU time"] = [
            x for r in both for x in ("", f"{r.offline_s:.2f} s "
                                          f"({100 * r.offline_s / max(r.pipeline_s, 1e-9):.1f} % "
                                          "of the pipeline)")]
    return table, headers


def report_tables(runs: list[RunResult], wall_s: float
                   ) -> tuple[dict[str, object], dict[str, object], dict[str, object]]:
    """Metrics, run details and timings: one column per run."""
    per_run_m: list[dict[str, object]] = []
    per_run_d: list[dict[str, object]] = []
    for r in runs:
        m = r.metrics
        met: dict[str, object] = {}
        det: dict[str, object] = {
            "mode": r.mode,
            "simulated": f"{r.duration:g} s, {len(r.scanners)} scanners",
            "people": f"{r.people} (up to {r.peak} at once)",
            "frames": r.frames,
            "evaluated from": f"t = {r.learn_time:g} s (after the detector's warm-up)",
            "simulation (incl. writing)": f"{r.simulate_s:.1f} s",
            "pipeline wall time": f"{r.pipeline_s:.1f} s",
            "evaluation": f"{r.evaluate_s:.1f} s",
            "real-time factor": f"{r.realtime_factor:.2f}×",
            "folder": str(r.folder),
        }
        for key, label in (("mota", "MOTA"), ("motp", "MOTP [m]"), ("idf1", "IDF1"),
                           ("id_switches", "ID switches"), ("false_positives", "FP"),
                           ("misses", "FN"), ("precision", "precision"), ("recall", "recall"),
                           ("mostly_tracked", "mostly tracked"),
                           ("partially_tracked", "partially tracked"),
                           ("mostly_lost", "mostly lost"), ("trajectories", "trajectories"),
                           ("successful", "successful trajectories"),
                           ("success_ratio", "[C] success ratio")):
            v = m.get(key)
            met[label] = math.nan if v is None else v
        for cls, n in (m.get("failures") or {}).items():
            met[f"failures: {cls}"] = n
        if r.detection:
            for sit in ("I", "II"):
                st = r.detection.get("situation", {}).get(sit, {})
                for stat in ("mean", "min", "max"):
                    v = st.get(f"ratio_{stat}")
                    if v is not None:
                        met[f"[C] detection ratio {sit} ({stat})"] = v
            fa = r.detection.get("first_appearance", {})
            for k, n in (fa.get("detected_within") or {}).items():
                met[f"appearing people detected within {k} frames"] = (
                    f"{n} of {fa.get('persons', 0)}")
        for method in ("fuzzy", "threshold 0.25 m"):
            for name, st in (r.counting.get(method) or {}).items():
                met[f"mean |Δn| {method} {name}"] = st["mean_abs"]
                met[f"var Δn {method} {name}"] = st["var"]
        met["real-time factor"] = r.realtime_factor
        per_run_m.append(met)
        per_run_d.append(det)

    def columns(dicts: list[dict[str, object]]) -> dict[str, object]:
        keys = list(dict.fromkeys(k for d in dicts for k in d))
        return {k: [d.get(k) for d in dicts] for k in keys}

    metrics = columns(per_run_m)
    details = columns(per_run_d)
    details["demo wall time"] = [f"{wall_s:.1f} s"] + [None] * (len(runs) - 1)
    timings = columns([dict(r.timings_ms) for r in runs])
    return metrics, details, timings



def analytics_sections(runs: list[RunResult]) -> list[ReportSection]:
    """Each run's crowd analytics (its figures as ``analyze`` wrote them) against the truth."""
    out = []
    for r in runs:
        a = r.analytics
        if a is None:
            continue
        pngs = {name: path.read_bytes() for name, path in a.figures.items()}
        truth = a.truth.totals() if a.truth is not None else None
        out.append(analytics_section(a.tracked, a.truth, report_table(a.totals, truth), pngs,
                                     key=f"analytics-{r.preset}", tag=f"{r.preset} ({r.mode})",
                                     columns=("tracks", "ground truth")))
    return out


def write_demo_report(out: Path, runs: list[RunResult], params: DemoParams, t0: float,
                      progress: Progress | None = None) -> Path:
    """Figures, ``animation.gif`` and ``report.html`` of the runs in ``out``.

    ``t0``: ``time.perf_counter()`` at the demo's start (the report gives the wall time).
    """
    tell(progress, "figures", 0, 0)
    figs = figures(runs)
    main = runs[0]
    tell(progress, "animation", 0, 0)
    anim = ScanAnimation(np.array(main.anim_times), main.anim_points, main.tracks,
                         scanners=main.scanners,
                         background=(main.snapshot.returns[main.snapshot.static]
                                     if main.snapshot is not None else None),
                         truth=main.truth,
                         params=AnimationParams(max_frames=params.gif_frames, fps=10, size=7.0,
                                                dpi=75))
    gif = anim.write_gif(out / "animation.gif")
    metrics, details, timings = report_tables(runs, time.perf_counter() - t0)
    comparison, comparison_columns = comparison_table(runs)
    config = "\n".join(f"# ---- {r.preset} ({r.mode}) ----\n{r.config_toml}" for r in runs)
    m = main.metrics
    causal = ""
    if main.causal_metrics is not None:
        c = main.causal_metrics
        causal = (f" (causal tracker alone: MOTA {pct(c.get('mota'))}, IDF1 {pct(c.get('idf1'))}, "
                  f"success {pct(c.get('success_ratio'))})")
    summary = (f"{main.preset} preset, {main.duration:g} s simulated: {main.people} people "
               f"(up to {main.peak} at once) seen by {len(main.scanners)} scanners, "
               f"{main.frames} frames; MOTA {pct(m.get('mota'))}, IDF1 {pct(m.get('idf1'))}, "
               f"[C] success ratio {pct(m.get('success_ratio'))}{causal}; the pipeline ran at "
               f"{main.realtime_factor:.1f}× real time.")
    report = out / "report.html"
    write_report(report, title=f"crowdscan demo — {main.preset} ({main.mode})",
                 summary=summary, metrics=metrics, figures=figs, animation=gif,
                 timings=timings, config_toml=config, details=details,
                 columns=[f"{r.preset} ({r.mode})" for r in runs],
                 sections=analytics_sections(runs), comparison=comparison,
                 comparison_columns=comparison_columns)
    return report
