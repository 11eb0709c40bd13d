"""Crowd analytics: from tracks to answers — line crossings, zone occupancy, dwell, density.

=======================  =================================================
:mod:`.zones`            ``zones.toml``: zones, lines, floor, ``AnalyticsParams``
:mod:`.samples`          the rows (``Samples``), the frames (``Timeline``), time ``Bins``
:mod:`.crossings`        crossings of directed lines, with hysteresis
:mod:`.occupancy`        people per zone per frame and bin; visits and dwell
:mod:`.density`          person-seconds per m² on a grid
:mod:`.analysis`         all of them over one source; tracks against ground truth
:mod:`.presets`          the default zones of the simulator's presets (the demo's)
=======================  =================================================

``crowdscan analyze`` (:func:`crowdscan.app.analyze.analyze`) runs them over a
results folder.
"""

from crowdscan.analytics.analysis import Analysis, analyze_samples, compare
from crowdscan.analytics.samples import Bins, Samples, Timeline
from crowdscan.analytics.zones import (
    AnalyticsParams,
    Line,
    Zone,
    ZoneSet,
    load_zones,
    zones_from_dict,
)

__all__ = [
    "Analysis",
    "AnalyticsParams",
    "Bins",
    "Line",
    "Samples",
    "Timeline",
    "Zone",
    "ZoneSet",
    "analyze_samples",
    "compare",
    "load_zones",
    "zones_from_dict",
]
