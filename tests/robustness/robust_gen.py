"""A self-contained generator of "foreign" recordings for the robustness tests.

Independent of crowdscan's simulator and writer on purpose: a tiny vectorised ray caster
of a rectangular room with people (leg pairs with a stance/swing gait, or torso ellipses)
walking back and forth, written with rosbags' own writers as a ROS1 ``.bag`` or a ROS2 bag
folder (sqlite3 / mcap), with the quirks of real drivers (0.0 or ``range_max`` for no
return, negative ``angle_increment``, leading slashes in frame ids, unsynchronised
scanners, ``/tf_static`` chains, epoch clocks).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOM = (12.0, 10.0)  # the room spans [0, 12] × [0, 10] m in "world"


@dataclass
class Spec:
    """One scanner of the generator."""

    topic: str
    frame_id: str
    n_beams: int
    fov_deg: float
    rate_hz: float
    pose: tuple[float, float, float]  # x, y, yaw in world
    phase_s: float = 0.0
    range_min: float = 0.1
    range_max: float = 30.0
    no_return: float = float("inf")  # what the driver writes for "no return"
    negative: bool = False  # angle_increment < 0 (beams listed clockwise)
    intensities: bool = False
    noise: float = 0.01
    special: bool = False  # sprinkle NaN / -inf / 0 / >= range_max / == range_max values
    clock_offset_s: float = 0.0  # added to its header stamps only (a driver's own clock)
    upside_down: bool = False  # mounted z-down: tf rotation Rz(yaw)·Rx(π), beams clockwise
    gaps: tuple[tuple[float, float], ...] = ()  # (start, end) s without scans (a dropout)


def hokuyo(topic: str, frame: str, pose: tuple[float, float, float], **kw: Any) -> Spec:
    """Hokuyo UTM-30LX style: 1081 beams over 270°, 40 Hz, 0.1–30 m."""
    return Spec(topic, frame, 1081, 270.0, 40.0, pose, range_min=0.1, range_max=30.0, **kw)


def sick_tim(topic: str, frame: str, pose: tuple[float, float, float], **kw: Any) -> Spec:
    """SICK TiM style: 811 beams over 270°, 15 Hz, 0.05–25 m, 0.0 written for no return."""
    kw.setdefault("no_return", 0.0)
    return Spec(topic, frame, 811, 270.0, 15.0, pose, range_min=0.05, range_max=25.0, **kw)


@dataclass
class Person:
    """Walks from ``a`` towards ``b`` and back at ``speed`` (m/s), from ``t0`` on.

    ``loop=True``: walks counter-clockwise around the ellipse centred at ``a`` with
    semi-axes ``b`` instead (smooth turns, no about-face).
    """

    pid: int
    a: tuple[float, float]
    b: tuple[float, float]
    speed: float = 1.2
    t0: float = 0.0
    loop: bool = False


@dataclass
class World:
    """The scene, the people and the scanners of one recording."""

    specs: list[Spec]
    people: list[Person]
    duration: float = 6.0
    mode: str = "legs"  # "legs" (two 6 cm legs) or "bodies" (torso ellipses)
    start_s: float = 0.0  # recording clock at t = 0 (e.g. 1.7e9 for an epoch clock)
    seed: int = 0
    boxes: list[tuple[float, float, float]] = field(
        default_factory=lambda: [(3.0, 7.5, 0.3), (9.0, 2.5, 0.25)])  # pillars x, y, r


def _centre(p: Person, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre and velocity of a person at time ``t`` (ping-pong between a and b)."""
    a, b = np.asarray(p.a), np.asarray(p.b)
    if p.loop:
        # arc-length parameter approximated by the mean radius (speed within ±20 %)
        phi = max(t - p.t0, 0.0) * p.speed / float(np.mean(b))
        pos = a + b * np.array([np.cos(phi), np.sin(phi)])
        tangent = b * np.array([-np.sin(phi), np.cos(phi)])
        return pos, tangent / np.hypot(*tangent) * p.speed
    length = float(np.hypot(*(b - a)))
    s = max(t - p.t0, 0.0) * p.speed
    lap = s % (2 * length)
    u = (b - a) / length
    if lap <= length:
        return a + u * lap, u * p.speed
    return b - u * (lap - length), -u * p.speed


def _beside(cv: tuple[np.ndarray, np.ndarray], lateral: float) -> np.ndarray:
    """The point ``lateral`` metres left of a centre, across its velocity."""
    d = cv[1] / max(float(np.hypot(*cv[1])), 1e-9)
    return cv[0] + np.array([-d[1], d[0]]) * lateral


