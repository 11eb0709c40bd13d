"""Read recordings of 2-D laser scanners (ROS1 ``.bag``, ROS2 folders, ``.mcap``).

Writing them: :mod:`crowdscan.io.bagwrite`.

Reading goes through :mod:`rosbags` (no ROS installation needed) and accepts a
ROS1 ``.bag``, a ROS2 bag folder (``metadata.yaml`` with sqlite3 or mcap
storage) and a bare ``.mcap`` or ``.db3`` file; a file with another suffix is
recognised by its magic bytes.  Every ``sensor_msgs/LaserScan`` topic (or the
ones asked for) becomes one :class:`~crowdscan.types.Scanner`, built from its
first message; other topics (custom types included) are ignored, their
definitions only registered.

Ranges are normalised per REP 117 (SPEC §1) — the only meanings a
:class:`~crowdscan.types.Scan` knows are *finite = a return in
[range_min, range_max)*, ``+inf`` = *no return* and ``NaN`` = *invalid*:

======================================  ==========
message value ``r``                     becomes
======================================  ==========
``NaN``                                 ``NaN``
``-inf``                                ``NaN``
finite ``r < range_min``, ``r <= 0``    ``NaN``
``r >= range_max`` (``+inf`` too)       ``+inf``
otherwise                               ``r`` (float32 → float64, exact)
======================================  ==========

``range_min``/``range_max`` are the scanner's (its first message's; a
``range_max`` of ``+inf``, as ``pointcloud_to_laserscan`` writes by default,
becomes :data:`RANGE_MAX_CAP` = 1000 m, and a non-finite ``scan_time`` or
``time_increment`` becomes 0, "not given").  The first message must be
physically plausible (:func:`crowdscan.io.laserscan.implausible`: a field of
view of at most 360°, ``range_max`` not NaN, a given ``scan_time`` a rate of
0.1–1,000 Hz), and so must each topic's rate measured from its stamps (the
median period of its first :data:`RATE_SCANS` scans).  Topics whose first messages'
``header.stamp − receive time`` differ by more than :data:`CLOCK_TOLERANCE_S`
(1 s) stamp with unsynchronised clocks: an :class:`~crowdscan.errors.InputError`
(frames would pair the wrong scans).  A
negative ``angle_increment`` keeps the message order (``Scanner.angles``
descends).  The beam count is ``len(ranges)``; a later message with another
count, ``angle_increment == 0``, a non-finite angle field, another
``angle_min``/``angle_increment`` than the first message's (beyond 1e-6 rad) or
another ``header.frame_id`` (leading ``/`` ignored) is an
:class:`~crowdscan.errors.InputError` naming file, topic, scan index and value:
the scanner's geometry and pose come from the first message, so a later change
would silently put its returns in the wrong place.

Stamps are ``header.stamp`` (the bag's receive time when the header stamp is
0).  Scans are streamed in stamp order across topics through a small reorder
buffer of ``reorder_window_s`` seconds of stamps (bounded memory):

* a scan whose stamp is earlier than its topic's previous one but within the
  window is put back in order (counted in ``Recording.reordered``);
* a scan with exactly the stamp of an earlier scan of its topic is a
  duplicate and dropped (counted in ``Recording.duplicates``);
* a scan further back than the window behind its topic's last emitted scan is
  an ``InputError``;
* topics whose clocks lag each other by more than the window are emitted as
  they come (then the cross-topic order is not guaranteed).

``Scan.index`` is the message's position within its topic in the recording,
so that an error and a scan name the same message (dropped duplicates leave a
gap).
"""

from __future__ import annotations

import contextlib
import heapq
import math
import os
import shutil
import struct
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from crowdscan.errors import CrowdscanError, InputError, where
from crowdscan.io.atomic import sweep_stale
from crowdscan.io.frames import FrameParams, assemble_frames
from crowdscan.io.laserscan import MAX_RATE_HZ, MIN_RATE_HZ, RawLaserScan, implausible, rate_ok
from crowdscan.io.placement import Placement
from crowdscan.io.scanners import (
    StaticTransform,
    load_scanners_toml,
    poses_from_tf,
    resolve_poses,
)
from crowdscan.types import NS_PER_S, Frame, Scan, Scanner, ScannerPose

