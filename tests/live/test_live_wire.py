"""rmw_zenoh's wire format without zenoh: golden keys and tokens, attachments, fast CDR markers."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from crowdscan.export import TrackMarkers, marker_array_cdr, track_colors
from crowdscan.io import ros2wire as wire
from crowdscan.io.results import TrackTable

# rmw_zenoh docs/design.md (commit 2feea92b), "Topic and Service name mapping"
DOC_CHATTER = ("0/chatter/std_msgs::msg::dds_::String_/"
               "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18")
DOC_LISTENER = "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
DOC_LISTENER_SUB = ("@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/"
                    "std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db12"
                    "88021743503259e948f6b1a18/::,10:,:,:,,")


def test_the_string_hash_is_rmw_zenohs_documented_one() -> None:
    assert wire.type_hash("std_msgs/msg/String") == DOC_CHATTER.rsplit("/", 1)[1]
    assert wire.topic_key(0, "/chatter", wire.STRING) == DOC_CHATTER
    assert wire.topic_key(0, "/robot1/chatter", wire.STRING) == \
        DOC_CHATTER.replace("0/chatter", "0/robot1/chatter")


def test_liveliness_tokens_are_rmw_zenohs_documented_ones() -> None:
    zid = "aac3178e146ba6f1fc6e6a4085e77f21"
    assert wire.liveliness_key(wire.Entity(2, zid, 0, 0, "NN", "listener")) == DOC_LISTENER
    sub = wire.Entity(2, zid, 0, 10, "MS", "listener", topic="/chatter", ros_type=wire.STRING)
    assert wire.liveliness_key(sub) == DOC_LISTENER_SUB
    parsed = wire.parse_liveliness(DOC_LISTENER_SUB)
    assert (parsed["kind"], parsed["topic"], parsed["entity_id"]) == ("MS", "/chatter", "10")
    with pytest.raises(Exception, match="9 or 13 parts"):
        wire.parse_liveliness("@ros2_lv/0/x/0")


def test_attachment_round_trip_and_bad_sizes() -> None:
    gid = bytes(range(16))
    raw = wire.attachment(7, 123, gid)
    assert len(raw) == 33 and raw == struct.pack("<qqB16s", 7, 123, 16, gid)
    assert wire.parse_attachment(raw) == (7, 123, gid)
    with pytest.raises(Exception, match="32 bytes"):
        wire.parse_attachment(raw[:-1])



@pytest.mark.parametrize("n", [0, 1, 5, 60])
@pytest.mark.parametrize("fixed", ["world", "map", "ab", ""])
def test_the_fast_marker_bytes_are_rosbags_bytes(n, fixed) -> None:
    rng = np.random.default_rng(n)
    stamp = 1_700_000_123_456_789
    t = TrackTable(np.full(n, stamp, np.int64), rng.integers(1, 10**6, n), rng.normal(size=n),
                   rng.normal(size=n), rng.normal(size=n), rng.normal(size=n), rng.random(n))
    markers = TrackMarkers(wire.typestore(), t, track_colors(t.track_id))
    want = wire.serialize(markers.frame(slice(0, n), stamp, fixed), wire.MARKER_ARRAY)
    assert marker_array_cdr(markers.specs(slice(0, n)), stamp, fixed) == want
    assert len(wire.deserialize(want, wire.MARKER_ARRAY).markers) == 1 + 3 * n


@pytest.mark.parametrize("n", [0, 1, 7, 60])
@pytest.mark.parametrize("fixed", ["world", "map", "abc", ""])
def test_the_fast_pose_array_bytes_are_rosbags_bytes(n, fixed) -> None:
    rng = np.random.default_rng(n + 100)
    stamp = 1_700_000_123_456_789
    poses = rng.normal(size=(n, 7))
    T = wire.typestore().types
    Point, Quat = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    msg = T[wire.POSE_ARRAY](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id=fixed),
        poses=[T["geometry_msgs/msg/Pose"](position=Point(x=p[0], y=p[1], z=p[2]),
                                           orientation=Quat(x=p[3], y=p[4], z=p[5], w=p[6]))
               for p in poses.tolist()])
    raw = wire.pose_array_cdr(stamp, fixed, poses)
    assert raw == wire.serialize(msg, wire.POSE_ARRAY)
    back = wire.deserialize(raw, wire.POSE_ARRAY)
    assert back.header.frame_id == fixed and len(back.poses) == n
