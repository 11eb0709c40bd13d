"""``crowdscan evaluate --protocol leg_tracker``: a ``tracks.csv`` scored as leg_tracker scores.

The ground truth is a recording's ``/ground_truth_people_tracks``
(:mod:`crowdscan.io.people`; frames = that recording's scans, the labels
moved from the scanner's frame into the fixed frame by the scanner's pose) or
a ``gt.csv`` (frames = the distinct times of it and of the tracks); where
``/tf`` moves the scanner, each label by the scanner's pose at its scan.  A
recording with :data:`~crowdscan.io.people.UNSEEN_TOPIC` (a simulated robot's)
gives the unseen people too.  Scoring:
:func:`crowdscan.evaluation.legtracker.clear_mot`.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path

import numpy as np

from crowdscan.errors import InputError
from crowdscan.evaluation.legtracker import MATCH_THRESHOLD, FrameRows, LegTrackerMetrics, clear_mot
from crowdscan.geometry import transform_points
from crowdscan.io.groundtruth import read_gt_csv
from crowdscan.io.motion import placement_by_tf, tf_motion
from crowdscan.io.people import (
    GT_TOPIC,
    UNSEEN_TOPIC,
    PeopleTruth,
    frames_of_times,
    read_people_truth,
)
from crowdscan.io.placement import PoseTrack
from crowdscan.io.results import TrackTable, read_tracks_csv
from crowdscan.io.rosbag import open_recording
from crowdscan.types import IntArray

#: times of a gt.csv and a tracks.csv closer than this are one frame (ns)
_SAME_FRAME_NS = 1_000_000


def _track_rows(table: TrackTable, frame: IntArray) -> FrameRows:
    order = np.argsort(frame, kind="stable")
    return FrameRows(frame[order], table.track_id[order],
                     np.column_stack([table.x, table.y])[order])


def _fixed_rows(truth: PeopleTruth, track: PoseTrack | None) -> FrameRows:
    """``truth``'s labels in the fixed frame."""
    if track is None:
        xy = transform_points(truth.scanner.pose, truth.xy)
    else:   # each label at the pose of the scan it follows (unknown poses: the nearest)
        x, y, yaw, _ = track.poses(truth.stamp_ns[truth.frame])
        c, s = np.cos(yaw), np.sin(yaw)
        lx, ly = truth.xy[:, 0], truth.xy[:, 1]
        xy = np.column_stack([x + c * lx - s * ly, y + s * lx + c * ly])
    return FrameRows(truth.frame, truth.person_id, xy)


def _from_recording(path: Path, table: TrackTable, tracks: Path, topic: str | None,
                    gt_topic: str, scanners_toml: Path | None, fixed_frame: str | None
                    ) -> tuple[FrameRows, FrameRows, int, FrameRows | None]:
    with open_recording(path, scanners_toml=scanners_toml) as rec:
        truth = read_people_truth(rec, topic, gt_topic)
        unseen = read_people_truth(rec, topic, UNSEEN_TOPIC) \
            if UNSEEN_TOPIC in rec.topics and gt_topic != UNSEEN_TOPIC else None
        moving = scanners_toml is None and tf_motion(rec)[0] == "moving"
        track = placement_by_tf(rec, fixed_frame)[1].tracks[truth.scanner.name] if moving \
            else None
    if not truth.frame.size:
        raise InputError(f"{path}: no labels on {gt_topic} after the first scan")
    frame = frames_of_times(table.stamp_ns, truth.stamp_ns, str(tracks),
                            f"{path} ({truth.scanner.name})")
    return (_track_rows(table, frame), _fixed_rows(truth, track), int(truth.bag_ns.size),
            None if unseen is None else _fixed_rows(unseen, track))


def _from_gt_csv(path: Path, table: TrackTable, tracks: Path
                 ) -> tuple[FrameRows, FrameRows, int, None]:
    gt = read_gt_csv(path)
    gt_ns = np.round(gt.time * 1e9).astype(np.int64)
    both = np.unique(np.concatenate([gt_ns, table.stamp_ns]))
    if not both.size:
        raise InputError(f"{path}: no rows")
    frame_ns = both[np.concatenate([[True], np.diff(both) > _SAME_FRAME_NS])]
    g = frames_of_times(gt_ns, frame_ns, str(path), "the frames")
    order = np.argsort(g, kind="stable")
    people = FrameRows(g[order], gt.person_id[order], np.column_stack([gt.x, gt.y])[order])
    t = frames_of_times(table.stamp_ns, frame_ns, str(tracks), "the frames")
    return _track_rows(table, t), people, int(frame_ns.size), None


def evaluate_leg_tracker(truth: str | PathLike[str], tracks: str | PathLike[str], *,
                         topic: str | None = None, gt_topic: str = GT_TOPIC,
                         max_dist: float = MATCH_THRESHOLD,
                         scanners_toml: str | PathLike[str] | None = None,
                         fixed_frame: str | None = None) -> LegTrackerMetrics:
    """leg_tracker's CLEAR-MOT (valid, switches, misses, FP, MOTA, MOTP) of ``tracks``.

    Parameters
    ----------
    truth : path-like
        A recording with ``gt_topic`` (any path not ending in ``.csv``) or a ``gt.csv``.
    tracks : path-like
        A ``tracks.csv`` of that recording.
    topic : str, optional
        The scanner whose scans are the frames and whose frame the labels are
        in (default: the recording's only scanner).
    gt_topic : str
        The labels' topic.
    max_dist : float
        Match threshold, metres (the protocol's 0.75).
    scanners_toml : path-like, optional
        Scanner poses, as for ``crowdscan track``.
    fixed_frame : str, optional
        Where ``/tf`` moves the scanner: the frame the tracks are in, as for
        ``crowdscan track`` (default: the tf root); each label is moved by
        the scanner's pose at the stamp of the scan it follows.

    Raises
    ------
    InputError
        A bad file, no labels, tracks of another recording.
    """
    truth_path, tracks_path = Path(truth), Path(tracks)
    table = read_tracks_csv(tracks_path)
    if truth_path.suffix.lower() == ".csv":
        t_rows, p_rows, n, unseen = _from_gt_csv(truth_path, table, tracks_path)
    else:
        t_rows, p_rows, n, unseen = _from_recording(
            truth_path, table, tracks_path, topic, gt_topic,
            None if scanners_toml is None else Path(scanners_toml), fixed_frame)
    return clear_mot(t_rows, p_rows, n, max_dist, unseen)