LASERSCAN = "sensor_msgs/msg/LaserScan"
TFMESSAGE = "tf2_msgs/msg/TFMessage"
TF_STATIC = "/tf_static"
TF = "/tf"
#: messages of ``/tf`` read for scanner poses when ``/tf_static`` lacks them
TF_MESSAGES = 2000

_ROS1_MAGIC = b"#ROSBAG V2.0"
MAX_STAMP_NS = 2**31 * NS_PER_S  # builtin_interfaces/Time.sec is int32
#: ``range_max`` of a scanner whose messages say ``+inf`` (metres; no 2-D laser
#: scanner reaches this far)
RANGE_MAX_CAP = 1000.0
#: largest spread (seconds) of ``header.stamp − receive time`` between topics, at
#: their first messages, before the scanners' clocks count as unsynchronised
CLOCK_TOLERANCE_S = 1.0
#: a later message's angle_min / angle_increment may differ from the first's by this
#: much (radians) before it is a changed geometry (float32 drivers repeat them exactly)
_ANGLE_TOL = 1e-6
#: scans per topic whose stamps' median period must be a plausible rate
RATE_SCANS = 10
_MCAP_MAGIC = b"\x89MCAP"
_SQLITE_MAGIC = b"SQLite format 3\x00"

def normalize_ranges(
    ranges: np.ndarray[Any, Any], range_min: float, range_max: float
) -> np.ndarray[Any, np.dtype[np.float64]]:
    """Map message ranges to crowdscan's REP 117 meanings (table in the module docstring).

    Parameters
    ----------
    ranges : (n,) ndarray
        As in the message (any float dtype); not modified.
    range_min, range_max : float
        The scanner's valid interval.

    Returns
    -------
    (n,) ndarray of float64
        Finite in ``[range_min, range_max)``, ``+inf`` (no return) or ``NaN`` (invalid).
    """
    # 0 is "no measurement" for many drivers even when they claim range_min = 0: a
    # return at the scanner's own origin would be a phantom foreground point
    lo = range_min if range_min > 0.0 else float(np.finfo(np.float64).tiny)
    with np.errstate(invalid="ignore"):  # signalling NaNs warn on the cast
        r = np.array(ranges, dtype=np.float64)
        r[r < lo] = np.nan  # -inf, 0 and too close; NaN compares False and stays
        r[r >= range_max] = np.inf  # +inf and drivers' "max range" for no return
    return r


def _translate(file: Path, err: BaseException, topic: str | None = None) -> InputError:
    text = str(err).splitlines()[0] if str(err) else ""
    if not text or isinstance(err, KeyError | IndexError | AssertionError | UnicodeError):
        # these say little without their type
        text = f"{type(err).__name__}: {text}" if text else type(err).__name__
    return InputError(f"{where(file, topic)}cannot read recording (truncated or damaged?): "
                      f"{text}")


def _sniff(path: Path) -> bytes:
    try:
        with path.open("rb") as handle:
            return handle.read(16)
    except OSError as err:
        raise InputError(f"{path}: cannot read: {err.strerror}") from err


