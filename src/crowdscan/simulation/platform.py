"""The moving-platform preset: a robot drives through a crowd, following one person.

The crowd is a legs-mode scene's (``hall``: [C]'s replayed students, by
default), simulated by :func:`crowdscan.simulation.run_scene`; its true feet
at each sweep of the robot's scanner are ray-cast from the robot (walls,
pillars, furniture and every foot, with the scene's sensor noise).  The
robot follows the person present longest: it drives along that person's
trail :attr:`PlatformParams.lag` seconds behind, facing them.  Its odometry
(``odom → base_link`` on ``/tf``, at every sweep) integrates the true motion
with a distance scale error and a heading drift, so the scans placed by it
drift from the world over minutes, as a real robot's do.  Ground truth: the
true world positions (``gt.csv``, ``world`` frame) and, in the scanner's
frame, every person seen by at least :attr:`PlatformParams.min_hits` beams
of a sweep as leg_tracker labels (``/ground_truth_people_tracks``, 1 ms after
that sweep, :mod:`crowdscan.io.people`), and every other person present then
as *unseen* (``/ground_truth_people_unseen``, the same messages): hidden behind
another, out of range or of the field of view, seen by too few beams — no
object to score, but a track on one is on a person
(:mod:`crowdscan.evaluation.legtracker`, "Unseen people").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from crowdscan.errors import ConfigError
from crowdscan.io.bagwrite import laserscan_message, mcap_writer, ros_time
from crowdscan.io.groundtruth import GroundTruthTable, write_gt_csv
from crowdscan.io.people import GT_TOPIC, UNSEEN_TOPIC
from crowdscan.io.rosbag import LASERSCAN, TFMESSAGE
from crowdscan.params import check, positive
from crowdscan.simulation.core import run_scene
from crowdscan.simulation.presets import preset
from crowdscan.simulation.raycast import beam_directions, cast_circles, cast_segments
from crowdscan.simulation.scene import FloorParams
from crowdscan.simulation.sensor import NO_RETURN, STATIC, measure
from crowdscan.types import FloatArray, IntArray, Scan, Scanner, ScannerPose

#: the robot's scanner's topic and frames
TOPIC, LASER, BASE, ODOM = "/scan", "laser", "base_link", "odom"


@dataclass(frozen=True)
class PlatformParams:
    """The robot and its scanner.

    Parameters
    ----------
    scene : str
        The legs-mode preset whose crowd the robot drives through (default ``hall``).
    lag : float
        Seconds behind the followed person on their trail (default 1.5).
    rate : float
        Sweeps per second (default 10).
    fov_deg, n_beams, range_max : float, int, float
        The scanner (defaults 240°, 683 beams, 5.6 m: a Hokuyo URG-04LX, the
        scanner of leg_tracker's recordings).
    scale_error : float
        Odometry's distance scale error (default 0.01 = 1 %).
    yaw_drift : float
        Odometry's heading drift, rad/s (default 0.002, ≈ 7° in a minute).
    min_hits : int
        A person is labelled in a sweep seen by at least this many beams (default 3).
    clutter : int
        Thin posts (chair and table legs, poles: radius 1.5–4 cm, leg-shaped to
        a scanner) placed uniformly on the floor, none within 0.5 m of the
        robot's path (default 0).  A furnished room; the preset has none.
    """

    scene: str = "hall"
    lag: float = 1.5
    rate: float = 10.0
    fov_deg: float = 240.0
    n_beams: int = 683
    range_max: float = 5.6
    scale_error: float = 0.01
    yaw_drift: float = 0.002
    min_hits: int = 3
    clutter: int = 0

    def __post_init__(self) -> None:
        positive(self, "lag", "rate", "fov_deg", "range_max")
        check(self.n_beams >= 2, f"n_beams = {self.n_beams} must be >= 2")
        check(self.min_hits >= 1, f"min_hits = {self.min_hits} must be >= 1")
        check(self.clutter >= 0, f"clutter = {self.clutter} must be >= 0")


@dataclass(frozen=True, eq=False)
class PlatformRun:
    """A simulated drive.

    Attributes
    ----------
    scanner : Scanner
        The robot's scanner, frame ``laser`` (pose: identity; the scans move).
    scans : list of Scan
    true_pose, odom_pose : (F, 3) ndarray
        x, y, yaw of the scanner per sweep: in the world, and as odometry says.
    label_frame, label_id, label_hits : (R,) ndarray of int64
        Per label: its sweep, the person and the beams that hit them.
    label_xy : (R, 2) ndarray
        In the scanner's frame.
    world_xy : (R, 2) ndarray
        The same people in the world frame.
    unseen_frame, unseen_id : (U,) ndarray of int64
        The people present in a sweep but not labelled in it: sweep, person.
    unseen_xy : (U, 2) ndarray
        Their positions in the scanner's frame.
    followed : int
        The id of the followed person.
    """

    scanner: Scanner
    scans: list[Scan]
    true_pose: FloatArray
    odom_pose: FloatArray
    label_frame: IntArray
    label_id: IntArray
    label_hits: IntArray
    label_xy: FloatArray
    world_xy: FloatArray
    unseen_frame: IntArray
    unseen_id: IntArray
    unseen_xy: FloatArray
    followed: int


def _robot_path(times: FloatArray, gt_t: FloatArray, ids: IntArray, pos: FloatArray,
                followed: int, lag: float) -> FloatArray:
    """(F, 3) the robot on the followed person's trail ``lag`` s behind, facing them."""
    mine = ids == followed
    t, p = gt_t[mine], pos[mine]
    here = np.column_stack([np.interp(times, t, p[:, 0]), np.interp(times, t, p[:, 1])])
    back = np.column_stack([np.interp(times - lag, t, p[:, 0]),
                            np.interp(times - lag, t, p[:, 1])])
    d = here - back
    yaw = np.arctan2(d[:, 1], d[:, 0])
    # standing still (no trail): keep the last heading
    still = np.hypot(d[:, 0], d[:, 1]) < 1e-3
    for k in np.flatnonzero(still).tolist():
        yaw[k] = yaw[k - 1] if k else 0.0
    return np.column_stack([back, np.unwrap(yaw)])


def _posts(floor: FloorParams, path: FloatArray, n: int, seed: int) -> FloatArray:
    """(≤ n, 3) x, y, radius of ``n`` thin posts on ``floor``, off the robot's ``path``."""
    rng = np.random.default_rng([seed, 7])
    xy = rng.uniform((floor.xmin, floor.ymin), (floor.xmax, floor.ymax), size=(n, 2))
    radius = rng.uniform(0.015, 0.04, size=n)
    if n and path.size:
        d = np.hypot(xy[:, None, 0] - path[None, :, 0], xy[:, None, 1] - path[None, :, 1])
        keep = d.min(axis=1) > 0.5
        xy, radius = xy[keep], radius[keep]
    return np.column_stack([xy, radius])


def _odometry(true: FloatArray, times: FloatArray, p: PlatformParams) -> FloatArray:
    """Dead reckoning of ``true`` with a scale error and a heading drift."""
    out = np.zeros_like(true)
    out[0] = true[0]
    for k in range(1, true.shape[0]):
        dx, dy = true[k, :2] - true[k - 1, :2]
        c, s = math.cos(true[k - 1, 2]), math.sin(true[k - 1, 2])
        fwd, side = c * dx + s * dy, -s * dx + c * dy   # the step in the robot's frame
        fwd, side = fwd * (1 + p.scale_error), side * (1 + p.scale_error)
        dyaw = true[k, 2] - true[k - 1, 2] + p.yaw_drift * (times[k] - times[k - 1])
        c, s = math.cos(out[k - 1, 2]), math.sin(out[k - 1, 2])
        out[k] = (out[k - 1, 0] + c * fwd - s * side, out[k - 1, 1] + s * fwd + c * side,
                  out[k - 1, 2] + dyaw)
    return out


def simulate_platform(duration: float, seed: int, params: PlatformParams | None = None
                      ) -> PlatformRun:
    """Drive the robot through ``params.scene``'s crowd for ``duration`` s (module docstring)."""
    p = params or PlatformParams()
    scene = preset(p.scene)
    if scene.mode != "legs":
        raise ConfigError(f"platform scene {p.scene!r}: a legs-mode preset is needed")
    sim = run_scene(scene, duration, seed)
    gt = sim.gt
    if gt.left is None or gt.right is None or not len(gt.time):
        raise ConfigError(f"platform scene {p.scene!r}: nobody walks in {duration} s")
    ids, counts = np.unique(gt.person_id, return_counts=True)
    followed = int(ids[np.argmax(counts)])
    mine = gt.person_id == followed
    t0, t1 = float(gt.time[mine].min()) + p.lag, float(gt.time[mine].max())
    times = np.arange(t0, t1, 1.0 / p.rate)
    if times.size < 2:
        raise ConfigError(f"duration = {duration}: the followed person is seen too briefly")
    true = _robot_path(times, gt.time, gt.person_id, np.column_stack([gt.x, gt.y]),
                       followed, p.lag)
    half = math.radians(p.fov_deg) / 2
    inc = 2 * half / (p.n_beams - 1)
    scanner = Scanner(TOPIC, LASER, -half, inc, p.n_beams, 0.02, p.range_max, ScannerPose(),
                      1.0 / p.rate, 0.0, "simulation")
    sensor = replace(scene.scanners[0], range_max=p.range_max)
    rng = np.random.default_rng(seed + 1)
    frames = np.unique(gt.time)
    seg, circ = scene.segments(), scene.circles()
    circ = np.vstack([circ.reshape(-1, 3), _posts(scene.floor, true, p.clutter, seed)])
    scans: list[Scan] = []
    lab_f, lab_id, lab_hits, lab_xy, world = [], [], [], [], []
    hid_f, hid_id, hid_xy = [], [], []
    for k, (t, pose) in enumerate(zip(times, true, strict=True)):
        g = frames[np.argmin(np.abs(frames - t))]
        rows = np.flatnonzero(gt.time == g)
        origin = pose[:2]
        dirs = beam_directions(float(pose[2]), scanner.angles)
        ts, _ = cast_segments(origin, dirs, seg)
        tc, _ = cast_circles(origin, dirs, circ[:, :2], circ[:, 2])
        static = np.minimum(ts, tc)
        feet = np.vstack([gt.left[rows], gt.right[rows]])
        tp, owner = cast_circles(origin, dirs, feet, np.full(feet.shape[0], 0.06))
        person = tp < static
        true_r = np.where(person, tp, static)
        who = np.tile(gt.person_id[rows], 2)
        hit = np.where(person, who[np.clip(owner, 0, None)],
                       np.where(np.isfinite(static), STATIC, NO_RETURN)).astype(np.int64)
        r, hit = measure(true_r, hit, sensor, rng)
        stamp = round(t * 1e9)
        scans.append(Scan(scanner, stamp, r, k))
        seen, n_hits = np.unique(hit[hit >= 0], return_counts=True)
        keep = n_hits >= p.min_hits
        seen, n_hits = seen[keep], n_hits[keep]
        labelled = np.isin(gt.person_id[rows], seen)
        sel, hid = rows[labelled], rows[~labelled]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        dx, dy = gt.x[rows] - pose[0], gt.y[rows] - pose[1]
        local = np.column_stack([c * dx + s * dy, -s * dx + c * dy])
        lab_f.append(np.full(sel.size, k))
        lab_id.append(gt.person_id[sel])
        lab_hits.append(n_hits[np.searchsorted(seen, gt.person_id[sel])])
        lab_xy.append(local[labelled])
        world.append(np.column_stack([gt.x[sel], gt.y[sel]]))
        hid_f.append(np.full(hid.size, k))
        hid_id.append(gt.person_id[hid])
        hid_xy.append(local[~labelled])
    return PlatformRun(scanner, scans, true, _odometry(true, times, p),
                       np.concatenate(lab_f).astype(np.int64),
                       np.concatenate(lab_id).astype(np.int64),
                       np.concatenate(lab_hits).astype(np.int64),
                       np.concatenate(lab_xy).reshape(-1, 2), np.concatenate(world).reshape(-1, 2),
                       np.concatenate(hid_f).astype(np.int64),
                       np.concatenate(hid_id).astype(np.int64),
                       np.concatenate(hid_xy).reshape(-1, 2), followed)


PERSON = "leg_tracker/msg/Person"
_PERSON_MSG = "geometry_msgs/Pose pose\nuint32 id\n"


def _tf(store: Any, stamp: int, parent: str, child: str, x: float, y: float, yaw: float) -> Any:
    T = store.types
    return T[TFMESSAGE](transforms=[T["geometry_msgs/msg/TransformStamped"](
        header=T["std_msgs/msg/Header"](stamp=ros_time(store, stamp), frame_id=parent),
        child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0),
            rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                        w=math.cos(yaw / 2))))])


