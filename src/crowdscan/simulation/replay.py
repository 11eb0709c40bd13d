"""Replay of real pedestrian trajectories (ETH / UCY) into a scene.

The data's positions are rotated about the data's centre, scaled, and moved
to ``offset`` on the floor; its clock is stretched by ``time_scale`` (by
default equal to the spatial scale, so that walking speeds stay those of the
real people) and shifted so that ``start`` seconds into the (stretched) data
is the simulation's t = 0.  Each person is a C² cubic spline through their
annotated samples, so the replay passes exactly through the data; they are
present from their first to their last sample while on the floor — entries
and exits as in the data.  With ``loop`` the data repeats after its end
(people of copy ``k`` get ids ``k·10^d + id``).
"""

from __future__ import annotations

import itertools
import math
import os
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from crowdscan.errors import InputError
from crowdscan.io.trajectories import ROW_PERIOD, Trajectories, read_trajectories
from crowdscan.simulation.motion import Motion
from crowdscan.simulation.scene import PeopleParams, Scene
from crowdscan.types import FloatArray


def data_root() -> Path:
    """The shared data folder (``$CROWDSCAN_DATA`` or ``../shared/data`` of the project)."""
    env = os.environ.get("CROWDSCAN_DATA")
    if env:
        return Path(env)
    for base in (Path.cwd(), Path(__file__).resolve().parents[3]):
        cand = base.parent / "shared" / "data"
        if cand.is_dir():
            return cand
    return Path("../shared/data")


def resolve_trajectory_file(name: str) -> Path:
    """Find a trajectory file: as given, or under the shared data's ``trajectories/``."""
    p = Path(name)
    if p.is_file():
        return p
    for cand in (data_root() / name, data_root() / "trajectories" / name):
        if cand.is_file():
            return cand
    raise InputError(f"{name}: no such trajectory file (looked in . and {data_root()})")


def transform(traj: Trajectories, people: PeopleParams
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The data's samples in scene coordinates: ``(t, x, y)``, each (R,)."""
    cx = 0.5 * (traj.x.min() + traj.x.max())
    cy = 0.5 * (traj.y.min() + traj.y.max())
    c, s = math.cos(math.radians(people.rotation_deg)), math.sin(math.radians(people.rotation_deg))
    dx, dy = traj.x - cx, traj.y - cy
    x = people.scale * (c * dx - s * dy) + people.offset[0]
    y = people.scale * (s * dx + c * dy) + people.offset[1]
    t = traj.time * people.effective_time_scale - people.start
    return t, x, y


def replay_motion(scene: Scene, times: FloatArray, traj: Trajectories | None = None) -> Motion:
    """Sample the replayed people at ``times``.

    Parameters
    ----------
    scene : Scene
        ``scene.people`` gives the file and the placement.
    times : (T,) ndarray
        Simulation times, seconds.
    traj : Trajectories, optional
        Already-read data (else ``scene.people.file`` is read).

    Returns
    -------
    Motion
        Only people with at least two samples overlapping ``times``.
    """
    people = scene.people
    if traj is None:
        traj = read_trajectories(resolve_trajectory_file(people.file))
    t, x, y = transform(traj, people)
    t0, t1 = (float(times[0]), float(times[-1])) if times.size else (0.0, 0.0)
    pid = traj.person_id
    if people.loop and t.size and t.max() < t1:
        # repeat the data after its end; copy k gets ids k·10^d + id (d digits of the largest id)
        period = float(t.max() - t.min()) + ROW_PERIOD * people.effective_time_scale
        stride = 10 ** len(str(int(pid.max())))
        copies = int(np.ceil((t1 - t.min()) / period))
        t = np.concatenate([t + k * period for k in range(copies)])
        x, y = np.tile(x, copies), np.tile(y, copies)
        pid = np.concatenate([pid + k * stride for k in range(copies)])
    bounds = np.flatnonzero(np.r_[True, pid[1:] != pid[:-1], True])
    ids, P, V, present = [], [], [], []
    # one spline per person: a loop over people, not over beams or samples
    for a, b in itertools.pairwise(bounds.tolist()):
        ts = t[a:b]
        if b - a < 2 or ts[-1] < t0 or ts[0] > t1:
            continue
        keep = np.r_[True, np.diff(ts) > 0]
        ts = ts[keep]
        xy = np.column_stack((x[a:b], y[a:b]))[keep]
        if ts.shape[0] < 2:
            continue
        bc = "not-a-knot" if ts.shape[0] >= 4 else "natural"
        spline = CubicSpline(ts, xy, axis=0, bc_type=bc)
        tq = np.clip(times, ts[0], ts[-1])
        pos = spline(tq)
        vel = np.where(((times >= ts[0]) & (times <= ts[-1]))[:, None], spline(tq, 1), 0.0)
        inside = (times >= ts[0]) & (times <= ts[-1]) & scene.floor.contains(pos)
        if not inside.any():
            continue
        ids.append(int(pid[a]))
        P.append(pos)
        V.append(vel)
        present.append(inside)
    n_t = times.shape[0]
    if not ids:
        z = np.zeros((n_t, 0, 2))
        return Motion(times, np.zeros(0, np.int64), z, z.copy(), np.zeros((n_t, 0), bool))
    return Motion(times, np.array(ids, np.int64), np.stack(P, axis=1), np.stack(V, axis=1),
                  np.stack(present, axis=1))