def decode_scan(scanner: Scanner, geometry: tuple[float, float],
                frame_bytes: tuple[bytes, ...], raw: bytes | memoryview, cdr: bool,
                index: int, bagtime: int, ctx: str) -> Scan:
    """A later LaserScan message of ``scanner`` as a :class:`Scan`, checked against the first.

    Parameters
    ----------
    scanner : Scanner
        The topic's scanner (pose resolved).
    geometry : (float, float)
        The messages' own ``angle_min``, ``angle_increment`` (a mirrored
        scanner's are the negated ones of ``scanner``).
    frame_bytes : tuple of bytes
        The first message's ``frame_id`` as bytes (also with a leading ``/``).
    raw : bytes
        The serialised message.
    cdr : bool
        ROS 2 CDR (else ROS 1).
    index, bagtime : int
        The message's index in its topic and its receive time (the stamp when
        ``header.stamp`` is 0).
    ctx : str
        The message's place for errors (``where(file, topic, index)``).

    Raises
    ------
    InputError
        A malformed message or another beam count, beam angles or frame.
    """
    try:
        msg = RawLaserScan(raw, cdr)
    except (struct.error, IndexError, UnicodeError) as err:
        raise InputError(f"{ctx}malformed LaserScan message ({len(raw)} bytes): {err}"
                         ) from err
    if msg.n != scanner.n_beams:
        raise InputError(f"{ctx}beam count changed from {scanner.n_beams} to {msg.n}")
    if not (math.isfinite(msg.angle_min) and math.isfinite(msg.angle_max)
            and math.isfinite(msg.angle_increment)):
        raise InputError(f"{ctx}non-finite angle: angle_min={msg.angle_min}, "
                         f"angle_max={msg.angle_max}, angle_increment={msg.angle_increment}")
    if msg.angle_increment == 0.0:
        raise InputError(f"{ctx}angle_increment is 0")
    amin, ainc = geometry
    if abs(msg.angle_increment - ainc) > _ANGLE_TOL or abs(msg.angle_min - amin) > _ANGLE_TOL:
        raise InputError(f"{ctx}beam angles changed from angle_min={amin}, "
                         f"angle_increment={ainc} to "
                         f"angle_min={msg.angle_min}, "
                         f"angle_increment={msg.angle_increment}")
    fid = bytes(raw[msg.id_span[0]:msg.id_span[1]])
    if fid not in frame_bytes:
        frame = msg.frame_id(raw).lstrip("/")
        if frame != scanner.frame_id:
            raise InputError(f"{ctx}header.frame_id changed from {scanner.frame_id!r} "
                             f"to {frame!r} (the pose is the first frame's)")
    r = normalize_ranges(msg.ranges(raw), scanner.range_min, scanner.range_max)
    return Scan(scanner, msg.stamp_ns or bagtime, r, index)


