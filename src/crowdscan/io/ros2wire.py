"""ROS 2 over zenoh without ROS: rmw_zenoh's wire format (keys, attachments, liveliness tokens).

What ``rmw_zenoh_cpp`` (ROS 2 Jazzy, Kilted, Rolling) puts on the wire, as
its ``docs/design.md`` describes it — the version followed here is the one at
commit ``2feea92b2e423b74ae2a4c0171c56ac851db45af`` of ros2/rmw_zenoh
(sections "Topic and Service name mapping to Zenoh key expressions", "Graph
Cache", "Publishers"):

* **data key** ``<domain_id>/<fully qualified name without the leading
  />/<DDS type name>/<type hash>``, e.g. ``0/chatter/std_msgs::msg::dds_::String_/RIHS01_df66…``
  (:func:`topic_key`); the DDS type name of ``pkg/msg/Type`` is
  ``pkg::msg::dds_::Type_`` and the hash is REP 2016's RIHS01 of the type
  description (rosbags' ``Typestore.hash_rihs01``, :func:`type_hash`);
* **payload**: the CDR serialisation with its 4-byte encapsulation header
  (``00 01 00 00`` little endian), as rosbags' ``serialize_cdr`` writes it;
* **attachment** of every sample, 33 bytes: sequence number (int64 LE),
  source timestamp (ns since the UNIX epoch, int64 LE), the GID's length
  (one byte, 16) and the publisher's 16-byte GID (:func:`attachment`);
* **liveliness tokens** ``@ros2_lv/<domain>/<session id>/<node id>/<entity
  id>/<kind>/<enclave>/<namespace>/<node name>`` for a node (kind ``NN``; 9
  parts) and, for a publisher (``MP``) or subscription (``MS``), followed by
  ``/<mangled topic>/<DDS type name>/<type hash>/<qos>`` (13 parts); a
  mangled name has every ``/`` replaced by ``%``, an empty enclave or
  namespace is ``%`` (:func:`liveliness_key`, :func:`parse_liveliness`).

The message definitions are rosbags' ROS 2 Jazzy typestore's (the hashes of
LaserScan, MarkerArray, PoseArray, String and Int32 are the same in its
Humble, Jazzy and latest stores).  This module needs no zenoh: it makes and
reads bytes and strings; :mod:`crowdscan.app.live_ros` moves them.
"""

from __future__ import annotations

import functools
import hashlib
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore

from crowdscan.errors import InputError

LASERSCAN = "sensor_msgs/msg/LaserScan"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
POSE_ARRAY = "geometry_msgs/msg/PoseArray"
STRING = "std_msgs/msg/String"
INT32 = "std_msgs/msg/Int32"

#: the liveliness tokens' admin prefix (a zenoh hermetic chunk)
ADMIN = "@ros2_lv"
#: rmw_zenoh's compact QoS of a default profile with KEEP_LAST 10 (reliable, volatile)
DEFAULT_QOS = "::,10:,:,:,,"
_ATTACHMENT = struct.Struct("<qqB16s")
_STAMP = struct.Struct("<iI")
_U32 = struct.Struct("<I")
#: bytes of an rmw_zenoh attachment
ATTACHMENT_SIZE = _ATTACHMENT.size
#: an empty enclave or namespace in a liveliness token
EMPTY = "%"


@functools.cache
def typestore() -> Any:
    """rosbags' ROS 2 Jazzy typestore (serialises the messages, hashes their types)."""
    return get_typestore(Stores.ROS2_JAZZY)


def dds_type(ros_type: str) -> str:
    """``pkg/msg/Type`` → its DDS name ``pkg::msg::dds_::Type_`` (as in the data key)."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def type_hash(ros_type: str) -> str:
    """The type's REP 2016 hash, ``RIHS01_<64 hex digits>``."""
    return str(typestore().hash_rihs01(ros_type))


def mangle(name: str) -> str:
    """A name in a liveliness token: every ``/`` → ``%`` (``""`` → ``%``)."""
    return name.replace("/", "%") or EMPTY


def topic_key(domain: int, topic: str, ros_type: str) -> str:
    """The data key of ``topic`` (e.g. ``/scan``) carrying ``ros_type``."""
    return f"{domain}/{topic.strip('/')}/{dds_type(ros_type)}/{type_hash(ros_type)}"


def topic_pattern(domain: int, topic: str) -> str:
    """A key expression matching ``topic`` with any type and hash (to see a wrong hash)."""
    return f"{domain}/{topic.strip('/')}/*/*"