def _person(store: Any, ident: int, x: float, y: float) -> Any:
    T = store.types
    return T[PERSON](pose=T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)), id=ident)


def write_platform(run: PlatformRun, out_dir: str | PathLike[str]) -> Path:
    """Write ``recording.mcap`` and ``gt.csv`` of a drive into ``out_dir`` (each atomically).

    ``recording.mcap``: ``/scan`` (frame ``laser``), ``/tf_static`` (``base_link →
    laser``, identity), ``/tf`` (``odom → base_link``, the odometry, at every sweep)
    ``/ground_truth_people_tracks`` (leg_tracker ``Person`` labels, scanner
    frame, 1 ms after their sweep) and ``/ground_truth_people_unseen`` (the
    unseen people, the same way).  ``gt.csv``: the labelled people's true
    positions in the world frame at their sweep's stamp, with the beams that
    hit them (``hits``; ``vx, vy`` 0).
    """

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(_PERSON_MSG, PERSON))
    sweeps = np.arange(len(run.scans) + 1)
    people = ((np.searchsorted(run.label_frame, sweeps), run.label_id, run.label_xy),
              (np.searchsorted(run.unseen_frame, sweeps), run.unseen_id, run.unseen_xy))
    with mcap_writer(out / "recording.mcap") as w:
        c_scan = w.add_connection(TOPIC, LASERSCAN, typestore=store)
        c_tf = w.add_connection("/tf", TFMESSAGE, typestore=store)
        c_static = w.add_connection("/tf_static", TFMESSAGE, typestore=store)
        c_people = [w.add_connection(topic, PERSON, typestore=store)
                    for topic in (GT_TOPIC, UNSEEN_TOPIC)]
        first = run.scans[0].stamp_ns
        w.write(c_static, first, store.serialize_cdr(
            _tf(store, first, BASE, LASER, 0.0, 0.0, 0.0), TFMESSAGE))
        for k, scan in enumerate(run.scans):
            x, y, yaw = (float(v) for v in run.odom_pose[k])
            w.write(c_tf, scan.stamp_ns, store.serialize_cdr(
                _tf(store, scan.stamp_ns, ODOM, BASE, x, y, yaw), TFMESSAGE))
            w.write(c_scan, scan.stamp_ns, store.serialize_cdr(
                laserscan_message(store, run.scanner, scan), LASERSCAN))
            for conn, (bounds, ids, xy) in zip(c_people, people, strict=True):
                for i in range(bounds[k], bounds[k + 1]):
                    lx, ly = (float(v) for v in xy[i])
                    w.write(conn, scan.stamp_ns + 1_000_000, store.serialize_cdr(
                        _person(store, int(ids[i]), lx, ly), PERSON))
    stamps = np.array([s.stamp_ns for s in run.scans], np.int64)[run.label_frame]
    n = run.label_id.size
    z = np.zeros(n)
    write_gt_csv(out / "gt.csv", GroundTruthTable(
        stamps / 1e9, run.label_id, run.world_xy[:, 0], run.world_xy[:, 1], z, z,
        run.label_hits, np.zeros((n, 0), np.int64), ()))
    return out
