"""Labelled people in a recording: leg_tracker's ``/ground_truth_people_tracks``.

leg_tracker's benchmark recordings (Leigh et al., ICRA 2015) carry their
labels as ``leg_tracker/msg/Person`` messages (``pose.position`` x, y and an
``id``; no header) on ``/ground_truth_people_tracks``, positions in the laser
scanner's frame, each written between the receive times of two scans; a
``leg_tracker/msg/PersonArray`` (``people[]``) on that topic is read too.  Their
types are registered from the definitions stored in the recording
(:meth:`crowdscan.io.rosbag.Recording.messages`).  The label's frame is the
scan it follows (:mod:`crowdscan.evaluation.legtracker`).  A simulated
recording also has the people present but not seen on :data:`UNSEEN_TOPIC`
(read the same way; scored as "unseen people" there).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from crowdscan.errors import InputError, where
from crowdscan.io.rosbag import Recording
from crowdscan.types import FloatArray, IntArray, Scanner

#: leg_tracker's ground-truth topic
GT_TOPIC = "/ground_truth_people_tracks"
#: the people present but not seen, where known (crowdscan's simulator; the same messages)
UNSEEN_TOPIC = "/ground_truth_people_unseen"


@dataclass(frozen=True, eq=False)
class PeopleTruth:
    """The labels of one recording, grouped by the scan they follow.

    Attributes
    ----------
    scanner : Scanner
        The scanner whose scans are the frames (its pose: the labels' frame).
    bag_ns, stamp_ns : (F,) ndarray of int64
        Receive time and ``header.stamp`` of every scan, in bag order.
    frame : (R,) ndarray of int64
        The scan each label follows (labels before the first scan are dropped).
    person_id : (R,) ndarray of int64
    xy : (R, 2) ndarray of float64
        Positions in the scanner's frame.
    """

    scanner: Scanner
    bag_ns: IntArray
    stamp_ns: IntArray
    frame: IntArray
    person_id: IntArray
    xy: FloatArray


def _people(msg: Any) -> list[Any]:
    """The ``Person`` messages of one ``Person`` or ``PersonArray`` message."""
    return list(msg.people) if hasattr(msg, "people") else [msg]


def read_people_truth(rec: Recording, scanner: str | None = None,
                      topic: str = GT_TOPIC) -> PeopleTruth:
    """The labels on ``topic`` of ``rec``, each in the frame of the scan it follows.

    Parameters
    ----------
    rec : Recording
    scanner : str, optional
        The scanner topic whose scans are the frames (default: the only one).
    topic : str
        The labels' topic.

    Raises
    ------
    InputError
        No such topic, several scanners and none named, a label without a
        position and id.
    """
    if topic not in rec.topics:
        raise InputError(f"{where(rec.path, topic)}not in the recording (topics: "
                         f"{', '.join(sorted(rec.topics))})")
    if scanner is None:
        if len(rec.scanners) != 1:
            raise InputError(f"{rec.path}: {len(rec.scanners)} scanners; name the one the "
                             f"labels are in (--topic): {', '.join(s.name for s in rec.scanners)}")
        scanner = rec.scanners[0].name
    sc = rec.scanners[rec.scanner_index(scanner)]
    bag_ns, stamp_ns = rec.scan_times(sc.name)
    times: list[int] = []
    ids: list[int] = []
    xy: list[tuple[float, float]] = []
    for k, (bagtime, msg) in enumerate(rec.messages(topic)):
        for person in _people(msg):
            try:
                pos = person.pose.position
                xy.append((float(pos.x), float(pos.y)))
                ids.append(int(person.id))
            except AttributeError as err:
                raise InputError(f"{where(rec.path, topic, k)}not a leg_tracker Person "
                                 f"(pose.position and id): {err}") from err
            times.append(bagtime)
    t = np.array(times, np.int64)
    # a label belongs to the last scan received at or before it
    frame = np.searchsorted(bag_ns, t, side="right") - 1
    keep = frame >= 0
    order = np.argsort(frame[keep], kind="stable")
    return PeopleTruth(sc, bag_ns, stamp_ns, frame[keep][order],
                       np.array(ids, np.int64)[keep][order],
                       np.array(xy, np.float64).reshape(-1, 2)[keep][order])


def frames_of_times(stamps_ns: IntArray, frame_ns: IntArray, source: str,
                    frames: str) -> IntArray:
    """The frame of each result row: the frame whose stamp is nearest its own.

    Parameters
    ----------
    stamps_ns : (N,) ndarray of int64
        The rows' times (e.g. ``tracks.csv``'s).
    frame_ns : (F,) ndarray of int64
        The frames' stamps (any order).
    source, frames : str
        Names of the two, for the error.

    Raises
    ------
    InputError
        A row farther than half the median frame period from every frame: the
        results are of another recording.
    """
    if not frame_ns.size:
        raise InputError(f"{frames}: no frames")
    order = np.argsort(frame_ns, kind="stable")
    sorted_ns = frame_ns[order]
    period = float(np.median(np.diff(sorted_ns))) if sorted_ns.size > 1 else 1e8
    pos = np.clip(np.searchsorted(sorted_ns, stamps_ns), 1, max(sorted_ns.size - 1, 1))
    lo = np.clip(pos - 1, 0, sorted_ns.size - 1)
    hi = np.clip(pos, 0, sorted_ns.size - 1)
    pick = np.where(np.abs(stamps_ns - sorted_ns[lo]) <= np.abs(sorted_ns[hi] - stamps_ns),
                    lo, hi)
    off = np.abs(stamps_ns - sorted_ns[pick])
    bad = np.flatnonzero(off > period / 2)
    if bad.size:
        i = int(bad[0])
        raise InputError(f"{source}: row {i + 1} at {stamps_ns[i] / 1e9:.6f} s is "
                         f"{off[i] / 1e9:.3f} s from every frame of {frames}: results of "
                         "another recording?")
    return order[pick].astype(np.int64)
