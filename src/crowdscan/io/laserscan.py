"""The serialised ``sensor_msgs/LaserScan`` message, decoded without building a message.

The reader's fast path: the layout is fixed (header, 7 float32, float32[]
ranges, float32[] intensities), for ROS1 and for ROS2 CDR of either
endianness.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np

from crowdscan.types import NS_PER_S

# the 7 float32 after the header: angle_min, angle_max, angle_increment,
# time_increment, scan_time, range_min, range_max; then the ranges' uint32 count
_FIELDS_LE = struct.Struct("<7fI")
_FIELDS_BE = struct.Struct(">7fI")
_U32_LE = struct.Struct("<I")
_U32_BE = struct.Struct(">I")
_STAMP_ROS1 = struct.Struct("<II")
_STAMP_LE = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")


class RawLaserScan:
    """A LaserScan decoded from its serialised bytes without building a message object.

    The layout is fixed (header, 7 float32, float32[] ranges, float32[]
    intensities), so the ranges are a zero-copy ``np.frombuffer`` view once
    the frame_id string's length is known: the reader's fast path, tested
    against the rosbags deserialiser.

    Parameters
    ----------
    raw : bytes or memoryview
        The serialised message.
    cdr : bool
        ROS2 CDR (either endianness); False for ROS1.

    Raises
    ------
    struct.error
        A message shorter than its fields say.
    """

    __slots__ = (
        "angle_increment",
        "angle_max",
        "angle_min",
        "dtype",
        "id_span",
        "n",
        "offset",
        "range_max",
        "range_min",
        "scan_time",
        "stamp_ns",
        "time_increment",
    )

    def __init__(self, raw: bytes | memoryview, cdr: bool) -> None:
        if cdr:
            # 4-byte CDR encapsulation header; byte 1 is the endianness flag; alignment
            # is relative to the end of that header
            little = raw[1] == 1
            stamp, u32, fields = ((_STAMP_LE, _U32_LE, _FIELDS_LE) if little
                                  else (_STAMP_BE, _U32_BE, _FIELDS_BE))
            sec, nsec = stamp.unpack_from(raw, 4)
            (slen,) = u32.unpack_from(raw, 12)
            self.id_span = (16, 16 + max(slen - 1, 0))  # CDR strings end in a NUL
            pos = 16 + slen
            pos += (-(pos - 4)) % 4
            self.dtype = "<f4" if little else ">f4"
        else:
            sec, nsec = _STAMP_ROS1.unpack_from(raw, 4)
            (slen,) = _U32_LE.unpack_from(raw, 12)
            self.id_span = (16, 16 + slen)
            pos = 16 + slen
            fields = _FIELDS_LE
            self.dtype = "<f4"
        (self.angle_min, self.angle_max, self.angle_increment, self.time_increment,
         self.scan_time, self.range_min, self.range_max, self.n) = fields.unpack_from(raw, pos)
        self.offset = pos + fields.size
        if self.offset + 4 * self.n > len(raw):
            raise struct.error(f"ranges[{self.n}] run past the message's {len(raw)} bytes")
        self.stamp_ns = sec * NS_PER_S + nsec

    def frame_id(self, raw: bytes | memoryview) -> str:
        """``header.frame_id`` (decoded only when asked: most scans don't need it)."""
        return bytes(raw[self.id_span[0]:self.id_span[1]]).decode("utf-8", "replace")

    def ranges(self, raw: bytes | memoryview) -> np.ndarray[Any, np.dtype[np.float32]]:
        """The (n,) float32 ranges, a view into ``raw``."""
        return np.frombuffer(raw, dtype=self.dtype, count=self.n, offset=self.offset)
