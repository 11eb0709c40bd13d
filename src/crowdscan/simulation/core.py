"""Run a scene: motion → feet or torsos → ray casting → noisy scans + ground truth."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from crowdscan.errors import ConfigError
from crowdscan.io import frames as io_frames
from crowdscan.io.groundtruth import GroundTruthTable
from crowdscan.io.trajectories import Trajectories
from crowdscan.simulation.bodies import Torsos, arms, leg_radii, torsos
from crowdscan.simulation.gait import GaitParams, feet
from crowdscan.simulation.motion import Motion
from crowdscan.simulation.raycast import (
    beam_directions,
    cast_circles,
    cast_circles_fan,
    cast_ellipses_fan,
    cast_segments,
    fan_candidates,
)
from crowdscan.simulation.replay import replay_motion
from crowdscan.simulation.scene import Scene, SensorParams
from crowdscan.simulation.sensor import (
    NO_RETURN,
    STATIC,
    measure,
    mixed_pixels,
    scan_stamps,
)
from crowdscan.simulation.walkers import SocialForceParams, crowd_motion
from crowdscan.types import NS_PER_S, FloatArray, IntArray, Scan, Scanner

Progress = Callable[[int, int], None]


@dataclass(frozen=True, eq=False)
class Simulation:
    """A finished simulation, in memory.

    Parameters
    ----------
    scanners : tuple of Scanner
        True poses (``pose_source = "simulation"``), named ``/scan_0`` ….
    scans : list of Scan
        Every sweep of every scanner, sorted by stamp (ties by scanner order).
    hit_id : list of (n_beams,) ndarray of int64
        Per scan, the person each beam hit; :data:`STATIC` (−1) = the static
        scene, :data:`NO_RETURN` (−2) = no valid return, :data:`MIXED` (−3) =
        a mixed pixel at a depth edge (a phantom in free space).
    gt : GroundTruthTable
        One row per present person per frame.
    mode : {"legs", "bodies"}
    scene : Scene
    scanner_index : (n_scans,) ndarray of int64
        Index into ``scanners`` of each scan.
    frames : list of (n_scanners,) ndarray of int64
        Per frame, the index into ``scans`` of each scanner's scan (−1: none).
    motion : Motion
        The true centres at every stamp (for debugging and plots).
    duration, seed : float, int
    """

    scanners: tuple[Scanner, ...]
    scans: list[Scan]
    hit_id: list[IntArray]
    gt: GroundTruthTable
    mode: Literal["legs", "bodies"]
    scene: Scene
    scanner_index: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))
    frames: list[IntArray] = field(default_factory=list)
    motion: Motion | None = None
    duration: float = 0.0
    seed: int = 0


def assemble_frames(scans: list[Scan], scanners: tuple[Scanner, ...]) -> list[IntArray]:
    """Group scans into frames exactly as the recording reader will.

    Uses :class:`crowdscan.io.frames.FrameAssembler` (frames tick with the
    fastest scanner; each holds the newest scan of each scanner in its window;
    its time is the newest scan's stamp), so ``gt.csv`` rows line up with the
    frames a reader of ``recording.mcap`` gets.

    Parameters
    ----------
    scans : list of Scan
        In stamp order.
    scanners : tuple of Scanner

    Returns
    -------
    list of (S,) ndarray of int64
        Per frame, the index into ``scans`` of each scanner's scan (−1: none).
    """
    where = {id(scan): i for i, scan in enumerate(scans)}
    column = {s.name: k for k, s in enumerate(scanners)}
    out = []
    for frame in io_frames.assemble_frames(scans, scanners):
        row = np.full(len(scanners), -1, np.int64)
        for scan in frame.scans:
            row[column[scan.scanner.name]] = where[id(scan)]
        out.append(row)
    return out


@dataclass(frozen=True, eq=False)
class _Shapes:
    """What the beams can hit at one instant: circles (legs) or ellipses (bodies)."""

    centers: FloatArray          # (C, 2)
    extent: FloatArray           # (C,) bounding radius, for culling
    owner: IntArray              # (C,) person column
    axes: FloatArray | None = None
    angles: FloatArray | None = None


def _cast_people(origin: FloatArray, scanner: Scanner, dirs: FloatArray, shapes: _Shapes,
                 range_max: float) -> tuple[FloatArray, IntArray]:
    """Nearest person hit per beam (range, person column or −1).

    Shapes beyond ``range_max`` are culled, then only the (shape, beam)
    pairs inside each shape's angular extent are intersected
    (:func:`~crowdscan.simulation.raycast.fan_candidates`): exact, and a few
    beams per shape instead of all of them.
    """
    rel = shapes.centers - origin
    keep = np.flatnonzero(np.hypot(rel[:, 0], rel[:, 1]) - shapes.extent < range_max)
    n = dirs.shape[0]
    if keep.size == 0:
        return np.full(n, np.inf), np.full(n, -1, np.int64)
    centers, extent = shapes.centers[keep], shapes.extent[keep]
    shape, beam = fan_candidates(origin, scanner.pose.yaw, scanner.angle_min,
                                 scanner.angle_increment, scanner.n_beams, centers, extent)
    if shapes.axes is None:
        t, k = cast_circles_fan(origin, dirs, shape, beam, centers, extent)
    else:
        assert shapes.axes is not None and shapes.angles is not None
        t, k = cast_ellipses_fan(origin, dirs, shape, beam, centers, shapes.axes[keep],
                                 shapes.angles[keep])
    owner = np.where(k >= 0, shapes.owner[keep][np.maximum(k, 0)], -1)
    return t, owner


def run_scene(scene: Scene, duration: float, seed: int, *, progress: Progress | None = None,
              trajectories: Trajectories | None = None, gait: GaitParams | None = None,
              social: SocialForceParams | None = None) -> Simulation:
    """Simulate ``scene`` for ``duration`` seconds with ``seed``.

    Parameters
    ----------
    scene : Scene
    duration : float
        Seconds (> 0); scans are stamped in ``[0, duration)``.
    seed : int
        Everything random derives from ``numpy.random.default_rng(seed)``.
    progress : callable, optional
        Called as ``progress(done, total)`` while scans are cast.
    trajectories : Trajectories, optional
        Pre-read replay data.
    gait, social : optional parameter overrides (``gait`` default: ``scene.gait``).

    Returns
    -------
    Simulation
    """
    if not (duration > 0 and math.isfinite(duration)):
        raise ConfigError(f"duration = {duration} must be > 0")
    root = np.random.default_rng(seed)
    rng_motion, rng_shape, rng_gait, rng_sensor, rng_pick = root.spawn(5)
    scanners = scene.scanner_list()
    stamps = [scan_stamps(s, duration) for s in scene.scanners]
    all_ns = np.unique(np.concatenate(stamps)) if stamps else np.zeros(0, np.int64)
    if all_ns.size == 0:
        raise ConfigError(f"duration = {duration} is shorter than every scanner's first sweep")
    times = all_ns / NS_PER_S
    motion = _motion(scene, times, rng_motion, rng_pick, trajectories, social)
    bodies = _Bodies.of(scene, motion, times, rng_shape, rng_gait, gait or scene.gait)
    statics = _static_ranges(scene, scanners)
    order = sorted(((int(st), s, k) for s, sts in enumerate(stamps)
                    for k, st in enumerate(sts.tolist())))
    scans: list[Scan] = []
    hits: list[IntArray] = []
    counts: list[IntArray] = []
    sidx = np.zeros(len(order), np.int64)
    total = len(order)
    for n, (stamp, s, k) in enumerate(order):
        g = int(np.searchsorted(all_ns, stamp))
        ranges, hit = _sweep(scanners[s], scene.scanners[s], statics[s], bodies,
                             np.flatnonzero(motion.present[g]), g, rng_sensor)
        ids = hit.copy()
        ids[hit >= 0] = motion.ids[hit[hit >= 0]]
        scans.append(Scan(scanners[s], stamp, ranges, index=k))
        hits.append(ids.astype(np.int64))
        counts.append(np.bincount(hit[hit >= 0], minlength=motion.n_people))
        sidx[n] = s
        if progress is not None and (n % 64 == 0 or n == total - 1):
            progress(n + 1, total)
    frames = assemble_frames(scans, scanners)
    gt = _ground_truth(frames, scans, counts, motion, all_ns, bodies.left, bodies.right, scanners)
    return Simulation(scanners, scans, hits, gt, scene.mode, scene, sidx, frames, motion,
                      float(duration), int(seed))


def _motion(scene: Scene, times: FloatArray, rng_motion: np.random.Generator,
            rng_pick: np.random.Generator, trajectories: Trajectories | None,
            social: SocialForceParams | None) -> Motion:
    """The people's centres at ``times``: replayed trajectories (a random subset), or a crowd."""
    if scene.people.source != "replay":
        return crowd_motion(scene, times, rng_motion, social)
    motion = replay_motion(scene, times, trajectories)
    if scene.people.count and scene.people.count < motion.n_people:
        pick = np.sort(rng_pick.choice(motion.n_people, scene.people.count, replace=False))
        motion = Motion(motion.times, motion.ids[pick], motion.pos[:, pick],
                        motion.vel[:, pick], motion.present[:, pick])
    return motion


@dataclass(frozen=True, eq=False)
class _Bodies:
    """What of the people the beams can hit, at every instant: feet, or torsos and hands."""

    motion: Motion
    radii: FloatArray | None = None          # (P,) leg radii (legs mode)
    left: FloatArray | None = None           # (T, P, 2) feet (legs mode)
    right: FloatArray | None = None
    torsos: Torsos | None = None             # bodies mode
    angles: FloatArray | None = None         # (T, P) torso orientation
    hands: tuple[FloatArray, FloatArray, FloatArray] | None = None   # left, right, radius

    @staticmethod
    def of(scene: Scene, motion: Motion, times: FloatArray, rng_shape: np.random.Generator,
           rng_gait: np.random.Generator, gait: GaitParams | None) -> _Bodies:
        n_people = motion.n_people
        heading = motion.headings()
        if scene.mode == "legs":
            radii = leg_radii(n_people, scene.people, rng_shape)
            ft = feet(times, motion.pos, motion.vel, heading, rng_gait, gait)
            return _Bodies(motion, radii, ft.left, ft.right)
        body = torsos(n_people, scene.people, rng_shape)
        angles = body.angles(heading)
        hands = None
        if scene.people.arms:
            # the gait phase drives the arm swing
            ft = feet(times, motion.pos, motion.vel, heading, rng_gait, gait)
            arm_l, arm_r = arms(motion.pos, motion.vel, heading, ft.phase, body, scene.people)
            hands = (arm_l, arm_r, np.full(n_people, scene.people.arm_radius))
        return _Bodies(motion, torsos=body, angles=angles, hands=hands)

    def shapes(self, g: int, cols: IntArray) -> _Shapes:
        """The feet (circles) or torsos (ellipses) of the people ``cols`` at instant ``g``."""
        if self.left is not None and self.right is not None and self.radii is not None:
            return _Shapes(np.vstack((self.left[g, cols], self.right[g, cols])),
                           np.tile(self.radii[cols], 2), np.tile(cols, 2))
        assert self.torsos is not None and self.angles is not None
        axes = self.torsos.axes
        return _Shapes(self.motion.pos[g, cols], axes[cols, 0], cols, axes[cols],
                       self.angles[g, cols])

    def hand_shapes(self, g: int, cols: IntArray) -> _Shapes | None:
        """The hands (circles) of the people ``cols`` at instant ``g``, if they have arms."""
        if self.hands is None:
            return None
        arm_l, arm_r, arm_radius = self.hands
        return _Shapes(np.vstack((arm_l[g, cols], arm_r[g, cols])),
                       np.tile(arm_radius[cols], 2), np.tile(cols, 2))


def _static_ranges(scene: Scene, scanners: tuple[Scanner, ...]
                   ) -> list[tuple[FloatArray, FloatArray, FloatArray]]:
    """Per scanner: origin, beam directions and the static scene's range per beam.

    The static scene does not move: it is cast once per scanner.
    """
    seg, circ = scene.segments(), scene.visible_circles()
    statics = []
    for sc in scanners:
        origin = np.array([sc.pose.x, sc.pose.y])
        dirs = beam_directions(sc.pose.yaw, sc.angles)
        ts, _ = cast_segments(origin, dirs, seg)
        tc, _ = cast_circles(origin, dirs, circ[:, :2], circ[:, 2])
        statics.append((origin, dirs, np.minimum(ts, tc)))
    return statics


def _sweep(sc: Scanner, sensor: SensorParams, static: tuple[FloatArray, FloatArray, FloatArray],
           bodies: _Bodies, cols: IntArray, g: int, rng_sensor: np.random.Generator
           ) -> tuple[FloatArray, IntArray]:
    """One sweep of scanner ``sc`` at instant ``g``: measured ranges and what each beam hit."""
    origin, dirs, static_t = static
    tp, owner = _cast_people(origin, sc, dirs, bodies.shapes(g, cols), sensor.range_max)
    hands = bodies.hand_shapes(g, cols)
    if hands is not None:
        ta, owner_a = _cast_people(origin, sc, dirs, hands, sensor.range_max)
        closer = ta < tp
        tp = np.where(closer, ta, tp)
        owner = np.where(closer, owner_a, owner)
    person = tp < static_t
    true_r = np.where(person, tp, static_t)
    hit = np.where(person, owner, np.where(np.isfinite(static_t), STATIC, NO_RETURN))
    true_r, hit = mixed_pixels(true_r, hit.astype(np.int64), sensor, rng_sensor)
    return measure(true_r, hit, sensor, rng_sensor)


def _ground_truth(frames: list[IntArray], scans: list[Scan], counts: list[IntArray],
                  motion: Motion, all_ns: IntArray, left: FloatArray | None,
                  right: FloatArray | None, scanners: tuple[Scanner, ...]) -> GroundTruthTable:
    n_s = len(scanners)
    cols_t, cols_id, cols_p, cols_v, cols_h, cols_l, cols_r = [], [], [], [], [], [], []
    for f in frames:
        members = f[f >= 0]
        stamp = max(scans[int(i)].stamp_ns for i in members)
        g = int(np.searchsorted(all_ns, stamp))
        cols = np.flatnonzero(motion.present[g])
        h = np.zeros((cols.shape[0], n_s), np.int64)
        for s, i in enumerate(f.tolist()):
            if i >= 0:
                h[:, s] = counts[i][cols]
        cols_t.append(np.full(cols.shape[0], stamp / NS_PER_S))
        cols_id.append(motion.ids[cols])
        cols_p.append(motion.pos[g, cols])
        cols_v.append(motion.vel[g, cols])
        cols_h.append(h)
        if left is not None and right is not None:
            cols_l.append(left[g, cols])
            cols_r.append(right[g, cols])
    def cat(parts: list[FloatArray] | list[IntArray], shape: tuple[int, ...]) -> FloatArray:
        out: FloatArray = np.concatenate(parts) if parts else np.zeros(shape)
        return out
    pos, vel = cat(cols_p, (0, 2)), cat(cols_v, (0, 2))
    hps = cat(cols_h, (0, n_s)).astype(np.int64)
    ids = cat(cols_id, (0,)).astype(np.int64)
    t = cat(cols_t, (0,))
    order = np.lexsort((ids, t))
    feet_l = cat(cols_l, (0, 2))[order] if left is not None else None
    feet_r = cat(cols_r, (0, 2))[order] if right is not None else None
    return GroundTruthTable(t[order], ids[order], pos[order, 0], pos[order, 1], vel[order, 0],
                            vel[order, 1], hps[order].sum(axis=1), hps[order],
                            tuple(s.name for s in scanners), feet_l, feet_r)
