"""``crowdscan demo``: simulate → track → evaluate → one self-contained HTML report.

1. The main run (:mod:`crowdscan.app.demo_runs`): the preset (default
   ``hall``: [C]'s 30 × 30 m floor, 4 scanners at leg height, people replayed
   from real trajectories) simulated with :func:`crowdscan.app.simulate`,
   tracked with :func:`crowdscan.app.track` (the mode its mounting height
   calls for) and evaluated against the simulator's ground truth, into
   ``<preset>/recording/`` and ``<preset>/results/``.
2. After a legs preset, a short ``lab`` run in bodies mode
   (``extra_duration`` seconds, 0 = none) for [R]'s figures.
3. The report (:mod:`crowdscan.app.demo_report`): the papers' figures, the
   metrics, an animation, the configuration — ``report.html``, self-contained.

The library never prints: progress goes through the ``progress`` callback,
and :class:`DemoResult` carries everything the CLI summarises.  Imports
matplotlib: import this module directly (:mod:`crowdscan.app` does not).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from crowdscan.app.common import Progress
from crowdscan.app.demo_report import write_demo_report
from crowdscan.app.demo_runs import DemoParams, RunResult, pct, run_preset
from crowdscan.io.atomic import ensure_dir, writes_outputs

__all__ = ["DemoParams", "DemoResult", "RunResult", "run_demo"]


@dataclass
class DemoResult:
    """What :func:`run_demo` made."""

    out_dir: Path
    report: Path
    runs: list[RunResult]
    wall_s: float

    @property
    def main(self) -> RunResult:
        """The main run."""
        return self.runs[0]

    def summary_lines(self) -> list[str]:
        """A few lines for the terminal."""
        out = []
        for r in self.runs:
            m = r.metrics
            c = r.causal_metrics
            causal = ("" if c is None else f" (causal: MOTA {pct(c.get('mota'))}, IDF1 "
                      f"{pct(c.get('idf1'))}, success {pct(c.get('success_ratio'))})")
            out.append(
                f"{r.preset} ({r.mode}, {r.duration:g} s): {r.people} people "
                f"(up to {r.peak} at once), {r.frames} frames, MOTA {pct(m.get('mota'))}, "
                f"IDF1 {pct(m.get('idf1'))}, success {pct(m.get('success_ratio'))}{causal}, "
                f"real-time factor {r.realtime_factor:.1f}×")
        out.append(f"report: {self.report}")
        return out


@writes_outputs("out_dir")
def run_demo(out_dir: str | Path, params: DemoParams | None = None,
             progress: Progress | None = None) -> DemoResult:
    """Simulate, track, evaluate and write ``out_dir/report.html``.

    Parameters
    ----------
    out_dir : path-like
        Output folder (created; existing files of a previous demo are replaced).
    params : DemoParams, optional
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    DemoResult

    Raises
    ------
    InputError
        Unwritable output folder, a duration shorter than the learning time.
    ConfigError
        Unknown preset, bad parameters.
    """
    p = params or DemoParams()
    t0 = time.perf_counter()
    out = ensure_dir(out_dir)
    runs = [run_preset(p.preset, p.duration, p.seed, out / p.preset, p, progress,
                       side_occupancy=True)]
    if runs[0].mode == "legs" and p.extra_duration > 0:
        runs.append(run_preset("lab", p.extra_duration, p.seed, out / "lab", p, progress,
                               side_occupancy=False))
    report = write_demo_report(out, runs, p, t0, progress)
    return DemoResult(out, report, runs, time.perf_counter() - t0)