def feet(p: Person, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Centre, velocity and the two foot centres: a stance foot stays put for one step.

    Step time ``Ts = 0.7 m / v`` (≈ 0.54 s at 1.3 m/s); foot j is planted during every
    other step at the centre's mid-stance position ± 9 cm sideways and swings linearly
    to its next plant in between.
    """
    c, v = _centre(p, t)
    ts = 0.7 / p.speed
    out = []
    for j in (0, 1):
        tt = t - j * ts
        k = np.floor(tt / (2 * ts))
        phase = tt - k * 2 * ts
        plant0 = _centre(p, k * 2 * ts + 0.5 * ts + j * ts)
        plant1 = _centre(p, (k + 1) * 2 * ts + 0.5 * ts + j * ts)
        lateral = 0.09 if j == 0 else -0.09
        if phase < ts:
            out.append(_beside(plant0, lateral))
        else:
            w = (phase - ts) / ts
            out.append((1 - w) * _beside(plant0, lateral) + w * _beside(plant1, lateral))
    return c, v, out[0], out[1]


def _walls() -> np.ndarray:
    w, h = ROOM
    pts = np.array([[0, 0], [w, 0], [w, h], [0, h]], float)
    return np.stack([pts, np.roll(pts, -1, axis=0)], axis=1)  # (4, 2, 2)


def cast(origin: np.ndarray, ang: np.ndarray, circles: np.ndarray,
         ellipses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ranges of beams from ``origin`` at world angles ``ang`` (B,), and the hit id.

    ``circles`` (C, 4): x, y, r, id; ``ellipses`` (E, 6): x, y, a, b, heading, id.
    id −1 = static scene.
    """
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)  # (B, 2)
    best = np.full(ang.shape, np.inf)
    hit = np.full(ang.shape, -1, int)
    seg = _walls()
    p0, e = seg[:, 0], seg[:, 1] - seg[:, 0]  # (W, 2)
    # origin + t d = p0 + s e
    den = d[:, None, 0] * (-e[None, :, 1]) - d[:, None, 1] * (-e[None, :, 0])
    rx, ry = p0[None, :, 0] - origin[0], p0[None, :, 1] - origin[1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rx * (-e[None, :, 1]) - ry * (-e[None, :, 0])) / den
        s = (d[:, None, 0] * ry - d[:, None, 1] * rx) / den
    ok = (t > 1e-6) & (s >= 0) & (s <= 1)
    tw = np.where(ok, t, np.inf).min(axis=1)
    best = np.minimum(best, tw)

    def circ(cx: np.ndarray, cy: np.ndarray, r: np.ndarray) -> np.ndarray:
        ox, oy = origin[0] - cx, origin[1] - cy  # (C,)
        bq = d[:, None, 0] * ox[None] + d[:, None, 1] * oy[None]
        cq = ox ** 2 + oy ** 2 - r ** 2
        disc = bq ** 2 - cq[None]
        with np.errstate(invalid="ignore"):
            tt = -bq - np.sqrt(disc)
        return np.where((disc >= 0) & (tt > 0), tt, np.inf)

    for arr, n in ((circles, 4), (ellipses, 6)):
        if len(arr) == 0:
            continue
        if n == 4:
            tt = circ(arr[:, 0], arr[:, 1], arr[:, 2])
        else:
            # transform into each ellipse's unit-circle frame
            c, s_ = np.cos(-arr[:, 4]), np.sin(-arr[:, 4])
            ox, oy = origin[0] - arr[:, 0], origin[1] - arr[:, 1]
            lox, loy = (c * ox - s_ * oy) / arr[:, 2], (s_ * ox + c * oy) / arr[:, 3]
            ldx = (c[None] * d[:, None, 0] - s_[None] * d[:, None, 1]) / arr[None, :, 2]
            ldy = (s_[None] * d[:, None, 0] + c[None] * d[:, None, 1]) / arr[None, :, 3]
            aq = ldx ** 2 + ldy ** 2
            bq = ldx * lox[None] + ldy * loy[None]
            cq = lox ** 2 + loy ** 2 - 1
            disc = bq ** 2 - aq * cq[None]
            with np.errstate(invalid="ignore"):
                tt = (-bq - np.sqrt(disc)) / aq
            tt = np.where((disc >= 0) & (tt > 0), tt, np.inf)
        j = np.argmin(tt, axis=1)
        tm = tt[np.arange(len(ang)), j]
        closer = tm < best
        best = np.where(closer, tm, best)
        hit = np.where(closer, arr[j, n - 1].astype(int), hit)
    return best, hit


