"""Export a recording and its tracks to one ROS2 ``.mcap`` for Foxglove and RViz 2.

What the file holds (ROS2 CDR, ``ros2 bag play``-able, Foxglove-openable):

``<scanner topics>`` — ``sensor_msgs/msg/LaserScan``
    Every scan of the recording as the reader yields it (ranges float32, REP
    117 values; duplicates the reader drops are not repeated).
``/tf_static`` — ``tf2_msgs/msg/TFMessage``
    One message at the first scan's stamp: ``fixed_frame → frame_id`` per
    scanner (its pose).
``/crowdscan/tracks`` — ``visualization_msgs/msg/MarkerArray``
    **One array per frame of the recording** (frames as
    :meth:`~crowdscan.io.rosbag.Recording.frames` assembles them — the frames
    ``crowdscan track`` saw — stamped with the frame's time; written as each
    frame completes, so its log time may precede the last scan written).
    Each array starts with a ``DELETEALL`` marker — so tracks that ended
    vanish and a frame without tracks is empty — then, for every track of
    the latest ``tracks.csv`` time at or before the frame's time (and after
    the previous frame's), three markers with the
    track id as marker id: a ``CYLINDER`` (namespace ``body``, 0.5 m wide,
    1.7 m tall, coloured by id, opacity = existence), an ``ARROW``
    (``velocity``, from the position to one second ahead) and a
    ``TEXT_VIEW_FACING`` label (``label``, the id).  Markers live in
    ``fixed_frame``.

A results folder must hold ``tracks.csv``; the recording must be the one the
results were made from: every track time must lie within the recording's
frames (± one frame period) and at least 90 % of them must be frame times of
the recording (to 1 µs, :mod:`crowdscan.io.pairing`) — otherwise
:class:`~crowdscan.errors.InputError`.
"""

from __future__ import annotations

import functools
import itertools
import os
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from rosbags.typesys import Stores, get_typestore

from crowdscan.colors import id_colors
from crowdscan.errors import InputError
from crowdscan.io.bagwrite import laserscan_message, mcap_writer, ros_time, tf_static_message
from crowdscan.io.frames import FrameAssembler
from crowdscan.io.pairing import check_frame_times
from crowdscan.io.results import TrackTable, read_tracks_csv
from crowdscan.io.rosbag import LASERSCAN, TF_STATIC, TFMESSAGE, Recording, open_recording
from crowdscan.types import NS_PER_S, Frame

__all__ = ["ExportSummary", "MarkerSpec", "TrackMarkers", "export_mcap", "load_tracks",
           "marker_array_cdr", "track_colors"]

TRACKS_TOPIC = "/crowdscan/tracks"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"


@dataclass(frozen=True)
class ExportSummary:
    """What :func:`export_mcap` wrote: message counts per topic, and the tracks used."""

    path: Path
    messages: dict[str, int]
    tracks: int
    frames: int


def load_tracks(results_dir: str | os.PathLike[str]) -> TrackTable:
    """``tracks.csv`` of a results folder (missing folder or file → one-line InputError)."""
    d = Path(results_dir)
    if not d.is_dir():
        raise InputError(f"{d}: results folder does not exist")
    f = d / "tracks.csv"
    if not f.is_file():
        present = ", ".join(sorted(p.name for p in d.iterdir())) or "nothing"
        raise InputError(f"{d}: results folder has no tracks.csv (it holds: {present})")
    return read_tracks_csv(f)


def track_colors(track_ids: np.ndarray) -> dict[int, tuple[float, float, float]]:
    """RGB per track id, the same colour as in the figures (computed once per id)."""
    ids = np.unique(track_ids)
    rgba = id_colors(ids)
    return {int(i): (float(c[0]), float(c[1]), float(c[2])) for i, c in zip(ids, rgba,
                                                                           strict=True)}