class Recording:
    """An open recording: its scanners, and its scans streamed in stamp order.

    Use :func:`open_recording`; close it (or use it as a context manager).

    Attributes
    ----------
    path : Path
        As given.
    scanners : tuple of Scanner
        One per LaserScan topic (sorted by topic, or in the order asked for),
        geometry from its first message, pose resolved.
    fixed_frame : str
        The world frame the poses are in.
    topics : dict of str to str
        Every topic of the recording → its message type.
    counts : dict of str to int
        Messages per LaserScan topic, from the bag's index.
    start_ns, end_ns : int
        First and last message time of the bag (receive time).
    duplicates, reordered : dict of str to int
        Per scanner topic, filled by the last :meth:`scans` pass.
    storage : str
        ``"ros1"``, ``"ros2-mcap"`` or ``"ros2-sqlite3"``.
    """

    def __init__(self, path: Path, reader: Any, cdr: bool, scanners: tuple[Scanner, ...],
                 fixed_frame: str, connections: dict[str, list[Any]],
                 reorder_window_s: float, tmpdir: str | None,
                 mirrored: frozenset[str] = frozenset()) -> None:
        self.path = path
        self.scanners = scanners
        self.fixed_frame = fixed_frame
        self.reorder_window_s = reorder_window_s
        self._reader = reader
        self._cdr = cdr
        self._connections = connections
        self._tmpdir = tmpdir
        self._index = {s.name: i for i, s in enumerate(scanners)}
        # the first message's frame_id as bytes (with and without the leading "/" that
        # ROS1 drivers write): a cheap per-message comparison
        self._frame_bytes = {s.name: (s.frame_id.encode(), b"/" + s.frame_id.encode())
                             for s in scanners}
        # the messages' own beam geometry (an upside-down scanner's is mirrored in
        # ``scanners``), for the per-message check
        self._geometry = {s.name: ((-s.angle_min, -s.angle_increment) if s.name in mirrored
                                   else (s.angle_min, s.angle_increment)) for s in scanners}
        self.topics: dict[str, str] = {c.topic: c.msgtype for c in reader.connections}
        self.counts = {s.name: sum(c.msgcount for c in connections[s.name]) for s in scanners}
        self.start_ns = int(reader.start_time) if reader.message_count else 0
        self.end_ns = int(reader.end_time) if reader.message_count else 0
        self.duplicates = {s.name: 0 for s in scanners}
        self.reordered = {s.name: 0 for s in scanners}
        self.storage = _storage_kind(reader)
        self.placement: Placement | None = None

    def scanner_index(self, name: str) -> int:
        """Position of the scanner with topic ``name`` in :attr:`scanners`."""
        try:
            return self._index[name]
        except KeyError:
            raise InputError(f"{where(self.path, name)}not a scanner of this recording "
                             f"(scanners: {', '.join(self._index)})") from None

    def _decode(self, scanner: Scanner, index: int, bagtime: int, raw: bytes) -> Scan:
        return decode_scan(scanner, self._geometry[scanner.name],
                           self._frame_bytes[scanner.name], raw, self._cdr, index, bagtime,
                           where(self.path, scanner.name, index))

    def _messages(self) -> Iterator[tuple[Scanner, int, int, bytes]]:
        if self._reader is None:
            raise InputError(f"{self.path}: recording is closed")
        conns = [c for s in self.scanners for c in self._connections[s.name]]
        owner = {id(c): self.scanners[self._index[c.topic]] for c in conns}
        counter = dict.fromkeys(self._index, 0)
        it = self._reader.messages(connections=conns)
        while True:
            try:
                item = next(it)
            except StopIteration:
                return
            except CrowdscanError:
                raise
            except Exception as err:  # rosbags and its decompressors raise many kinds
                raise _translate(self.path, err) from err
            conn, bagtime, raw = item
            scanner = owner[id(conn)]
            index = counter[scanner.name]
            counter[scanner.name] = index + 1
            yield scanner, index, bagtime, raw

    def place(self, fixed_frame: str, placement: Placement) -> None:
        """From now on :meth:`scans` places each scan by ``placement`` (a moving platform)."""
        self.fixed_frame = fixed_frame
        self.placement = placement

    def scans(self) -> Iterator[Scan]:
        r"""Stream every scan of the chosen topics in stamp order (rules in the module doc).

        With a :meth:`place`\ d recording each scan's scanner is at its pose at
        the scan's stamp, and scans without one are skipped
        (:mod:`crowdscan.io.placement`).

        Yields
        ------
        Scan
            Normalised ranges, ``index`` = position within its topic.
        """
        ordered = self._ordered()
        return ordered if self.placement is None else self.placement.place(ordered)

    def _ordered(self) -> Iterator[Scan]:
        window = round(self.reorder_window_s * NS_PER_S)
        self.duplicates = dict.fromkeys(self._index, 0)
        self.reordered = dict.fromkeys(self._index, 0)
        last_in = dict.fromkeys(self._index, -1)
        last_out = dict.fromkeys(self._index, -1)
        heap: list[tuple[int, int, int, Scan]] = []
        newest = -1
        first: dict[str, list[int]] = {n: [] for n in self._index}
        for scanner, index, bagtime, raw in self._messages():
            scan = self._decode(scanner, index, bagtime, raw)
            name, stamp = scanner.name, scan.stamp_ns
            if len(first[name]) < RATE_SCANS:
                first[name].append(stamp)
                if len(first[name]) == RATE_SCANS:
                    self._check_rate(name, index, first[name])
            if stamp <= last_out[name]:
                if stamp == last_out[name]:
                    self.duplicates[name] += 1
                    continue
                raise InputError(
                    f"{where(self.path, name, index)}stamp {stamp / NS_PER_S:.6f} s goes back "
                    f"{(last_in[name] - stamp) / NS_PER_S:.6f} s behind the topic's newest "
                    f"stamp, more than the reorder window of {self.reorder_window_s} s")
            if stamp < last_in[name]:
                self.reordered[name] += 1
            else:
                last_in[name] = stamp
            heapq.heappush(heap, (stamp, self._index[name], index, scan))
            if stamp > newest:
                newest = stamp
            while heap and heap[0][0] <= newest - window:
                out = heapq.heappop(heap)[3]
                if out.stamp_ns == last_out[out.scanner.name]:
                    self.duplicates[out.scanner.name] += 1
                    continue
                last_out[out.scanner.name] = out.stamp_ns
                yield out
        for name, stamps in first.items():
            if 3 <= len(stamps) < RATE_SCANS:   # a short topic: what it has
                self._check_rate(name, len(stamps) - 1, stamps)
        while heap:
            out = heapq.heappop(heap)[3]
            if out.stamp_ns == last_out[out.scanner.name]:
                self.duplicates[out.scanner.name] += 1
                continue
            last_out[out.scanner.name] = out.stamp_ns
            yield out

    def _check_rate(self, name: str, index: int, stamps: list[int]) -> None:
        """The median period of a topic's first stamps must be a plausible scan rate."""
        d = np.diff(np.sort(np.array(stamps, dtype=np.int64))).astype(np.float64)
        d = d[d > 0]
        if not d.size:
            return
        period = float(np.median(d)) / NS_PER_S
        if not rate_ok(1.0 / period):
            raise InputError(f"{where(self.path, name, index)}its first {len(stamps)} stamps "
                             f"are {period:g} s apart: a rate of {1.0 / period:g} Hz, outside "
                             f"{MIN_RATE_HZ:g}–{MAX_RATE_HZ:g} Hz")

    def messages(self, topic: str) -> Iterator[tuple[int, Any]]:
        """Every message of ``topic`` (any type; custom ones registered from the recording's
        definitions) as (receive time ns, deserialised message); no such topic: none."""
        if self._reader is None:
            raise InputError(f"{self.path}: recording is closed")
        conns = [c for c in self._reader.connections if c.topic == topic]
        try:
            for conn, bagtime, raw in self._reader.messages(connections=conns):
                yield int(bagtime), self._reader.deserialize(raw, conn.msgtype)
        except CrowdscanError:
            raise
        except Exception as err:
            raise _translate(self.path, err, topic) from err

    def scan_times(self, name: str) -> tuple[np.ndarray[Any, np.dtype[np.int64]],
                                             np.ndarray[Any, np.dtype[np.int64]]]:
        """Receive times and ``header.stamp`` s (ns; 0: the receive time) of ``name``'s scans."""
        scanner = self.scanners[self.scanner_index(name)]
        bag: list[int] = []
        stamps: list[int] = []
        for s, index, bagtime, raw in self._messages():
            if s is scanner:
                try:
                    stamp = RawLaserScan(raw, self._cdr).stamp_ns
                except (struct.error, IndexError, UnicodeError) as err:
                    raise InputError(f"{where(self.path, name, index)}malformed LaserScan "
                                     f"message ({len(raw)} bytes): {err}") from err
                bag.append(bagtime)
                stamps.append(stamp or bagtime)
        return np.array(bag, np.int64), np.array(stamps, np.int64)

    def frames(self, params: FrameParams | None = None) -> Iterator[Frame]:
        """Assemble :meth:`scans` into frames (:func:`crowdscan.io.frames.assemble_frames`)."""
        return assemble_frames(self.scans(), self.scanners, params)

    def close(self) -> None:
        """Close the underlying bag (idempotent)."""
        if self._reader is not None:
            with contextlib.suppress(Exception):
                self._reader.close()
            self._reader = None
        if self._tmpdir is not None:
            shutil.rmtree(self._tmpdir, ignore_errors=True)
            self._tmpdir = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _storage_kind(reader: Any) -> str:
    if not reader.is2:
        return "ros1"
    storage = getattr(reader.readers[0], "storage", None)
    # a folder's DirectoryReader holds one storage reader per file
    inner = [*getattr(storage, "storages", []), storage]
    return "ros2-sqlite3" if any("Sqlite" in type(x).__name__ for x in inner) else "ros2-mcap"


