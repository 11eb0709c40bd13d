"""``crowdscan plot`` as a library function: one figure from a results folder into a PNG.

Imports matplotlib (through :mod:`crowdscan.viz`): import this module
directly, :mod:`crowdscan.app` does not.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path

from crowdscan.io.atomic import writes_outputs
from crowdscan.viz.figures import draw_figure
from crowdscan.viz.plots import save_png


@writes_outputs("out", file=True)
def plot(figure: str, results_dir: str | PathLike[str], out: str | PathLike[str], *,
         recording: str | PathLike[str] | None = None, gt: str | PathLike[str] | None = None,
         time: float | None = None, scanners_toml: str | PathLike[str] | None = None,
         every: int = 50, max_dist: float = 0.5, dpi: int = 120,
         learn: str | PathLike[str] | None = None) -> Path:
    """Draw ``figure`` (:data:`crowdscan.viz.figures.FIGURES`) and write it as a PNG.

    The options are :func:`crowdscan.viz.figures.draw_figure`'s; ``dpi`` is
    the PNG's resolution.  Returns the file written (atomically).

    Raises
    ------
    InputError
        Unknown figure, a needed file missing, a recording that does not
        match, an unwritable output path.
    """
    fig = draw_figure(figure, results_dir, recording=recording, gt=gt, time=time,
                      scanners_toml=scanners_toml, every=every, max_dist=max_dist, learn=learn)
    save_png(fig, out, dpi=dpi)
    return Path(out)
