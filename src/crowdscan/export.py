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
the recording to the nanosecond — otherwise :class:`~crowdscan.errors.InputError`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore

from crowdscan.colors import id_colors
from crowdscan.errors import InputError
from crowdscan.io.frames import FrameAssembler
from crowdscan.io.results import TrackTable, read_tracks_csv
from crowdscan.io.rosbag import (
    LASERSCAN,
    TF_STATIC,
    TFMESSAGE,
    laserscan_message,
    mcap_writer,
    open_recording,
    ros_time,
    tf_static_message,
)
from crowdscan.types import NS_PER_S, Frame

__all__ = ["ExportSummary", "export_mcap", "load_tracks"]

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


def _colors(track_ids: np.ndarray) -> dict[int, tuple[float, float, float]]:
    """RGB per track id, the same colour as in the figures (computed once per id)."""
    ids = np.unique(track_ids)
    rgba = id_colors(ids)
    return {int(i): (float(c[0]), float(c[1]), float(c[2])) for i, c in zip(ids, rgba,
                                                                           strict=True)}


def export_mcap(results_dir: str | os.PathLike[str], recording: str | os.PathLike[str],
                out: str | os.PathLike[str], *,
                scanners_toml: str | os.PathLike[str] | None = None) -> ExportSummary:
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
    T = store.types
    Header = T["std_msgs/msg/Header"]
    Marker, MarkerArray = T["visualization_msgs/msg/Marker"], T[MARKER_ARRAY]
    # marker types and actions (constants of visualization_msgs/Marker)
    ARROW, CUBE, CYLINDER, TEXT = 0, 1, 3, 9
    DELETEALL = 3
    Pose, Point = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/Point"]
    Quaternion, Vector3 = T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Vector3"]
    ColorRGBA, Duration = T["std_msgs/msg/ColorRGBA"], T["builtin_interfaces/msg/Duration"]

    def stamp(ns: int) -> Any:
        return ros_time(store, ns)

    ident = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    forever = Duration(sec=0, nanosec=0)

    def marker(header: Any, ns: str, mid: int, mtype: int, pose: Any, scale: Any,
               color: Any, *, points: list[Any] | None = None, text: str = "",
               action: int = 0) -> Any:
        return Marker(header=header, ns=ns, id=mid, type=mtype, action=action, pose=pose,
                      scale=scale, color=color, lifetime=forever, frame_locked=False,
                      points=points or [], colors=[], texture_resource="",
                      texture=T["sensor_msgs/msg/CompressedImage"](
                          header=header, format="", data=np.zeros(0, np.uint8)),
                      uv_coordinates=[], text=text, mesh_resource="",
                      mesh_file=T["visualization_msgs/msg/MeshFile"](
                          filename="", data=np.zeros(0, np.uint8)),
                      mesh_use_embedded_materials=False)

    def markers_for(rows: slice, frame_ns: int, fixed: str) -> Any:
        header = Header(stamp=stamp(frame_ns), frame_id=fixed)
        none = ColorRGBA(r=0.0, g=0.0, b=0.0, a=0.0)
        zero_pose = Pose(position=Point(x=0.0, y=0.0, z=0.0), orientation=ident)
        out_m = [marker(header, "", 0, CUBE, zero_pose,
                        Vector3(x=1.0, y=1.0, z=1.0), none, action=DELETEALL)]
        for i in range(rows.start, rows.stop):
            tid = int(tracks.track_id[i])
            x, y = float(tracks.x[i]), float(tracks.y[i])
            vx, vy = float(tracks.vx[i]), float(tracks.vy[i])
            r, g, b = colors[tid]
            alpha = 0.3 + 0.6 * min(max(float(tracks.existence[i]), 0.0), 1.0)
            out_m.append(marker(header, "body", tid, CYLINDER,
                                Pose(position=Point(x=x, y=y, z=0.85), orientation=ident),
                                Vector3(x=0.5, y=0.5, z=1.7),
                                ColorRGBA(r=r, g=g, b=b, a=alpha)))
            out_m.append(marker(header, "velocity", tid, ARROW,
                                Pose(position=Point(x=0.0, y=0.0, z=0.0), orientation=ident),
                                Vector3(x=0.06, y=0.12, z=0.15),
                                ColorRGBA(r=r, g=g, b=b, a=1.0),
                                points=[Point(x=x, y=y, z=1.0),
                                        Point(x=x + vx, y=y + vy, z=1.0)]))
            out_m.append(marker(header, "label", tid, TEXT,
                                Pose(position=Point(x=x, y=y, z=2.0), orientation=ident),
                                Vector3(x=0.0, y=0.0, z=0.4),
                                ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0), text=str(tid)))
        return MarkerArray(markers=out_m)

    colors = _colors(tracks.track_id)
    rec = open_recording(recording, scanners_toml=scanners_toml)
    try:
        # the track rows of each distinct stamp, as slices of the time-sorted table
        order = np.argsort(tracks.stamp_ns, kind="stable")
        tracks = TrackTable(*(getattr(tracks, f)[order] for f in
                              ("stamp_ns", "track_id", "x", "y", "vx", "vy", "existence")))
        t_stamps, t_starts = np.unique(tracks.stamp_ns, return_index=True)
        t_stops = np.r_[t_starts[1:], len(tracks)]
        counts: dict[str, int] = {s.name: 0 for s in rec.scanners}
        counts[TF_STATIC] = 0
        counts[TRACKS_TOPIC] = 0
        first_ns: int | None = None
        last_ns: int | None = None
        period_ns = 0
        frame_stamps: list[int] = []
        with mcap_writer(target) as writer:
            conns = {s.name: writer.add_connection(s.name, LASERSCAN, typestore=store)
                     for s in rec.scanners}
            mconn = writer.add_connection(TRACKS_TOPIC, MARKER_ARRAY, typestore=store)
            tf_written = False
            j = 0  # next unused distinct track stamp
            # every scan the reader yields is written (also one the frame assembly drops as
            # superseded); frames are assembled alongside, exactly as Recording.frames() does
            assembler = FrameAssembler(rec.scanners)

            def write_frame(fr: Frame) -> None:
                nonlocal j, first_ns, last_ns, period_ns
                if last_ns is not None and period_ns == 0:
                    period_ns = fr.stamp_ns - last_ns
                first_ns = fr.stamp_ns if first_ns is None else first_ns
                last_ns = fr.stamp_ns
                frame_stamps.append(fr.stamp_ns)
                # the latest track stamp in (previous frame, this frame]
                k = j
                while k < len(t_stamps) and t_stamps[k] <= fr.stamp_ns:
                    k += 1
                rows = slice(0, 0)
                if k > j:
                    rows = slice(int(t_starts[k - 1]), int(t_stops[k - 1]))
                j = k
                arr = markers_for(rows, fr.stamp_ns, rec.fixed_frame)
                writer.write(mconn, fr.stamp_ns, store.serialize_cdr(arr, MARKER_ARRAY))
                counts[TRACKS_TOPIC] += 1

            for scan in rec.scans():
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
                    write_frame(fr)
            for fr in assembler.flush():
                write_frame(fr)
            # inside the writer's block: a mismatch leaves no file behind
            _check_match(tracks, t_stamps, first_ns, last_ns, period_ns, results_dir, recording)
            check_frame_stamps(t_stamps, np.asarray(frame_stamps, np.int64),
                               Path(results_dir) / "tracks.csv", recording)
    finally:
        rec.close()
    return ExportSummary(target, counts, len(np.unique(tracks.track_id)),
                         counts[TRACKS_TOPIC])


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


def check_frame_stamps(result_ns: np.ndarray, frame_ns: np.ndarray,
                       results_file: str | os.PathLike[str],
                       recording: str | os.PathLike[str], min_share: float = 0.9) -> None:
    """Results made from a recording carry its frame stamps exactly: check that they do.

    Of the distinct result stamps within the span of ``frame_ns`` (the frames
    read so far, in order), at least ``min_share`` must equal a frame stamp to
    the nanosecond; otherwise the results come from another recording (or
    another frame assembly) → :class:`InputError`.
    """
    f = np.asarray(frame_ns, np.int64)
    r = np.unique(np.asarray(result_ns, np.int64))
    if f.size == 0 or r.size == 0:
        return
    inside = r[(r >= f[0]) & (r <= f[-1])]
    if inside.size == 0:
        return
    share = float(np.isin(inside, f).mean())
    if share < min_share:
        raise InputError(f"{results_file}: does not match recording {recording}: only "
                         f"{100 * share:.0f} % of its times are frame times of the recording")