def _reader_path(p: Path) -> tuple[Path, str | None]:
    """The path to give rosbags (suffix decides its plugin) and a temp dir to remove."""
    if not p.exists():
        raise InputError(f"{p}: no such file or folder")
    if p.is_dir():
        if not (p / "metadata.yaml").is_file():
            raise InputError(f"{p}: not a ROS bag: folder without metadata.yaml")
        return p, None
    if not p.is_file():   # a FIFO would block the sniffing read forever
        raise InputError(f"{p}: not a ROS bag: not a regular file (a FIFO, socket or device)")
    if not os.access(p, os.R_OK):
        raise InputError(f"{p}: cannot read: permission denied")
    head = _sniff(p)
    if head.startswith(_ROS1_MAGIC):
        suffix = ".bag"
    elif head.startswith(_MCAP_MAGIC):
        suffix = ".mcap"
    elif head.startswith(_SQLITE_MAGIC):
        suffix = ".db3"
    else:
        raise InputError(f"{p}: not a ROS bag (neither ROS1 .bag, MCAP nor sqlite3)")
    if p.suffix == suffix:
        return p, None
    # rosbags picks its reader by suffix: give it a correctly named symlink (in a temp
    # folder named like crowdscan's other temps, so a killed run's is swept by the next)
    base = Path(tempfile.gettempdir())
    sweep_stale(base, "crowdscan-bag")
    tmpdir = tempfile.mkdtemp(prefix=f".crowdscan-bag.{os.getpid()}.", suffix=".tmp", dir=base)
    link = Path(tmpdir) / f"recording{suffix}"
    link.symlink_to(p.resolve())
    return link, tmpdir