def export_mcap(results_dir: str | os.PathLike[str], recording: str | os.PathLike[str],
                out: str | os.PathLike[str], *,
                scanners_toml: str | os.PathLike[str] | None = None,
                progress: Callable[[int, int], None] | None = None) -> ExportSummary:
    """Write LaserScans, ``/tf_static`` and track markers into one bare ROS2 ``.mcap``.

    Parameters
    ----------
    results_dir : path-like
        Folder with ``tracks.csv`` (from ``crowdscan track``).
    recording : path-like
        The recording the results were made from (any format the reader takes).
    out : path-like
        Destination ``.mcap`` file, replaced atomically.
    scanners_toml : path-like, optional
        Scanner poses, when the recording does not carry them.
    progress : callable, optional
        ``progress(scans written, scans in the recording)``, every 256 scans.

    Returns
    -------
    ExportSummary

    Raises
    ------
    InputError
        Missing results or tracks file, a recording that does not match the
        tracks, an unwritable destination.
    """
    tracks = load_tracks(results_dir)
    target = Path(out)
    if target.is_dir():
        raise InputError(f"{target}: is a folder, expected an .mcap file path")
    store = get_typestore(Stores.ROS2_HUMBLE)
    colors = track_colors(tracks.track_id)
    rec = open_recording(recording, scanners_toml=scanners_toml)
    try:
        # the track rows of each distinct stamp, as slices of the time-sorted table
        order = np.argsort(tracks.stamp_ns, kind="stable")
        tracks = tracks.take(order)
        cursor = _TrackCursor(tracks)
        counts: dict[str, int] = {s.name: 0 for s in rec.scanners}
        counts[TF_STATIC] = 0
        counts[TRACKS_TOPIC] = 0
        with mcap_writer(target) as writer:
            conns = {s.name: writer.add_connection(s.name, LASERSCAN, typestore=store)
                     for s in rec.scanners}
            frames = _MarkerFrames(writer, store, TrackMarkers(store, tracks, colors), cursor,
                                   rec.fixed_frame, counts)
            _write_scans(writer, store, rec, conns, frames, counts, progress)
            # inside the writer's block: a mismatch leaves no file behind
            stamps = frames.stamps
            _check_match(tracks, cursor.stamps, stamps[0] if stamps else None,
                         stamps[-1] if stamps else None, _first_period(stamps), results_dir,
                         recording)
            check_frame_times(cursor.stamps / NS_PER_S, np.asarray(stamps) / NS_PER_S,
                              Path(results_dir) / "tracks.csv", recording, "the recording")
    finally:
        rec.close()
    return ExportSummary(target, counts, len(np.unique(tracks.track_id)),
                         counts[TRACKS_TOPIC])


def _write_scans(writer: Any, store: Any, rec: Recording, conns: dict[str, Any],
                 frames: _MarkerFrames, counts: dict[str, int],
                 progress: Callable[[int, int], None] | None = None) -> None:
    """Every scan the reader yields, ``/tf_static`` before the first, markers per frame.

    Also a scan the frame assembly drops as superseded is written; frames are
    assembled alongside, exactly as :meth:`Recording.frames` does.
    """
    tf_written = False
    assembler = FrameAssembler(rec.scanners)
    total = sum(rec.counts.values())
    for n, scan in enumerate(rec.scans(), start=1):
        if progress is not None and n % 256 == 0:
            progress(n, total)
        if not tf_written:
            t0 = scan.stamp_ns
            tf = [s for s in rec.scanners if s.frame_id != rec.fixed_frame]
            if tf:
                msg = tf_static_message(store, tf, rec.fixed_frame, t0)
                conn = writer.add_connection(TF_STATIC, TFMESSAGE, typestore=store)
                writer.write(conn, t0, store.serialize_cdr(msg, TFMESSAGE))
                counts[TF_STATIC] += 1
            tf_written = True
        sc = scan.scanner
        writer.write(conns[sc.name], scan.stamp_ns,
                     store.serialize_cdr(laserscan_message(store, sc, scan), LASERSCAN))
        counts[sc.name] += 1
        for fr in assembler.push(scan):
            frames.write(fr)
    for fr in assembler.flush():
        frames.write(fr)


def _first_period(stamps: list[int]) -> int:
    """The first non-zero difference of consecutive frame stamps (0: none)."""
    for a, b in itertools.pairwise(stamps):
        if b != a:
            return b - a
    return 0


class _TrackCursor:
    """The rows of a time-sorted track table for each frame, frame after frame."""

    def __init__(self, tracks: TrackTable) -> None:
        self.stamps, starts = np.unique(tracks.stamp_ns, return_index=True)
        self._starts = starts
        self._stops = np.r_[starts[1:], len(tracks)]
        self._next = 0  # next unused distinct track stamp

    def rows(self, frame_ns: int) -> slice:
        """The rows of the latest track stamp in (previous frame, this frame]."""
        k = self._next
        while k < len(self.stamps) and self.stamps[k] <= frame_ns:
            k += 1
        rows = slice(0, 0)
        if k > self._next:
            rows = slice(int(self._starts[k - 1]), int(self._stops[k - 1]))
        self._next = k
        return rows