@dataclass(frozen=True)
class Entity:
    """A node, publisher (``MP``) or subscription (``MS``) of one zenoh session."""

    domain: int
    session: str
    node_id: int
    entity_id: int
    kind: str
    node: str
    namespace: str = ""
    enclave: str = ""
    topic: str | None = None
    ros_type: str | None = None
    qos: str = DEFAULT_QOS

    def gid(self) -> bytes:
        """A 16-byte GID, unique per session and entity (a hash of both)."""
        return hashlib.sha256(f"{self.session}/{self.entity_id}".encode()).digest()[:16]


def liveliness_key(e: Entity) -> str:
    """The liveliness token that announces ``e`` (9 parts for a node, 13 for a topic)."""
    parts = [ADMIN, str(e.domain), e.session, str(e.node_id), str(e.entity_id), e.kind,
             mangle(e.enclave), mangle(e.namespace), e.node]
    if e.topic is not None and e.ros_type is not None:
        parts += [mangle(e.topic), dds_type(e.ros_type), type_hash(e.ros_type), e.qos]
    return "/".join(parts)


def parse_liveliness(key: str) -> dict[str, str]:
    """A liveliness token's parts by name (:data:`Entity` fields; ``topic`` unmangled).

    Raises
    ------
    InputError
        Not ``@ros2_lv/…`` of 9 (node) or 13 (publisher, subscription…) parts.
    """
    parts = key.split("/")
    if parts[0] != ADMIN or len(parts) not in (9, 13):
        raise InputError(f"liveliness token {key!r}: not {ADMIN}/… of 9 or 13 parts "
                         f"({len(parts)})")
    names = ["admin", "domain", "session", "node_id", "entity_id", "kind", "enclave",
             "namespace", "node", "topic", "type", "hash", "qos"]
    out = dict(zip(names, parts, strict=False))
    if "topic" in out:
        out["topic"] = out["topic"].replace("%", "/")
    return out


def attachment(seq: int, stamp_ns: int, gid: bytes) -> bytes:
    """rmw_zenoh's 33-byte attachment: sequence number, source time (ns), GID length, GID."""
    return _ATTACHMENT.pack(seq, stamp_ns, len(gid), gid)


def parse_attachment(raw: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source time in ns, GID) of an attachment.

    Raises
    ------
    InputError
        Not 33 bytes, or a GID length other than 16.
    """
    if len(raw) != ATTACHMENT_SIZE:
        raise InputError(f"attachment of {len(raw)} bytes, not rmw_zenoh's {ATTACHMENT_SIZE}")
    seq, stamp, n, gid = _ATTACHMENT.unpack(raw)
    if n != 16:
        raise InputError(f"attachment: GID length {n}, not 16")
    return seq, stamp, gid


def pose_array_cdr(stamp_ns: int, frame_id: str, poses: np.ndarray) -> bytes:
    """The CDR bytes (with the encapsulation header) of a ``geometry_msgs/msg/PoseArray``.

    Parameters
    ----------
    stamp_ns : int
        The header's stamp.
    frame_id : str
    poses : (n, 7) ndarray
        Per pose ``x, y, z, qx, qy, qz, qw``.

    Notes
    -----
    Written directly — the header, the count, then the poses as float64 at
    8-byte alignment (counted from the end of the 4-byte encapsulation
    header) — instead of building rosbags message objects per pose: the
    same bytes as :func:`serialize` of the message (tested).
    """
    name = frame_id.encode() + b"\x00"
    buf = bytearray(b"\x00\x01\x00\x00")
    buf += _STAMP.pack(stamp_ns // 10**9, stamp_ns % 10**9)
    buf += _U32.pack(len(name)) + name
    buf += bytes(-(len(buf) - 4) % 4)
    buf += _U32.pack(poses.shape[0])
    if poses.shape[0]:
        buf += bytes(-(len(buf) - 4) % 8)
        buf += np.ascontiguousarray(poses, dtype="<f8").tobytes()
    return bytes(buf)


def serialize(msg: Any, ros_type: str) -> bytes:
    """CDR bytes (with the encapsulation header) of a rosbags message."""
    return bytes(typestore().serialize_cdr(msg, ros_type))


def deserialize(raw: bytes, ros_type: str) -> Any:
    """A rosbags message from CDR bytes."""
    return typestore().deserialize_cdr(raw, ros_type)