def _read_tf_static(reader: Any, path: Path, topic: str = TF_STATIC,
                    max_messages: int | None = None) -> list[StaticTransform]:
    """The transforms of ``topic`` (``/tf_static``; or the first ``max_messages`` of ``/tf``)."""
    conns = [c for c in reader.connections if c.topic == topic and c.msgtype == TFMESSAGE]
    out: list[StaticTransform] = []
    if not conns:
        return out
    try:
        for k, (conn, _, raw) in enumerate(reader.messages(connections=conns)):
            if max_messages is not None and k >= max_messages:
                break
            msg = reader.deserialize(raw, conn.msgtype)
            for t in msg.transforms:
                tr, q = t.transform.translation, t.transform.rotation
                out.append(StaticTransform(t.header.frame_id.lstrip("/"),
                                           t.child_frame_id.lstrip("/"),
                                           (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w)))
    except CrowdscanError:
        raise
    except Exception as err:
        raise _translate(path, err, topic) from err
    return out


def _with_tf_fallback(reader: Any, path: Path, scanners: Sequence[Scanner],
                      transforms: list[StaticTransform]) -> list[StaticTransform]:
    """``/tf_static`` plus, when it does not reach every scanner, the start of ``/tf``.

    Old ROS1 set-ups publish fixed mounts on ``/tf`` (``tf``'s
    ``static_transform_publisher``); the first :data:`TF_MESSAGES` messages of ``/tf``
    are read and put *before* ``/tf_static`` (a later transform of a pair wins, so a
    static one is kept).  Moving transforms are taken at their first value.
    """
    if len(scanners) < 2:
        return transforms
    frames = {t.parent for t in transforms} | {t.child for t in transforms}
    if all(s.frame_id in frames for s in scanners):
        return transforms
    extra = _read_tf_static(reader, path, TF, TF_MESSAGES)
    return extra + transforms if extra else transforms


