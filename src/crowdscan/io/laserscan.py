"""The serialised ``sensor_msgs/LaserScan`` message, decoded without building a message.

The reader's fast path: the layout is fixed (header, 7 float32, float32[]
ranges, float32[] intensities), for ROS1 and for ROS2 CDR of either
endianness.
"""

from __future__ import annotations

import math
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


#: a 2-D scanner's beams span at most a full turn (plus one increment of overlap)
MAX_FOV = 2.0 * math.pi
#: plausible scan rates, Hz: ``scan_time`` and the stamps' median period must give one
MIN_RATE_HZ, MAX_RATE_HZ = 0.1, 1000.0


def implausible(msg: RawLaserScan) -> str | None:
    """What makes a first LaserScan physically implausible (None: nothing).

    The field of view ``|angle_increment| · (n − 1)`` may not exceed 360° (by
    more than one increment), ``range_max`` may not be NaN or ``−inf``
    (``+inf`` is "no limit given", capped by the reader) nor ``range_min``
    non-finite or negative, and a given ``scan_time`` (> 0) must be a rate
    within [:data:`MIN_RATE_HZ`, :data:`MAX_RATE_HZ`].
    """
    fov = abs(msg.angle_increment) * (msg.n - 1)
    if fov > MAX_FOV + abs(msg.angle_increment) * (1 + 1e-6):
        return (f"field of view {math.degrees(fov):.1f}° (angle_increment "
                f"{msg.angle_increment:g} rad × {msg.n - 1} steps) exceeds 360°")
    if math.isnan(msg.range_max) or msg.range_max == -math.inf:
        return f"range_max is {msg.range_max}"
    if not math.isfinite(msg.range_min) or msg.range_min < 0.0:
        return f"range_min is {msg.range_min}, must be finite and >= 0"
    if msg.scan_time < 0.0 or (msg.scan_time > 0.0 and not rate_ok(1.0 / msg.scan_time)):
        return (f"scan_time {msg.scan_time:g} s is a rate outside {MIN_RATE_HZ:g}–"
                f"{MAX_RATE_HZ:g} Hz")
    return None


def rate_ok(rate_hz: float) -> bool:
    """A scan rate within [:data:`MIN_RATE_HZ`, :data:`MAX_RATE_HZ`] (inf, NaN: not)."""
    return MIN_RATE_HZ <= rate_hz <= MAX_RATE_HZ
