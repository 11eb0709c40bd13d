"""A social-force crowd: goals, mutual avoidance, walls, groups, people who stop.

The model is Helbing & Molnár's social force (Phys. Rev. E 51, 4282, 1995)
with the body-contact term and parameter values of Helbing, Farkas & Vicsek
(Nature 407, 487, 2000), plus the group cohesion of Moussaïd et al.
(PLoS ONE 5, e10047, 2010) simplified to "keep your slot beside the group
centre", which makes groups walk — and stand — side by side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from crowdscan.errors import ConfigError
from crowdscan.params import check
from crowdscan.simulation.motion import Motion, resample
from crowdscan.simulation.scene import PeopleParams, Scene
from crowdscan.types import BoolArray, FloatArray, IntArray

ROAM, TO_DOOR, OUT_DOOR, AWAY, ENTER = range(5)


@dataclass(frozen=True)
class SocialForceParams:
    """Parameters of the crowd model (accelerations in m/s², i.e. forces per 80 kg).

    Parameters
    ----------
    dt : float
        Integration step, s.
    tau : float
        Relaxation time towards the desired velocity (HFV 2000: 0.5 s).
    radius : float
        Body radius used for spacing (HFV 2000: 0.25–0.35 m).
    social_a, social_b : float
        Strength and range of the exponential repulsion between people
        (Helbing & Molnár 1995: V⁰ = 2.1 m²/s², σ = 0.3 m).
    anisotropy : float
        λ: weight of people behind you (HFV-style, Moussaïd 2009 uses 0.35… 0.5).
    group_weight : float
        Repulsion between members of one group, relative to strangers.
    wall_a, wall_b : float
        Repulsion from walls and floor edges.
    contact_k : float
        Body compression stiffness per unit mass, s⁻² (HFV 2000: 1.2·10⁵ kg/s²,
        i.e. 1500 s⁻² for 80 kg; softened to 400 so that the explicit step
        ``dt`` stays well inside stability, ``√k · dt ≈ 1``).
    cutoff : float
        People further apart than this do not interact, m.
    slot_gain : float
        Gain pulling a group member towards its slot beside the group centre, 1/s.
    slot_spacing : float
        Centre-to-centre distance of neighbours in a group (shoulder to shoulder).
    max_speed_factor : float
        Speed cap as a multiple of the desired speed (HFV 2000: 1.3).
    goal_radius : float
        A goal is reached within this distance.
    margin : float
        Goals and starting points keep this clearance from walls and obstacles.
    """

    dt: float = 0.05
    tau: float = 0.5
    radius: float = 0.25
    social_a: float = 2.1
    social_b: float = 0.3
    anisotropy: float = 0.35
    group_weight: float = 0.25
    wall_a: float = 5.0
    wall_b: float = 0.2
    contact_k: float = 400.0
    cutoff: float = 3.0
    slot_gain: float = 2.0
    slot_spacing: float = 0.6
    max_speed_factor: float = 1.3
    goal_radius: float = 0.6
    margin: float = 0.45

    def __post_init__(self) -> None:
        for name in ("dt", "tau", "radius", "social_b", "wall_b", "cutoff", "slot_spacing",
                     "goal_radius", "margin"):
            value = getattr(self, name)
            check(value > 0, f"social force: {name} = {value} must be > 0")
        for name in ("social_a", "wall_a", "contact_k", "slot_gain", "group_weight"):
            value = getattr(self, name)
            check(value >= 0, f"social force: {name} = {value} must be >= 0")
        check(0.0 <= self.anisotropy <= 1.0,
              f"social force: anisotropy = {self.anisotropy} must be in [0, 1]")
        check(self.max_speed_factor >= 1.0,
              f"social force: max_speed_factor = {self.max_speed_factor} must be >= 1")


def _sample_free(scene: Scene, n: int, rng: np.random.Generator, margin: float) -> FloatArray:
    """``n`` uniformly random obstacle-free floor points (may be fewer if none fit)."""
    f = scene.floor
    out: list[FloatArray] = []
    have = 0
    for _ in range(50):
        cand = np.column_stack((rng.uniform(f.xmin + margin, f.xmax - margin, 4 * n + 16),
                                rng.uniform(f.ymin + margin, f.ymax - margin, 4 * n + 16)))
        cand = cand[scene.obstacle_free(cand, margin)]
        out.append(cand)
        have += cand.shape[0]
        if have >= n:
            break
    pts = np.vstack(out) if out else np.zeros((0, 2))
    return pts[:n]


def _place(scene: Scene, group: IntArray, rng: np.random.Generator,
           params: SocialForceParams) -> FloatArray:
    """Non-overlapping start positions; group members next to each other."""
    n = group.shape[0]
    sep = 2 * params.radius + 0.05
    placed = np.zeros((0, 2))
    pos = np.zeros((n, 2))
    cand = _sample_free(scene, 40 * n + 100, rng, params.margin)
    ci = 0
    i = 0
    while i < n:
        members = np.flatnonzero(group == group[i])
        size = members.shape[0]
        ok = False
        while ci < cand.shape[0]:
            c = cand[ci]
            ci += 1
            ang = rng.uniform(0, 2 * np.pi)
            offs = (np.arange(size) - (size - 1) / 2) * params.slot_spacing
            spots = c + offs[:, None] * np.array([math.cos(ang), math.sin(ang)])
            if not (scene.floor.contains(spots).all()
                    and scene.obstacle_free(spots, params.margin).all()):
                continue
            if placed.shape[0]:
                d = np.hypot(spots[:, None, 0] - placed[None, :, 0],
                             spots[:, None, 1] - placed[None, :, 1])
                if d.min() < sep:
                    continue
            pos[members] = spots
            placed = np.vstack((placed, spots))
            ok = True
            break
        if not ok:
            raise ConfigError(
                f"people: count = {n} does not fit on the floor of scene {scene.name!r} "
                f"(placed {i} with {sep:.2f} m spacing)")
        i += size
    return pos


def assign_groups(n: int, fraction: float, rng: np.random.Generator) -> IntArray:
    """Group index per person: a share ``fraction`` of people in groups of 2–3."""
    group = np.full(n, -1, np.int64)
    gid = 0
    i = 0
    in_groups = round(n * fraction)
    while i < in_groups and n - i >= 2:
        size = min(int(rng.choice([2, 2, 3])), in_groups - i if in_groups - i >= 2 else 2, n - i)
        group[i:i + size] = gid
        gid += 1
        i += size
    rest = group < 0
    group[rest] = gid + np.arange(int(rest.sum()))
    return group


def _goals(scene: Scene, people: PeopleParams, n: int, rng: np.random.Generator,
           margin: float, side: FloatArray | None) -> FloatArray:
    if people.goals == "ends":
        f = scene.floor
        assert side is not None
        x = np.where(side > 0, f.xmax - 0.3, f.xmin + 0.3)
        y = rng.uniform(f.ymin + margin, f.ymax - margin, n)
        return np.column_stack((x, y))
    pts = _sample_free(scene, n, rng, margin)
    if pts.shape[0] < n:
        raise ConfigError(f"scene {scene.name!r}: no free floor for goals")
    return pts


def crowd_motion(scene: Scene, times: FloatArray, rng: np.random.Generator,
                 params: SocialForceParams | None = None) -> Motion:
    """Simulate ``scene.people.count`` people and sample them at ``times``.

    Parameters
    ----------
    scene : Scene
    times : (T,) ndarray
        Where to sample the result (e.g. every scan stamp), seconds ≥ 0.
    rng : numpy.random.Generator
    params : SocialForceParams, optional

    Returns
    -------
    Motion
        Without doors everybody is present all the time (the floor's edges
        act as walls); with doors, people who left are absent until they
        walk in again (present = on the floor).

    Notes
    -----
    Per person ``i`` (Helbing & Molnár 1995 eq. 1–5; HFV 2000 eq. 1–2):
    ``a_i = (v⁰_i e_i − v_i)/τ + Σ_j w(φ_ij) A e^{(2r − d_ij)/B} n_ij
    + k max(2r − d_ij, 0) n_ij + Σ_W (A_W e^{(r − d_iW)/B_W} + k max(r − d_iW, 0)) n_iW``
    with ``w(φ) = λ + (1 − λ)(1 + cos φ)/2``.  Group members aim at a slot
    ``c_g + s_i n_g`` beside the group centre ``c_g`` (``n_g`` ⟂ the group's
    heading), in the spirit of Moussaïd et al. 2010.  Semi-implicit Euler at
    ``dt``; the states are then resampled at ``times`` by a cubic spline.
    """
    p = params or SocialForceParams()
    n = scene.people.count
    t_end = float(times[-1]) if times.size else 0.0
    steps = max(math.ceil(t_end / p.dt) + 1, 2)
    t_grid: FloatArray = np.arange(steps, dtype=np.float64) * p.dt
    if n == 0:
        empty = np.zeros((times.shape[0], 0, 2))
        return Motion(times, np.zeros(0, np.int64), empty, empty.copy(),
                      np.zeros((times.shape[0], 0), bool))
    crowd = _Crowd(scene, rng, p)
    out = np.zeros((steps, n, 2))
    away_log = np.zeros((steps, n), bool)
    for k in range(steps):
        t = k * p.dt
        out[k] = crowd.pos
        away_log[k] = (crowd.g_mode == AWAY)[crowd.group]
        if k == steps - 1:
            break
        crowd.step(t, rng)
    P, V = resample(t_grid, out, times)
    step = np.clip(np.round(times / p.dt).astype(np.int64), 0, steps - 1)
    present = ~away_log[step] & scene.floor.contains(P)
    V = np.where(away_log[step][..., None], 0.0, V)
    return Motion(times, np.arange(1, n + 1, dtype=np.int64), P, V, present)


class _Crowd:
    """The state of the social-force crowd: people, their groups and the groups' plans.

    Per person ``pos``, ``vel``; per group (``g_``) its goal, heading, the
    time it stands until, its door state (``g_mode``: roam → to the door
    (inside, then outside) → away → in again) and door.  Made with the
    random draws in the order :func:`crowd_motion` has always made them.
    """

    def __init__(self, scene: Scene, rng: np.random.Generator, p: SocialForceParams) -> None:
        people = scene.people
        n = people.count
        self.scene, self.people, self.p = scene, people, p
        self.group = group = assign_groups(n, people.group_fraction, rng)
        self.n_groups = n_groups = int(group.max()) + 1
        self.pos = _place(scene, group, rng, p)
        # slot offsets: members spread across the group's heading, shoulder to shoulder
        self.size = np.bincount(group, minlength=n_groups)
        rank = np.zeros(n)
        for g in range(n_groups):
            m = np.flatnonzero(group == g)
            rank[m] = np.arange(m.shape[0]) - (m.shape[0] - 1) / 2
        self.slot = rank * p.slot_spacing
        g_speed = np.clip(rng.normal(people.speed_mean, people.speed_sd, n_groups), 0.6, 1.8)
        self.v0 = g_speed[group]
        self.side = rng.choice([-1.0, 1.0], n_groups) if people.goals == "ends" else None
        self.g_goal = _goals(scene, people, n_groups, rng, p.margin, self.side)
        self.g_stand_until = np.full(n_groups, -1.0)      # > t: the group is standing
        self.g_heading = rng.uniform(-np.pi, np.pi, n_groups)
        self.g_mode = np.full(n_groups, ROAM, np.int64)
        self.g_away_until = np.full(n_groups, -np.inf)
        self.g_door = np.zeros(n_groups, np.int64)
        self.doors = doors = np.array(people.doors, np.float64).reshape(-1, 2)
        self.outward = _outward(scene, doors)
        self.door_in, self.door_out = doors - 0.7 * self.outward, doors + 1.0 * self.outward
        self.vel = np.zeros((n, 2))
        f = scene.floor
        edges = np.array([[f.xmin, f.ymin, f.xmax, f.ymin], [f.xmax, f.ymin, f.xmax, f.ymax],
                          [f.xmax, f.ymax, f.xmin, f.ymax], [f.xmin, f.ymax, f.xmin, f.ymin]])
        # without doors the floor's edges are walls; with doors the scene's walls must
        # enclose it
        self.walls = scene.segments() if doors.size else np.vstack((scene.segments(), edges))
        self.circles = scene.circles()
        if people.stand_at_start > 0:
            # drawn after everything else: without it the random stream is as it always was
            standing = rng.random(n_groups) < people.stand_at_start
            self.g_stand_until[standing] = rng.uniform(people.stand_min, people.stand_max,
                                                       int(standing.sum()))

    def step(self, t: float, rng: np.random.Generator) -> None:
        """One semi-implicit Euler step of ``dt`` from time ``t``."""
        group, n_groups, pos = self.group, self.n_groups, self.pos
        counts = self.size.astype(np.float64)
        centre = np.column_stack((np.bincount(group, pos[:, 0], n_groups),
                                  np.bincount(group, pos[:, 1], n_groups))) / counts[:, None]
        self._plan(t, centre, rng)
        acc, walking, active = self._driving(t, centre)
        self._repulsion(acc, active)
        vel = np.where(active[:, None], self.vel + acc * self.p.dt, 0.0)
        vmax = np.where(walking, self.p.max_speed_factor * self.v0, 0.5)
        sp = np.hypot(vel[:, 0], vel[:, 1])
        vel *= np.minimum(1.0, vmax / np.maximum(sp, 1e-9))[:, None]
        self.vel = vel
        self.pos = self.pos + vel * self.p.dt
        if not self.doors.size:
            # nobody leaves the floor through its edges (numerical safety only)
            f = self.scene.floor
            self.pos[:, 0] = np.clip(self.pos[:, 0], f.xmin + 0.05, f.xmax - 0.05)
            self.pos[:, 1] = np.clip(self.pos[:, 1], f.ymin + 0.05, f.ymax - 0.05)

    def _plan(self, t: float, centre: FloatArray, rng: np.random.Generator) -> None:
        """Goal bookkeeping per group: back from outside, arrivals (stand, leave, new goal)."""
        p, size, g_mode = self.p, self.size, self.g_mode
        away_g = g_mode == AWAY
        # back from outside: walk in through the door
        back = away_g & (self.g_away_until <= t)
        if back.any():
            g_mode[back] = ENTER
            self.g_goal[back] = self.door_in[self.g_door[back]]
            self.g_stand_until[back] = -1.0
        to_goal = self.g_goal - centre
        dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
        walking = (self.g_stand_until <= t) & (g_mode != AWAY)
        arrived = walking & (dist < p.goal_radius + 0.3 * (size - 1))
        if self.doors.size:
            # a group is through a door only when all its members are
            fl, pos, group = self.scene.floor, self.pos, self.group
            deep = ((pos[:, 0] > fl.xmin + 0.3) & (pos[:, 0] < fl.xmax - 0.3)
                    & (pos[:, 1] > fl.ymin + 0.3) & (pos[:, 1] < fl.ymax - 0.3))
            n_in = np.bincount(group, deep.astype(np.float64), self.n_groups)
            n_out = np.bincount(group, (~fl.contains(pos)).astype(np.float64), self.n_groups)
            arrived &= np.where(g_mode == ENTER, n_in == size,
                                np.where(g_mode == OUT_DOOR, n_out == size, True))
        if arrived.any():
            self._arrive(t, arrived, rng)

    def _arrive(self, t: float, arrived: BoolArray, rng: np.random.Generator) -> None:
        """The groups that reached their goal: roamers stand, leave or pick a new goal;
        groups at a door go through it, out of sight, or in."""
        p, people, size, g_mode = self.p, self.people, self.size, self.g_mode
        idx = np.flatnonzero(arrived & (g_mode == ROAM))
        leave = rng.random(idx.shape[0]) < people.leave_probability
        if leave.any() and people.min_present > 0:
            # keep at least min_present people in the room
            staying = int(size[(g_mode == ROAM) | (g_mode == ENTER)].sum())
            for j in np.flatnonzero(leave).tolist():
                if staying - size[idx[j]] < people.min_present:
                    leave[j] = False
                else:
                    staying -= int(size[idx[j]])
        go = idx[leave]
        if go.size:
            g_mode[go] = TO_DOOR
            self.g_door[go] = rng.integers(0, self.doors.shape[0], go.size)
            self.g_goal[go] = self.door_in[self.g_door[go]]
        idx = idx[~leave]
        stand = rng.random(idx.shape[0]) < people.stand_probability
        self.g_stand_until[idx[stand]] = t + rng.uniform(people.stand_min, people.stand_max,
                                                         int(stand.sum()))
        side = self.side
        if people.goals == "ends" and side is not None:
            side[idx] = -side[idx]
            self.g_goal[idx] = _goals(self.scene, people, idx.shape[0], rng, p.margin, side[idx])
        else:
            self.g_goal[idx] = _goals(self.scene, people, idx.shape[0], rng, p.margin, None)
        through = np.flatnonzero(arrived & (g_mode == TO_DOOR))
        g_mode[through] = OUT_DOOR
        self.g_goal[through] = self.door_out[self.g_door[through]]
        gone = np.flatnonzero(arrived & (g_mode == OUT_DOOR) & ~np.isin(
            np.arange(self.n_groups), through))
        if gone.size:
            g_mode[gone] = AWAY
            self.g_away_until[gone] = t + rng.uniform(people.away_min, people.away_max,
                                                      gone.size)
            for g in gone.tolist():
                # parked side by side beyond the door, a little apart
                m = self.group == g
                door = self.g_door[g]
                perp = np.array([-self.outward[door, 1], self.outward[door, 0]])
                self.pos[m] = (self.door_out[door] + self.slot[m, None] * perp
                               + rng.normal(0.0, 0.03, (int(m.sum()), 2)))
                self.vel[m] = 0.0
        inside = np.flatnonzero(arrived & (g_mode == ENTER))
        if inside.size:
            g_mode[inside] = ROAM
            self.g_goal[inside] = _goals(self.scene, people, inside.shape[0], rng, p.margin,
                                         None if side is None else side[inside])

    def _driving(self, t: float, centre: FloatArray
                 ) -> tuple[FloatArray, BoolArray, BoolArray]:
        """Each person's relaxation towards the desired velocity (goal, group slot), and
        who walks and who is on the floor."""
        p, group, pos, g_mode = self.p, self.group, self.pos, self.g_mode
        to_goal = self.g_goal - centre
        away_g = g_mode == AWAY
        walking = (self.g_stand_until <= t) & ~away_g
        self.g_heading = np.where(walking, np.arctan2(to_goal[:, 1], to_goal[:, 0]),
                                  self.g_heading)
        e_g = np.column_stack((np.cos(self.g_heading), np.sin(self.g_heading)))
        n_g = np.column_stack((-e_g[:, 1], e_g[:, 0]))
        target = centre[group] + self.slot[:, None] * n_g[group]
        # side by side while roaming or standing; single file through doors
        formation = (self.size[group] > 1) & (g_mode[group] == ROAM)
        corr = p.slot_gain * (target - pos) * formation[:, None]
        corr_norm = np.hypot(corr[:, 0], corr[:, 1])
        corr *= np.minimum(1.0, 0.8 * self.v0 / np.maximum(corr_norm, 1e-9))[:, None]
        w = walking[group]
        active = ~away_g[group]
        # through a door everybody steers at the waypoint themselves (single file)
        own = self.g_goal[group] - pos
        own /= np.maximum(np.hypot(own[:, 0], own[:, 1]), 1e-9)[:, None]
        e_des = np.where((g_mode[group] == ROAM)[:, None], e_g[group], own)
        v_des = np.where(w[:, None], self.v0[:, None] * e_des, 0.0) + corr
        acc = (v_des - self.vel) / p.tau
        self._e_g = e_g
        return acc, w, active

    def _repulsion(self, acc: FloatArray, active: BoolArray) -> None:
        """Add (in place) the people's, walls' and pillars' repulsion and contact forces."""
        p, pos, vel, group = self.p, self.pos, self.vel, self.group
        n = pos.shape[0]
        # people: exponential social repulsion (anisotropic) + body contact, over the
        # pairs closer than the cutoff only (a k-d tree finds them)
        speed = np.hypot(vel[:, 0], vel[:, 1])
        e_i = np.where((speed > 0.05)[:, None], vel / np.maximum(speed, 1e-9)[:, None],
                       self._e_g[group])
        pairs = cKDTree(pos).query_pairs(p.cutoff, output_type="ndarray")
        if pairs.shape[0]:
            pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
            pairs = pairs[active[pairs[:, 0]] & active[pairs[:, 1]]]
            I = np.concatenate((pairs[:, 0], pairs[:, 1]))
            J = np.concatenate((pairs[:, 1], pairs[:, 0]))
            dx = pos[I] - pos[J]                                   # i − j
            d = np.maximum(np.hypot(dx[:, 0], dx[:, 1]), 1e-9)
            nij = dx / d[:, None]
            cosphi = -(nij * e_i[I]).sum(axis=1)
            weight = p.anisotropy + (1 - p.anisotropy) * (1 + cosphi) / 2
            strength = np.where(group[I] == group[J], p.group_weight, 1.0) * p.social_a
            mag = strength * weight * np.exp((2 * p.radius - d) / p.social_b)
            mag += p.contact_k * np.maximum(2 * p.radius - d, 0.0)
            acc[:, 0] += np.bincount(I, mag * nij[:, 0], n)
            acc[:, 1] += np.bincount(I, mag * nij[:, 1], n)
        # walls, furniture edges and floor edges; pillars as circles
        walls, circles = self.walls, self.circles
        if walls.shape[0]:
            a, b = walls[:, :2], walls[:, 2:]
            ab = b - a
            u = np.clip(((pos[:, None, :] - a[None]) * ab[None]).sum(axis=2)
                        / np.maximum((ab * ab).sum(axis=1), 1e-12), 0.0, 1.0)
            rel = pos[:, None, :] - (a[None] + u[..., None] * ab[None])
            dw = np.maximum(np.hypot(rel[..., 0], rel[..., 1]), 1e-6)
            mw = p.wall_a * np.exp((p.radius - dw) / p.wall_b) + p.contact_k * np.maximum(
                p.radius - dw, 0.0)
            acc += ((mw / dw)[..., None] * rel).sum(axis=1)
        if circles.shape[0]:
            rel = pos[:, None, :] - circles[None, :, :2]
            dc = np.maximum(np.hypot(rel[..., 0], rel[..., 1]), 1e-6)
            gap = dc - circles[None, :, 2]
            mc = p.wall_a * np.exp((p.radius - gap) / p.wall_b) + p.contact_k * np.maximum(
                p.radius - gap, 0.0)
            acc += ((mc / dc)[..., None] * rel).sum(axis=1)


def _outward(scene: Scene, doors: FloatArray) -> FloatArray:
    """(D, 2) unit normal of the floor edge nearest each door, pointing out of the floor."""
    f = scene.floor
    normals = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
    if doors.size == 0:
        return np.zeros((0, 2))
    gaps = np.column_stack((np.abs(doors[:, 0] - f.xmin), np.abs(doors[:, 0] - f.xmax),
                            np.abs(doors[:, 1] - f.ymin), np.abs(doors[:, 1] - f.ymax)))
    out: FloatArray = normals[np.argmin(gaps, axis=1)]
    return out