def _first_scanner(reader: Any, cdr: bool, path: Path, topic: str,
                   conns: list[Any]) -> tuple[Scanner, int]:
    """The scanner of ``topic`` from its first message, and that message's clock offset.

    The offset is ``header.stamp − receive time`` in ns (0 when the stamp is 0): a
    driver stamping with its own, unsynchronised clock shows as an offset that the
    other topics do not share.
    """
    try:
        first = next(iter(reader.messages(connections=conns)), None)
    except Exception as err:
        raise _translate(path, err, topic) from err
    if first is None:
        raise InputError(f"{where(path, topic)}has no messages")
    raw = first[2]
    scanner, stamp_ns = scanner_from_first(topic, raw, cdr, where(path, topic, 0))
    return scanner, (stamp_ns - int(first[1]) if stamp_ns else 0)


def scanner_from_first(topic: str, raw: bytes | memoryview, cdr: bool, ctx: str
                       ) -> tuple[Scanner, int]:
    """The scanner of ``topic`` (identity pose) from its first message, and that message's stamp.

    Raises
    ------
    InputError
        A malformed or implausible first message (``ctx`` in front: its place).
    """
    try:
        msg = RawLaserScan(raw, cdr)
    except (struct.error, IndexError, UnicodeError) as err:
        raise InputError(f"{ctx}malformed LaserScan message: {err}") from err
    for name in ("angle_min", "angle_max", "angle_increment"):
        if not math.isfinite(getattr(msg, name)):
            raise InputError(f"{ctx}{name} is {getattr(msg, name)}")
    if msg.angle_increment == 0.0:
        raise InputError(f"{ctx}angle_increment is 0")
    if msg.n == 0:
        raise InputError(f"{ctx}no ranges (len(ranges) is 0)")
    if (why := implausible(msg)) is not None:
        raise InputError(f"{ctx}{why}")
    # pointcloud_to_laserscan's defaults write range_max = +inf (DBL_MAX as float32); a
    # limit nobody measured is no limit: cap it.  Unknown timing is 0 (= not given).
    range_max = msg.range_max if msg.range_max != math.inf else RANGE_MAX_CAP
    scan_time = msg.scan_time if math.isfinite(msg.scan_time) else 0.0
    time_increment = msg.time_increment if math.isfinite(msg.time_increment) else 0.0
    try:
        return Scanner(topic, msg.frame_id(raw).lstrip("/"), msg.angle_min, msg.angle_increment,
                       msg.n, msg.range_min, range_max, scan_time=scan_time,
                       time_increment=time_increment), msg.stamp_ns
    except InputError as err:
        raise InputError(f"{ctx}{err}") from err


def _check_clocks(path: Path, names: Sequence[str], offsets: Sequence[int]) -> None:
    """Topics whose stamps disagree with the recorder's clock by different amounts.

    Frames pair scans by stamp, so two scanners stamping with clocks seconds apart
    would silently be fused at the wrong times; an offset spread above
    :data:`CLOCK_TOLERANCE_S` is an :class:`InputError` naming both topics.
    """
    if len(offsets) < 2:
        return
    lo, hi = int(np.argmin(offsets)), int(np.argmax(offsets))
    spread = (offsets[hi] - offsets[lo]) / NS_PER_S
    if spread > CLOCK_TOLERANCE_S:
        raise InputError(
            f"{where(path, names[hi], 0)}header stamps run {spread:.3f} s ahead of "
            f"{names[lo]}'s relative to the recording's receive times (offsets "
            f"{offsets[hi] / NS_PER_S:+.3f} s and {offsets[lo] / NS_PER_S:+.3f} s): the "
            f"scanners' clocks are not synchronised (tolerance {CLOCK_TOLERANCE_S} s)")


