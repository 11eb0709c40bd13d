"""One colour per track id, the same in every figure, animation and exported marker.

Below both :mod:`crowdscan.viz` and :mod:`crowdscan.export`, so that the MCAP
markers take the figures' colours without importing the plotting layer.
"""

from __future__ import annotations

import numpy as np

from crowdscan.types import FloatArray


def id_colors(ids: np.ndarray, cmap: str = "tab20") -> FloatArray:
    """(K, 4) RGBA colour per id: a stable colour for an id across figures and frames."""
    from matplotlib import colormaps

    colormap = colormaps[cmap]
    n = getattr(colormap, "N", 20)
    # multiply by a prime so that consecutive ids (born together) get distant colours
    out: FloatArray = np.asarray(colormap((np.asarray(ids, np.int64) * 7) % n), np.float64)
    return out