def _quat(yaw: float, flip: bool = False) -> tuple[float, float, float, float]:
    """(x, y, z, w) of Rz(yaw), or of Rz(yaw)·Rx(π) when ``flip``."""
    c, s = float(np.cos(yaw / 2)), float(np.sin(yaw / 2))
    return (c, s, 0.0, 0.0) if flip else (0.0, 0.0, s, c)


@dataclass
class Generated:
    """What :func:`generate` wrote."""

    path: Path
    gt_csv: Path
    scanners_toml: Path
    n_scans: dict[str, int]
    stamps: dict[str, np.ndarray]
    hits_at: list[tuple[float, int, dict[int, int]]]


def generate(world: World, out_dir: Path, fmt: str = "ros1", name: str = "rec",
             tf: str = "chain", frame_change_at: int | None = None,
             compression: str | None = None) -> Generated:
    """Write the recording (``fmt`` ros1 | sqlite3 | mcap), ``gt.csv`` and ``scanners.toml``.

    ``tf``: ``"chain"`` — poses in ``/tf_static`` as world → base_link → laser (base_link
    at (1, 0.5, 0.3), yaw 0.3, so the chain must be composed); ``"flat"`` — world → laser;
    ``"tf"`` — the chain on ``/tf`` every 0.1 s (old ROS1 ``static_transform_publisher``),
    no ``/tf_static``; ``"none"`` — no transforms at all.  ``frame_change_at``: from that
    scan index on, the first scanner's ``header.frame_id`` changes to ``<frame>_moved``.
    """
    rng = np.random.default_rng(world.seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    # every scan: (stamp_s, spec index)
    events: list[tuple[float, int]] = []
    for k, sp in enumerate(world.specs):
        n = int(np.floor((world.duration - sp.phase_s) * sp.rate_hz))
        jitter = rng.normal(0, 2e-4, n)
        times = [sp.phase_s + i / sp.rate_hz + jitter[i] for i in range(n)]
        events += [(t, k) for t in times if not any(g0 <= t < g1 for g0, g1 in sp.gaps)]
    events.sort()
    scans: list[tuple[float, int, np.ndarray, np.ndarray, int]] = []
    counters = [0] * len(world.specs)
    hits_at: list[tuple[float, int, dict[int, int]]] = []
    for t, k in events:
        sp = world.specs[k]
        circles, ellipses = [], []
        for bx, by, br in world.boxes:
            circles.append((bx, by, br, -1))
        for p in world.people:
            if t < p.t0:
                continue
            c, v, lf, rf = feet(p, t)
            if world.mode == "legs":
                circles += [(lf[0], lf[1], 0.06, p.pid), (rf[0], rf[1], 0.06, p.pid)]
            else:
                ellipses.append((c[0], c[1], 0.12, 0.24, float(np.arctan2(v[1], v[0])), p.pid))
        fov = np.radians(sp.fov_deg)
        inc = fov / (sp.n_beams - 1)
        local = -fov / 2 + inc * np.arange(sp.n_beams)
        if sp.negative:
            local = local[::-1]
        ang = sp.pose[2] - local if sp.upside_down else sp.pose[2] + local
        origin = np.array(sp.pose[:2])
        r, hid = cast(origin, ang, np.array(circles, float).reshape(-1, 4),
                      np.array(ellipses, float).reshape(-1, 6))
        r = r + rng.normal(0, sp.noise, r.shape)
        r = np.round(r, 3)
        r[(r >= sp.range_max) | ~np.isfinite(r)] = sp.no_return
        if sp.special:
            idx = rng.choice(sp.n_beams, 40, replace=False)
            r[idx[:8]] = np.nan
            r[idx[8:16]] = -np.inf
            r[idx[16:24]] = np.inf
            r[idx[24:32]] = sp.range_max
            r[idx[32:40]] = sp.range_max + 5.0
        counts = {int(i): int(c) for i, c in zip(*np.unique(hid[hid >= 0], return_counts=True),
                                                     strict=True)}
        hits_at.append((t, k, counts))
        scans.append((t, k, r.astype(np.float32), rng.uniform(0, 1000, sp.n_beams)
                      .astype(np.float32), counters[k]))
        counters[k] += 1
    path = _write(world, out_dir, fmt, name, scans, tf, frame_change_at, compression)
    gt = write_gt(world, out_dir, hits_at)
    toml = out_dir / "scanners.toml"
    toml.write_text('fixed_frame = "world"\n' + "".join(
        f'[[scanner]]\ntopic = "{sp.topic}"\nx = {sp.pose[0]!r}\ny = {sp.pose[1]!r}\n'
        f'yaw = {sp.pose[2]!r}\n' for sp in world.specs))
    stamps = {sp.topic: np.array([t for t, k, *_ in scans if k == i]) + world.start_s
              for i, sp in enumerate(world.specs)}
    return Generated(path, gt, toml, {sp.topic: counters[i] for i, sp in
                                      enumerate(world.specs)}, stamps, hits_at)


def write_gt(world: World, out_dir: Path, hits_at: list[tuple[float, int, dict[int, int]]],
             times: np.ndarray | None = None) -> Path:
    """gt.csv at ``times`` (recording clock, s), default every scan of the fastest scanner.

    ``hits_k`` come from scanner k's latest scan at or before each time; people are
    present from their ``t0`` on.  Pass the reader's frame stamps as ``times`` to get
    the frames ``docs/formats.md`` defines for gt.csv.
    """
    fastest = int(np.argmax([sp.rate_hz for sp in world.specs]))
    if times is None:
        rel = np.array([t for t, k, _ in hits_at if k == fastest])
    else:
        rel = np.asarray(times, float) - world.start_s
    scan_t = np.array([t for t, _, _ in hits_at])
    latest: dict[int, dict[int, int]] = {}
    j = 0
    lines = ["time,person_id,x,y,vx,vy,hits," +
             ",".join(f"hits_{k}" for k in range(len(world.specs))) +
             ",left_x,left_y,right_x,right_y"]
    for t in rel:
        while j < len(hits_at) and scan_t[j] <= t + 1e-6:
            latest[hits_at[j][1]] = hits_at[j][2]
            j += 1
        stamp = world.start_s + float(t)
        for p in sorted(world.people, key=lambda q: q.pid):
            if t < p.t0:
                continue
            c, v, lf, rf = feet(p, float(t))
            hk = [latest.get(i, {}).get(p.pid, 0) for i in range(len(world.specs))]
            lines.append(f"{stamp:.9f},{p.pid},{c[0]:.6f},{c[1]:.6f},{v[0]:.6f},{v[1]:.6f},"
                         f"{sum(hk)}," + ",".join(map(str, hk)) +
                         f",{lf[0]:.6f},{lf[1]:.6f},{rf[0]:.6f},{rf[1]:.6f}")
    path = out_dir / "gt.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def _write(world: World, out_dir: Path, fmt: str, name: str,
           scans: list[tuple[float, int, np.ndarray, np.ndarray, int]], tf: str,
           frame_change_at: int | None, compression: str | None = None) -> Path:
    from rosbags.typesys import Stores, get_typestore

    ros1 = fmt == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if "tf2_msgs/msg/TFMessage" not in store.types:
        from rosbags.typesys import get_types_from_msg

        store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms",
                                          "tf2_msgs/msg/TFMessage"))
    T = store.types

    def ser(msg: Any, typ: str) -> bytes:
        return bytes(store.serialize_ros1(msg, typ) if ros1 else store.serialize_cdr(msg, typ))

    def header(t_s: float, frame: str, seq: int = 0) -> Any:
        ns = round((world.start_s + t_s) * 1e9)
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        if ros1:
            return T["std_msgs/msg/Header"](seq=seq, stamp=stamp, frame_id=frame)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def transform(parent: str, child: str, x: float, y: float, yaw: float,
                  flip: bool = False) -> Any:
        q = _quat(yaw, flip)
        return T["geometry_msgs/msg/TransformStamped"](
            header=header(0.0, parent), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.3),
                rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])))

    tfs = []
    base = (1.0, 0.5, 0.3)  # world → base_link
    tf_chain = tf in ("chain", "tf")
    if tf_chain:
        tfs.append(transform("/world" if ros1 else "world", "base_link", *base))
    for sp in world.specs:
        x, y, yaw = sp.pose
        child = sp.frame_id.lstrip("/")
        if tf_chain:
            c, s = np.cos(-base[2]), np.sin(-base[2])
            dx, dy = x - base[0], y - base[1]
            tfs.append(transform("base_link", child, float(c * dx - s * dy),
                                 float(s * dx + c * dy), yaw - base[2], sp.upside_down))
        else:
            tfs.append(transform("world", child, x, y, yaw, sp.upside_down))
    tf_msg = T["tf2_msgs/msg/TFMessage"](transforms=tfs)

    def scan_msg(t: float, k: int, r: np.ndarray, inten: np.ndarray, i: int) -> Any:
        sp = world.specs[k]
        fov = np.radians(sp.fov_deg)
        inc = fov / (sp.n_beams - 1)
        amin, amax = (-fov / 2, fov / 2) if not sp.negative else (fov / 2, -fov / 2)
        frame = sp.frame_id
        if frame_change_at is not None and k == 0 and i >= frame_change_at:
            frame = frame + "_moved"
        return T["sensor_msgs/msg/LaserScan"](
            header=header(t + sp.clock_offset_s, frame, i), angle_min=amin, angle_max=amax,
            angle_increment=-inc if sp.negative else inc,
            time_increment=1.0 / sp.rate_hz / sp.n_beams * 0.75, scan_time=1.0 / sp.rate_hz,
            range_min=sp.range_min, range_max=sp.range_max, ranges=r,
            intensities=inten if sp.intensities else np.zeros(0, np.float32))

    lt = "sensor_msgs/msg/LaserScan"
    tt = "tf2_msgs/msg/TFMessage"
    t0_ns = round(world.start_s * 1e9) + 1
    if ros1:
        from rosbags.rosbag1 import Writer as Ros1Writer

        path = out_dir / f"{name}.bag"
        w = Ros1Writer(path)
        if compression:
            w.set_compression(getattr(Ros1Writer.CompressionFormat, compression.upper()))
        with w:
            if tf == "tf":
                ctf = w.add_connection("/tf", tt, typestore=store)
                for j in range(int(world.duration * 10)):
                    w.write(ctf, t0_ns + j * 100_000_000, ser(tf_msg, tt))
            elif tf != "none":
                ctf = w.add_connection("/tf_static", tt, typestore=store, latching=1)
                w.write(ctf, t0_ns, ser(tf_msg, tt))
            conns = {sp.topic: w.add_connection(sp.topic, lt, typestore=store)
                     for sp in world.specs}
            for t, k, r, inten, i in scans:
                # receive time: a few ms after the stamp
                w.write(conns[world.specs[k].topic], round((world.start_s + t) * 1e9) +
                        3_000_000, ser(scan_msg(t, k, r, inten, i), lt))
        return path
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Ros2Writer

    path = out_dir / name
    plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
    w2 = Ros2Writer(path, version=9, storage_plugin=plugin)
    if compression:
        from rosbags.rosbag2 import CompressionFormat, CompressionMode

        mode = compression.split("-")[1].upper()
        w2.set_compression(getattr(CompressionMode, mode), CompressionFormat.ZSTD)
    with w2:
        if tf != "none":
            ctf = w2.add_connection("/tf" if tf == "tf" else "/tf_static", tt,
                                    typestore=store)
            for j in range(int(world.duration * 10) if tf == "tf" else 1):
                w2.write(ctf, t0_ns + j * 100_000_000, ser(tf_msg, tt))
        conns = {sp.topic: w2.add_connection(sp.topic, lt, typestore=store)
                 for sp in world.specs}
        for t, k, r, inten, i in scans:
            w2.write(conns[world.specs[k].topic], round((world.start_s + t) * 1e9) +
                     3_000_000, ser(scan_msg(t, k, r, inten, i), lt))
    return path


