"""Figures, animation and report — drawn from results, never re-computing a stage.

- :mod:`crowdscan.viz.plots`: the papers' figures as functions returning a
  matplotlib ``Figure`` (Agg canvas, no display);
- :mod:`crowdscan.viz.animate`: an animated GIF of scans and tracks;
- :mod:`crowdscan.viz.report`: one self-contained HTML report;
- :mod:`crowdscan.viz.figures`: single figures from a results folder
  (``crowdscan plot``);
- :mod:`crowdscan.viz.data`: the small containers they draw from;
- :mod:`crowdscan.viz.snapshot`: one frame's stage outputs taken from a
  running pipeline (the single-frame figures; no matplotlib).

Import the submodules directly (matplotlib is imported only with them).
"""