class _MarkerFrames:
    """Writes one ``MarkerArray`` per frame, and keeps the frames' stamps."""

    def __init__(self, writer: Any, store: Any, markers: TrackMarkers, cursor: _TrackCursor,
                 fixed_frame: str, counts: dict[str, int]) -> None:
        self._writer = writer
        self._store = store
        self._conn = writer.add_connection(TRACKS_TOPIC, MARKER_ARRAY, typestore=store)
        self._markers = markers
        self._cursor = cursor
        self._fixed = fixed_frame
        self._counts = counts
        self.stamps: list[int] = []

    def write(self, fr: Frame) -> None:
        self.stamps.append(fr.stamp_ns)
        arr = self._markers.frame(self._cursor.rows(fr.stamp_ns), fr.stamp_ns, self._fixed)
        self._writer.write(self._conn, fr.stamp_ns,
                           self._store.serialize_cdr(arr, MARKER_ARRAY))
        self._counts[TRACKS_TOPIC] += 1


class MarkerSpec(NamedTuple):
    """One ``visualization_msgs/Marker`` of a frame, as plain values (see :class:`TrackMarkers`)."""

    ns: str
    id: int
    type: int
    action: int
    pose: tuple[float, float, float]      # position; orientation is the identity
    scale: tuple[float, float, float]
    color: tuple[float, float, float, float]
    points: tuple[tuple[float, float, float], ...] = ()
    text: str = ""


class TrackMarkers:
    """The ``visualization_msgs`` markers of a frame's tracks (types of one typestore).

    :meth:`specs` says what is drawn; :meth:`frame` builds the rosbags
    message of it and :func:`marker_array_cdr` its CDR bytes directly (what
    ``crowdscan live --publish`` sends every frame; the same bytes, tested).
    """

    # marker types and actions (constants of visualization_msgs/Marker)
    ARROW, CUBE, CYLINDER, TEXT = 0, 1, 3, 9
    DELETEALL = 3

    def __init__(self, store: Any, tracks: TrackTable,
                 colors: dict[int, tuple[float, float, float]]) -> None:
        self.store = store
        self.T = T = store.types
        self.tracks = tracks
        self.colors = colors
        self.ident = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        self.forever = T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0)

    def specs(self, rows: slice) -> list[MarkerSpec]:
        """``DELETEALL``, then a body, a velocity arrow and a label per track of ``rows``."""
        tracks = self.tracks
        out = [MarkerSpec("", 0, self.CUBE, self.DELETEALL, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0),
                          (0.0, 0.0, 0.0, 0.0))]
        for i in range(rows.start, rows.stop):
            tid = int(tracks.track_id[i])
            x, y = float(tracks.x[i]), float(tracks.y[i])
            vx, vy = float(tracks.vx[i]), float(tracks.vy[i])
            r, g, b = self.colors[tid]
            alpha = 0.3 + 0.6 * min(max(float(tracks.existence[i]), 0.0), 1.0)
            out += [MarkerSpec("body", tid, self.CYLINDER, 0, (x, y, 0.85), (0.5, 0.5, 1.7),
                               (r, g, b, alpha)),
                    MarkerSpec("velocity", tid, self.ARROW, 0, (0.0, 0.0, 0.0),
                               (0.06, 0.12, 0.15), (r, g, b, 1.0),
                               ((x, y, 1.0), (x + vx, y + vy, 1.0))),
                    MarkerSpec("label", tid, self.TEXT, 0, (x, y, 2.0), (0.0, 0.0, 0.4),
                               (1.0, 1.0, 1.0, 1.0), text=str(tid))]
        return out

    def marker(self, header: Any, spec: MarkerSpec) -> Any:
        """The rosbags message of one spec."""
        T = self.T
        Point = T["geometry_msgs/msg/Point"]
        r, g, b, a = spec.color
        return T["visualization_msgs/msg/Marker"](
            header=header, ns=spec.ns, id=spec.id, type=spec.type, action=spec.action,
            pose=T["geometry_msgs/msg/Pose"](position=Point(x=spec.pose[0], y=spec.pose[1],
                                                            z=spec.pose[2]),
                                             orientation=self.ident),
            scale=T["geometry_msgs/msg/Vector3"](x=spec.scale[0], y=spec.scale[1],
                                                 z=spec.scale[2]),
            color=T["std_msgs/msg/ColorRGBA"](r=r, g=g, b=b, a=a), lifetime=self.forever,
            frame_locked=False, points=[Point(x=px, y=py, z=pz) for px, py, pz in spec.points],
            colors=[], texture_resource="",
            texture=T["sensor_msgs/msg/CompressedImage"](
                header=header, format="", data=np.zeros(0, np.uint8)),
            uv_coordinates=[], text=spec.text, mesh_resource="",
            mesh_file=T["visualization_msgs/msg/MeshFile"](
                filename="", data=np.zeros(0, np.uint8)),
            mesh_use_embedded_materials=False)

    def frame(self, rows: slice, frame_ns: int, fixed: str) -> Any:
        """The ``MarkerArray`` of :meth:`specs`, stamped ``frame_ns`` in ``fixed``."""
        T = self.T
        header = T["std_msgs/msg/Header"](stamp=ros_time(self.store, frame_ns), frame_id=fixed)
        return T[MARKER_ARRAY](markers=[self.marker(header, m) for m in self.specs(rows)])