def standard_people(n: int = 4, speed: float = 1.2) -> list[Person]:
    """People crossing the room on well separated lines, entering after the learning time."""
    lines = [((2.0, 2.0), (10.0, 3.0)), ((2.5, 8.0), (9.5, 6.0)), ((6.0, 1.5), (5.5, 8.5)),
             ((1.5, 5.0), (10.5, 5.2)), ((8.0, 8.5), (3.0, 4.0)), ((10.0, 8.0), (8.5, 1.5))]
    return [Person(i + 1, a, b, speed, t0=0.0) for i, (a, b) in enumerate(lines[:n])]


def gt_at_frames(world: World, gen: Generated) -> Path:
    """Rewrite ``gen.gt_csv`` at the frames crowdscan's reader assembles (gt.csv's frames)."""
    from crowdscan.io.rosbag import open_recording

    rec = open_recording(gen.path)
    try:
        times = np.array([f.stamp_ns for f in rec.frames()], np.int64) / 1e9
    finally:
        rec.close()
    return write_gt(world, gen.gt_csv.parent, gen.hits_at, times)


def loop_people(n: int = 5, speed: float = 1.2) -> list[Person]:
    """People walking smooth loops (ellipses) in the room, in phase-shifted places."""
    loops = [((4.0, 3.5), (2.5, 1.8)), ((8.0, 6.5), (2.8, 2.0)), ((6.0, 5.0), (4.5, 3.5)),
             ((3.5, 7.0), (2.0, 1.5)), ((8.5, 3.0), (2.0, 1.5)), ((6.0, 5.0), (2.0, 2.0))]
    return [Person(i + 1, a, b, speed * (1 + 0.05 * i), t0=0.0, loop=True)
            for i, (a, b) in enumerate(loops[:n])]
