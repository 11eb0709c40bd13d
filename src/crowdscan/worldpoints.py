"""World points: the foreground returns of every scanner of a frame in one world frame.

[C] §3 integrates the moving points of all scanners "temporally and spatially"
into one coordinate system; this is the spatial half (each scan keeps its own
stamp, the frame is the set of latest scans, SPEC.md §1).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from crowdscan.errors import InputError, where
from crowdscan.geometry import transform_points
from crowdscan.types import BoolArray, Frame, Points


def world_points(
    frame: Frame, masks: Sequence[BoolArray], scanner_index: Mapping[str, int]
) -> Points:
    """Transform the selected returns of every scan in ``frame`` to the world frame.

    Parameters
    ----------
    frame : Frame
    masks : sequence of (n_beams,) ndarray of bool
        One per scan of ``frame`` (same order): True = keep that return
        (typically :meth:`BackgroundModel.foreground`).  Non-finite ranges are
        dropped whatever the mask says.
    scanner_index : mapping of str to int
        Scanner name → index in the recording's scanner list (stored in
        :attr:`Points.scanner_index`).

    Returns
    -------
    Points
        ``xy`` (N, 2) in the world frame via each ``scan.scanner.pose``;
        grouped by scan in frame order, beams ascending within a scan.

    Raises
    ------
    InputError
        Mask count or length mismatch, or a scanner missing from ``scanner_index``.
    """
    if len(masks) != len(frame.scans):
        raise InputError(f"frame {frame.index}: {len(masks)} masks for {len(frame.scans)} scans")
    xys, sidx, beams = [], [], []
    for scan, mask in zip(frame.scans, masks, strict=True):
        name = scan.scanner.name
        m = np.asarray(mask, dtype=np.bool_)
        if m.shape != scan.ranges.shape:
            raise InputError(f"{where(topic=name, index=scan.index)}mask of shape {m.shape}, "
                             f"expected {scan.ranges.shape}")
        if name not in scanner_index:
            raise InputError(f"{where(topic=name, index=scan.index)}scanner not in the index")
        beam = np.flatnonzero(m & np.isfinite(scan.ranges))
        r = scan.ranges[beam]
        a = scan.scanner.angles[beam]
        local = np.stack((r * np.cos(a), r * np.sin(a)), axis=-1)
        xys.append(transform_points(scan.scanner.pose, local))
        sidx.append(np.full(beam.shape[0], scanner_index[name], dtype=np.int64))
        beams.append(beam.astype(np.int64))
    if not xys:
        return Points.empty()
    return Points(np.concatenate(xys), np.concatenate(sidx), np.concatenate(beams))
