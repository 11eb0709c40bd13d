"""World points: the foreground returns of every scanner of a frame in one world frame.

[C] §3 integrates the moving points of all scanners "temporally and spatially"
into one coordinate system; this is the spatial half (each scan keeps its own
stamp, the frame is the set of latest scans, SPEC.md §1).
"""

from __future__ import annotations

import io
import itertools
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crowdscan.errors import InputError, where
from crowdscan.geometry import pose_arrays
from crowdscan.io.atomic import atomic_write
from crowdscan.types import BoolArray, FloatArray, Frame, IntArray, Points, Scanner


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
    # per scan only what depends on the scan: selecting the beams and the rotation (one
    # matmul per scan: BLAS fuses its multiply-adds, an elementwise rotation would round
    # differently); the products r·(cos a, sin a), the translations and the scanner indices
    # are one call each per frame, the beam directions and Rᵀ, t are cached
    ranges, directions, poses, beams, index, counts = [], [], [], [], [], []
    for scan, mask in zip(frame.scans, masks, strict=True):
        name = scan.scanner.name
        m = np.asarray(mask, dtype=np.bool_)
        r = scan.ranges
        if m.shape != r.shape:
            raise InputError(f"{where(topic=name, index=scan.index)}mask of shape {m.shape}, "
                             f"expected {r.shape}")
        k = scanner_index.get(name)
        if k is None:
            raise InputError(f"{where(topic=name, index=scan.index)}scanner not in the index")
        beam = (m & np.isfinite(r)).nonzero()[0]
        # take() is the cheaper fancy index on these short arrays
        ranges.append(r.take(beam))
        directions.append(scan.scanner.directions.take(beam, 0))
        poses.append(scan.scanner.pose)
        beams.append(beam)
        index.append(k)
        counts.append(beam.shape[0])
    if not beams:
        return Points.empty()
    local = np.concatenate(directions) * np.concatenate(ranges)[:, None]   # (r cos a, r sin a)
    maps = [pose_arrays(pose) for pose in poses]
    return _to_world(local, [rot_t for rot_t, _ in maps], counts,
                     np.array([t for _, t in maps]), np.array(index, dtype=np.int64),
                     np.concatenate(beams))


def _to_world(local: FloatArray, rotations: Sequence[FloatArray], counts: Sequence[int],
              translations: FloatArray, index: IntArray, beam: IntArray) -> Points:
    """Points of scanner-frame ``local`` (N, 2) made of runs of ``counts`` rows, one per scanner.

    Run ``k`` is mapped by ``p @ rotations[k] + translations[k]`` (the Rᵀ, t of
    :func:`~crowdscan.geometry.pose_arrays`) and gets scanner index ``index[k]``;
    ``beam`` (N,) is each row's beam.  The arrays are fresh and of the right
    dtypes (``nonzero`` gives int64 beams), so Points takes them without copies.
    """
    xy = np.empty_like(local)
    start = 0
    for rot_t, n in zip(rotations, counts, strict=True):
        np.matmul(local[start:start + n], rot_t, out=xy[start:start + n])
        start += n
    xy += np.repeat(translations, counts, axis=0)
    if not np.isfinite(xy).all():   # finite ranges can still overflow
        raise InputError("points.xy: contains non-finite coordinates")
    return Points.adopt(xy, np.repeat(index, counts), beam)


class FrameLayout:
    """World points of frames whose scans come from the same scanners, beams concatenated.

    Everything that depends only on the scanners is made once: their beam
    directions concatenated, where each scanner's beams start, and the pose
    arrays; :meth:`points` then costs a fixed dozen numpy calls per frame
    instead of several per scan.

    Parameters
    ----------
    scanners : sequence of Scanner
        The scanners of the scans, in frame order.
    scanner_index : mapping of str to int
        As for :func:`world_points`.

    Raises
    ------
    InputError
        A scanner missing from ``scanner_index``.
    """

    def __init__(self, scanners: Sequence[Scanner], scanner_index: Mapping[str, int]) -> None:
        for s in scanners:
            if s.name not in scanner_index:
                raise InputError(f"{where(topic=s.name)}scanner not in the index")
        self.scanners = tuple(scanners)
        n = [s.n_beams for s in self.scanners]
        self.starts: IntArray = np.cumsum([0, *n[:-1]], dtype=np.int64)
        self.stops: IntArray = self.starts + np.array(n, dtype=np.int64)
        self.directions: FloatArray = (np.concatenate([s.directions for s in self.scanners])
                                       if self.scanners else np.zeros((0, 2)))
        maps = [pose_arrays(s.pose) for s in self.scanners]
        self.rotations = [rot_t for rot_t, _ in maps]
        self.translations: FloatArray = np.array([t for _, t in maps]).reshape(-1, 2)
        self.index: IntArray = np.array([scanner_index[s.name] for s in self.scanners],
                                        dtype=np.int64)

    def points(self, ranges: FloatArray, mask: BoolArray) -> Points:
        """:func:`world_points` of scans given by their concatenated ranges and masks.

        Parameters
        ----------
        ranges, mask : (N,) ndarray
            The ranges and masks of one scan per scanner, concatenated in the
            layout's order (N = the scanners' beams in all).

        Returns
        -------
        Points
            Bit-identical to :func:`world_points` of those scans and masks:
            the same products and one matmul per scanner on the same values.
        """
        beam = (mask & np.isfinite(ranges)).nonzero()[0]
        local = self.directions.take(beam, 0) * ranges.take(beam)[:, None]
        ends = np.searchsorted(beam, self.stops).tolist()
        counts = [end - start for start, end in zip([0, *ends[:-1]], ends, strict=True)]
        return _to_world(local, self.rotations, counts, self.translations, self.index,
                         beam - np.repeat(self.starts, counts))


