"""Cost of the demo's parts: the whole demo, each figure, the GIF per frame, the report, export.

Prints JSON (``make bench`` collects it).  The demo is run on a shorter
simulation than ``make demo``'s (hall 20 s + lab 15 s) to keep the benchmark
quick; its wall time is reported with the phase split.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Any


def run() -> dict[str, object]:
    from crowdscan.app.demo import DemoParams, run_demo
    from crowdscan.export import export_mcap
    from crowdscan.viz import plots
    from crowdscan.viz.animate import AnimationParams, ScanAnimation
    from crowdscan.viz.report import render_report

    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="bench-viz-") as tmp:
        d = Path(tmp)
        t0 = time.perf_counter()
        result = run_demo(d / "demo", DemoParams(duration=20.0, extra_duration=15.0))
        wall = time.perf_counter() - t0
        main = result.main
        out["demo_hall20_lab15"] = {
            "wall_s": round(wall, 2),
            "simulate_s": round(sum(r.simulate_s for r in result.runs), 2),
            "pipeline_s": round(sum(r.pipeline_s for r in result.runs), 2),
            "evaluate_s": round(sum(r.evaluate_s for r in result.runs), 2),
            "hall_frames": main.frames,
            "hall_realtime_factor": round(main.realtime_factor, 2),
            "hall_ms_per_frame": {k: round(v, 3) for k, v in main.timings_ms.items()},
            "report_bytes": result.report.stat().st_size,
        }

        # each figure, drawn and rendered to PNG at the report's dpi
        snap = main.snapshot
        assert snap is not None
        cases = {
            "scene": lambda: plots.plot_scene(background=snap.returns[snap.static],
                                              foreground=snap.foreground,
                                              scanners=main.scanners, tracks=main.tracks,
                                              truth=main.truth),
            "static_dynamic": lambda: plots.plot_static_dynamic(xy=snap.returns,
                                                                static=snap.static,
                                                                scanners=main.scanners),
            "timings": lambda: plots.plot_timings(main.timings_ms),
        }
        if snap.accumulation is not None:
            img, den, ext = snap.accumulation
            cases["accumulation"] = lambda: plots.plot_accumulation(
                image=img, density=den, extent=ext, maxima=snap.detections_xy,
                new=snap.detections_new)
        if snap.occupancy is not None:
            prob, ang, edges, _ = snap.occupancy
            cases["occupancy"] = lambda: plots.plot_occupancy_grid(
                probability=prob, angles=ang, range_edges=edges)
        fig_ms: dict[str, float] = {}
        for name, make in cases.items():
            t = time.perf_counter()
            plots.figure_png(make(), 90)
            fig_ms[name] = round(1000 * (time.perf_counter() - t), 1)
        out["figure_ms"] = fig_ms

        # GIF: ms per frame with ~50 tracks and their tails
        anim = ScanAnimation(main.tracks.times[::10], [main.tracks.at(t).xy for t in
                                                       main.tracks.times[::10]], main.tracks,
                             scanners=main.scanners, truth=main.truth,
                             params=AnimationParams(max_frames=60, size=7.0, dpi=75))
        t = time.perf_counter()
        gif = anim.gif()
        out["gif"] = {"frames": len(anim),
                      "ms_per_frame": round(1000 * (time.perf_counter() - t) / len(anim), 1),
                      "bytes_per_frame": len(gif) // len(anim)}

        t = time.perf_counter()
        render_report(title="t", summary="s", metrics={"MOTA": 0.5}, animation=gif)
        out["report_render_ms"] = round(1000 * (time.perf_counter() - t), 1)

        # export of the hall run: messages per second written
        rec = main.folder / "recording" / "recording.mcap"
        t = time.perf_counter()
        summary = export_mcap(main.folder / "results", rec, d / "viz.mcap")
        dt = time.perf_counter() - t
        n = sum(summary.messages.values())
        out["export"] = {"messages": n, "s": round(dt, 2), "messages_per_s": round(n / dt),
                         "marker_arrays": summary.messages["/crowdscan/tracks"]}
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