def open_recording(
    path: str | os.PathLike[str],
    topics: Sequence[str] | None = None,
    *,
    scanners_toml: str | os.PathLike[str] | None = None,
    reorder_window_s: float = 0.5,
) -> Recording:
    """Open a recording and resolve its scanners.

    Parameters
    ----------
    path : path-like
        ROS1 ``.bag``, ROS2 bag folder, or bare ``.mcap``/``.db3`` file.
    topics : sequence of str, optional
        LaserScan topics to use (default: all, sorted by name).
    scanners_toml : path-like, optional
        Scanner poses (:mod:`crowdscan.io.scanners`); otherwise ``/tf_static``,
        otherwise identity for a single scanner.
    reorder_window_s : float
        Stamp tolerance of the reorder buffer (module docstring).

    Returns
    -------
    Recording

    Raises
    ------
    InputError
        Missing/unreadable file, not a bag, truncated bag, no LaserScan topic,
        an asked-for topic missing or not a LaserScan, a bad first message,
        several scanners without poses.
    ConfigError
        A bad scanners TOML file.
    """
    if not (reorder_window_s >= 0.0 and math.isfinite(reorder_window_s)):
        raise InputError(f"reorder_window_s = {reorder_window_s}: must be finite and >= 0")
    p = Path(path)
    toml = None
    if scanners_toml is not None:
        fixed, poses = load_scanners_toml(scanners_toml)
        toml = (scanners_toml, fixed, poses)
    rpath, tmpdir = _reader_path(p)
    reader: Any = None
    try:
        try:
            reader = AnyReader([rpath], default_typestore=get_typestore(Stores.LATEST))
            reader.open()
        except Exception as err:
            raise _translate(p, err) from err
        cdr = bool(reader.is2)
        names, scan_conns = _scan_topics(reader, p, topics)
        firsts = [_first_scanner(reader, cdr, p, n, scan_conns[n]) for n in names]
        scanners = tuple(s for s, _ in firsts)
        _check_clocks(p, names, [o for _, o in firsts])
        resolved, fixed_frame = _posed(reader, p, scanners, toml)
        mirrored = frozenset(r.name for r, s in zip(resolved, scanners, strict=True)
                             if r.angle_increment != s.angle_increment)
        return Recording(p, reader, cdr, resolved, fixed_frame,
                         {n: scan_conns[n] for n in names}, reorder_window_s, tmpdir,
                         mirrored)
    except BaseException:
        if reader is not None:
            with contextlib.suppress(Exception):
                reader.close()
        if tmpdir is not None:
            shutil.rmtree(tmpdir, ignore_errors=True)
        raise


def _scan_topics(reader: Any, p: Path, topics: Sequence[str] | None
                 ) -> tuple[list[str], dict[str, list[Any]]]:
    """The LaserScan topics to read (all, sorted, or those asked for) and their connections."""
    scan_conns: dict[str, list[Any]] = {}
    for c in reader.connections:
        if c.msgtype == LASERSCAN:
            scan_conns.setdefault(c.topic, []).append(c)
    if topics is None:
        names = sorted(scan_conns)
        if not names:
            found = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
            raise InputError(f"{p}: no sensor_msgs/LaserScan topic (topics: {found})")
        return names, scan_conns
    names = list(dict.fromkeys(topics))
    for name in names:
        if name not in scan_conns:
            types = {c.topic: c.msgtype for c in reader.connections}
            what = (f"is {types[name]}, not sensor_msgs/LaserScan" if name in types
                    else "not in the recording")
            raise InputError(f"{where(p, name)}{what} (LaserScan topics: "
                             f"{', '.join(sorted(scan_conns)) or 'none'})")
    return names, scan_conns


def _posed(reader: Any, p: Path, scanners: tuple[Scanner, ...],
           toml: tuple[str | os.PathLike[str], str | None, Mapping[str, ScannerPose]] | None
           ) -> tuple[tuple[Scanner, ...], str]:
    """The scanners with their poses (scanners TOML, else ``/tf_static`` and ``/tf``)."""
    static = _read_tf_static(reader, p)
    transforms = static if toml is not None else _with_tf_fallback(reader, p, scanners, static)
    resolved, fixed_frame = resolve_poses(scanners, file=p, toml=toml, transforms=transforms)
    if transforms is not static:
        # say where each pose came from: poses that /tf_static alone does not give
        from_static = poses_from_tf(static, fixed_frame, [s.frame_id for s in resolved])
        resolved = tuple(s.with_pose(s.pose, "tf") if s.pose_source == "tf_static"
                         and s.frame_id not in from_static else s for s in resolved)
    return resolved, fixed_frame