def marker_array_cdr(specs: list[MarkerSpec], frame_ns: int, fixed: str) -> bytes:
    """The CDR bytes (little endian, with the encapsulation header) of :meth:`TrackMarkers.frame`.

    Written directly (ROS 2 Iron+ ``visualization_msgs/msg/Marker``), the
    constant runs of fields as precomputed bytes: the same bytes as rosbags'
    ``serialize_cdr`` of the message (tested), ten times faster.
    """
    buf = bytearray(b"\x00\x01\x00\x00")
    # CDR aligns each field to its size, counted from the end of the 4-byte header
    pad = (b"", b"\x00", b"\x00" * 2, b"\x00" * 3, b"\x00" * 4, b"\x00" * 5, b"\x00" * 6,
           b"\x00" * 7)
    # a header, and every string, padded to 4 bytes: what follows each is 4-aligned
    header = _cdr_padded(_STAMP.pack(frame_ns // NS_PER_S, frame_ns % NS_PER_S)
                         + _cdr_string(fixed))
    empty = _cdr_padded(_cdr_string(""))
    zero = _U32.pack(0)
    # from `colors` (4-aligned, after the points) to `text`, and after it: all constant
    tail1 = zero + empty + header + empty + zero + zero
    tail2 = empty + empty + zero + b"\x00"
    buf += _U32.pack(len(specs))
    for m in specs:
        buf += pad[-(len(buf) - 4) % 4]
        buf += header
        buf += _cdr_text(m.ns)
        buf += _MARKER_INTS.pack(m.id, m.type, m.action)
        buf += pad[-(len(buf) - 4) % 8]
        buf += _POSE_SCALE.pack(*m.pose, 0.0, 0.0, 0.0, 1.0, *m.scale)
        buf += _COLOR_LIFE.pack(*m.color, 0, 0, 0)      # lifetime 0 s; frame_locked false
        buf += pad[-(len(buf) - 4) % 4]
        buf += _U32.pack(len(m.points))
        if m.points:
            buf += pad[-(len(buf) - 4) % 8]
            for p in m.points:
                buf += _POINT.pack(*p)
        buf += tail1
        buf += _cdr_text(m.text)
        buf += tail2
    return bytes(buf)


def _cdr_padded(raw: bytes) -> bytes:
    """``raw`` (starting 4-aligned) padded to a multiple of 4 bytes."""
    return raw + bytes(-len(raw) % 4)


@functools.lru_cache(maxsize=4096)
def _cdr_text(text: str) -> bytes:
    """``_cdr_padded(_cdr_string(text))``, remembered: the same few namespaces and ids."""
    return _cdr_padded(_cdr_string(text))


def _cdr_string(text: str) -> bytes:
    """A CDR string (4-aligned start): uint32 length with the NUL, the bytes, the NUL."""
    raw = text.encode() + b"\x00"
    return _U32.pack(len(raw)) + raw


_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_MARKER_INTS = struct.Struct("<iii")
_POSE_SCALE = struct.Struct("<10d")
_COLOR_LIFE = struct.Struct("<4fiIB")
_POINT = struct.Struct("<3d")


def _check_match(tracks: TrackTable, t_stamps: np.ndarray, first_ns: int | None,
                 last_ns: int | None, period_ns: int, results_dir: str | os.PathLike[str],
                 recording: str | os.PathLike[str]) -> None:
    """Every track time must fall within the recording's frames (± one period)."""
    if len(tracks) == 0:
        return
    if first_ns is None or last_ns is None:
        raise InputError(f"{recording}: recording has no scans, but "
                         f"{Path(results_dir) / 'tracks.csv'} has {len(tracks)} rows")
    tol = max(period_ns, NS_PER_S // 10)
    lo, hi = int(t_stamps[0]), int(t_stamps[-1])
    if lo < first_ns - tol or hi > last_ns + tol:
        raise InputError(
            f"{Path(results_dir) / 'tracks.csv'}: does not match recording {recording}: "
            f"tracks span {lo / NS_PER_S:.3f}–{hi / NS_PER_S:.3f} s, the recording's frames "
            f"{first_ns / NS_PER_S:.3f}–{last_ns / NS_PER_S:.3f} s")