# -- the foreground points file -------------------------------------------------------------

FOREGROUND_FORMAT = "crowdscan-foreground-1"


@dataclass(frozen=True, eq=False)
class ForegroundFile:
    """The content of a foreground points file (``foreground.npz``, docs/formats.md).

    Parameters
    ----------
    scanners : tuple of str
        Scanner names; ``Points.scanner_index`` indexes this tuple.
    frame_stamp_ns : (F,) ndarray of int64
        Stamp of each frame.
    ready : (F,) ndarray of bool
        True when every scanner of the frame had finished learning.
    frames : tuple of Points
        The foreground points of each frame, world frame.
    scan_stamp_ns : tuple of (N_f,) ndarrays of int64
        Stamp of the scan each point comes from.
    """

    scanners: tuple[str, ...]
    frame_stamp_ns: IntArray
    ready: BoolArray
    frames: tuple[Points, ...]
    scan_stamp_ns: tuple[IntArray, ...]


def _cat(parts: list[NDArray[Any]], dtype: type) -> NDArray[Any]:
    return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype)


def write_foreground(path: str | PathLike[str], scanners: Sequence[str],
                     frame_stamp_ns: Sequence[int], ready: Sequence[bool],
                     frames: Sequence[Points], scan_stamp_ns: Sequence[IntArray]) -> None:
    """Write per-frame foreground points as one compressed ``.npz``, atomically.

    Arrays (F frames, N points in all): ``format`` (str), ``scanners`` (S,)
    str, ``frame_stamp_ns`` (F,) int64, ``ready`` (F,) bool, ``offsets``
    (F + 1,) int64 — frame ``f`` owns points ``offsets[f]:offsets[f + 1]`` —,
    ``xy`` (N, 2) float64 world frame, ``scanner`` (N,) int16, ``beam`` (N,)
    int32, ``stamp_ns`` (N,) int64 (stamp of the point's scan).
    """
    if not len(frames) == len(frame_stamp_ns) == len(ready) == len(scan_stamp_ns):
        raise InputError(f"{path}: frames, stamps, ready flags and scan stamps differ in length")
    counts = np.array([len(p) for p in frames], dtype=np.int64)
    offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        format=np.array(FOREGROUND_FORMAT),
        scanners=np.array(list(scanners), dtype=np.str_),
        frame_stamp_ns=np.asarray(frame_stamp_ns, dtype=np.int64).reshape(-1),
        ready=np.asarray(ready, dtype=np.bool_).reshape(-1),
        offsets=offsets,
        xy=_cat([p.xy for p in frames], np.float64).reshape(-1, 2),
        scanner=_cat([p.scanner_index for p in frames], np.int16),
        beam=_cat([p.beam for p in frames], np.int32),
        stamp_ns=_cat(list(scan_stamp_ns), np.int64),
    )
    atomic_write(path, buf.getvalue())


def read_foreground(path: str | PathLike[str]) -> ForegroundFile:
    """Read a file written by :func:`write_foreground`.

    Raises
    ------
    InputError
        Missing or unreadable file, another format, inconsistent arrays.
    """
    keys = ("format", "scanners", "frame_stamp_ns", "ready", "offsets", "xy", "scanner",
            "beam", "stamp_ns")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in keys}
    except FileNotFoundError as err:
        raise InputError(f"{path}: no such file") from err
    except KeyError as err:
        raise InputError(f"{path}: not a crowdscan foreground file: missing {err}") from err
    except (OSError, ValueError, zipfile.BadZipFile) as err:
        raise InputError(f"{path}: not a crowdscan foreground file: {err}") from err
    if str(arrays["format"]) != FOREGROUND_FORMAT:
        raise InputError(f"{path}: format {str(arrays['format'])!r}, "
                         f"expected {FOREGROUND_FORMAT!r}")
    off = arrays["offsets"].astype(np.int64)
    n = arrays["xy"].shape[0]
    f = arrays["frame_stamp_ns"].shape[0]
    if (off.shape != (f + 1,) or off[0] != 0 or off[-1] != n or np.any(np.diff(off) < 0)
            or arrays["ready"].shape != (f,)
            or any(arrays[k].shape != (n,) for k in ("scanner", "beam", "stamp_ns"))):
        raise InputError(f"{path}: inconsistent foreground arrays (frames {f}, points {n})")
    xy = arrays["xy"].astype(np.float64)
    sc = arrays["scanner"].astype(np.int64)
    beam = arrays["beam"].astype(np.int64)
    st = arrays["stamp_ns"].astype(np.int64)
    frames = tuple(Points(xy[a:b], sc[a:b], beam[a:b]) for a, b in itertools.pairwise(off))
    stamps = tuple(st[a:b] for a, b in itertools.pairwise(off))
    return ForegroundFile(tuple(str(s) for s in arrays["scanners"]),
                          arrays["frame_stamp_ns"].astype(np.int64),
                          arrays["ready"].astype(np.bool_), frames, stamps)
