"""Segmentation and counting of one scanner's dynamic returns ("bodies" mode, SPEC §3).

:mod:`~crowdscan.segmentation.fuzzy` is Reuter's fuzzy segmentation (split tree,
fuzzy people count, segment probabilities); :mod:`~crowdscan.segmentation.threshold`
the threshold baseline it is compared against.  Both return a
:class:`~crowdscan.segmentation.fuzzy.ScanSegmentation`.
"""

from crowdscan.segmentation.fuzzy import (
    FuzzyParams,
    ScanSegmentation,
    connectedness,
    fuzzy_segmentation,
    path_strength,
    pedestrian_probability,
    segment_scan,
    spline_sigmoid,
    split_tree,
)
from crowdscan.segmentation.threshold import (
    ThresholdParams,
    segment_scan_threshold,
    threshold_segmentation,
)

__all__ = [
    "FuzzyParams",
    "ScanSegmentation",
    "ThresholdParams",
    "connectedness",
    "fuzzy_segmentation",
    "path_strength",
    "pedestrian_probability",
    "segment_scan",
    "segment_scan_threshold",
    "spline_sigmoid",
    "split_tree",
    "threshold_segmentation",
]
