"""``zones.toml``: named polygons, directed lines, the floor and the analysis parameters.

Format (also in ``docs/formats.md``)::

    [floor]                      # optional: the floor plan, a simple polygon
    points = [[-10, -1.5], [10, -1.5], [10, 1.5], [-10, 1.5]]

    [analysis]                   # optional: AnalyticsParams (these are the defaults)
    bin = 60.0
    cell = 0.5
    hysteresis = 0.2
    visit_gap = 1.0

    [[zone]]                     # a named simple polygon (≥ 3 vertices, any orientation)
    name = "middle"
    points = [[-2, -1.5], [2, -1.5], [2, 1.5], [-2, 1.5]]

    [[line]]                     # a named directed segment a → b
    name = "gate"
    a = [0.0, 1.5]
    b = [0.0, -1.5]

Coordinates are metres in the results' fixed frame.  *Forward* through a
line is from its right-hand side (looking from ``a`` to ``b``) to its
left-hand side.  Every mistake is one :class:`~crowdscan.errors.ConfigError`
line naming the file, the table and the key: an unknown key, a missing or
mistyped value, a duplicated name, a polygon with fewer than 3 vertices, a
repeated vertex, zero area or crossing edges, a zero-length line, no zone
and no line at all; with a ``[floor]``, a zone with a vertex outside it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from typing import Any

import numpy as np

from crowdscan.errors import ConfigError
from crowdscan.params import check, params_from_dict, params_to_dict
from crowdscan.tomlio import load_toml
from crowdscan.types import BoolArray, FloatArray

_TOP_KEYS = ("floor", "analysis", "zone", "line")
_ZONE_KEYS = ("name", "points")
_LINE_KEYS = ("name", "a", "b")
_FLOOR_KEYS = ("points",)


@dataclass(frozen=True)
class AnalyticsParams:
    """How tracks become counts (the ``[analysis]`` table of ``zones.toml``).

    Parameters
    ----------
    bin : float
        Width of the time bins of crossings and occupancy, seconds (default
        60; ``analyze --bin``).  Bins are aligned to multiples of ``bin`` of
        the recording's clock.
    cell : float
        Side of the density map's square cells, metres (default 0.5;
        ``analyze --cell``).
    hysteresis : float
        A person has crossed a line once they are more than this far on its
        other side, metres (default 0.2): a track wobbling on the line
        (legs-mode velocities wobble with the alternating feet) counts once,
        not once per wobble.  0 counts every sign change through the segment.
    visit_gap : float
        A track that leaves a zone and comes back within this many seconds
        is still on the same visit (default 1.0): one step along the zone's
        edge is not two visits.
    """

    bin: float = 60.0
    cell: float = 0.5
    hysteresis: float = 0.2
    visit_gap: float = 1.0

    def __post_init__(self) -> None:
        check(math.isfinite(self.bin) and self.bin > 0, f"bin = {self.bin} must be > 0 s")
        check(math.isfinite(self.cell) and self.cell > 0, f"cell = {self.cell} must be > 0 m")
        check(math.isfinite(self.hysteresis) and self.hysteresis >= 0,
              f"hysteresis = {self.hysteresis} must be >= 0 m")
        check(math.isfinite(self.visit_gap) and self.visit_gap >= 0,
              f"visit_gap = {self.visit_gap} must be >= 0 s")


def _ro(a: np.ndarray) -> FloatArray:
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Zone:
    """A named simple polygon, ``points`` (V, 2) in the fixed frame."""

    name: str
    points: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", _ro(self.points))

    @property
    def area(self) -> float:
        """Area, m² (shoelace)."""
        return abs(polygon_signed_area(self.points))

    def contains(self, xy: FloatArray) -> BoolArray:
        """(N,) whether each of the (N, 2) points is inside (even-odd rule)."""
        return points_in_polygon(xy, self.points)


@dataclass(frozen=True, eq=False)
class Line:
    """A named directed segment ``a → b``; forward = from its right side to its left."""

    name: str
    a: FloatArray
    b: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _ro(self.a))
        object.__setattr__(self, "b", _ro(self.b))

    @property
    def length(self) -> float:
        """|b − a|, metres."""
        return float(np.hypot(*(self.b - self.a)))


@dataclass(frozen=True, eq=False)
class ZoneSet:
    """What ``zones.toml`` holds: zones, lines, the optional floor and the parameters."""

    zones: tuple[Zone, ...] = ()
    lines: tuple[Line, ...] = ()
    floor: FloatArray | None = None
    params: AnalyticsParams = field(default_factory=AnalyticsParams)

    def __post_init__(self) -> None:
        object.__setattr__(self, "zones", tuple(self.zones))
        object.__setattr__(self, "lines", tuple(self.lines))
        if self.floor is not None:
            object.__setattr__(self, "floor", _ro(self.floor))

    def with_params(self, **changes: Any) -> ZoneSet:
        """A copy with some parameters changed (``None`` values are ignored; validated)."""
        given = {k: v for k, v in changes.items() if v is not None}
        if not given:
            return self
        table = {**params_to_dict(self.params), **given}
        return ZoneSet(self.zones, self.lines, self.floor,
                       params_from_dict(AnalyticsParams, table, "analysis"))

    def to_dict(self) -> dict[str, Any]:
        """The zones file as TOML tables (``zones_from_dict`` reads it back to the same set)."""
        out: dict[str, Any] = {}
        if self.floor is not None:
            out["floor"] = {"points": self.floor.tolist()}
        out["analysis"] = params_to_dict(self.params)
        if self.zones:
            out["zone"] = [{"name": z.name, "points": z.points.tolist()} for z in self.zones]
        if self.lines:
            out["line"] = [{"name": ln.name, "a": ln.a.tolist(), "b": ln.b.tolist()}
                           for ln in self.lines]
        return out


# ---------------------------------------------------------------------------- geometry
def polygon_signed_area(points: FloatArray) -> float:
    """Shoelace area of the closed polygon (positive when counter-clockwise)."""
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def points_in_polygon(xy: FloatArray, polygon: FloatArray) -> BoolArray:
    """(N,) even-odd point-in-polygon test of (N, 2) points, vectorised over the points.

    One pass per edge (a polygon has a few edges, a recording many points):
    a horizontal ray to the right of each point crosses the edge when the
    edge straddles the point's ``y`` and the crossing lies right of its ``x``.
    """
    px, py = xy[:, 0], xy[:, 1]
    inside = np.zeros(px.shape[0], dtype=bool)
    v = np.asarray(polygon, np.float64)
    for (x0, y0), (x1, y1) in zip(v.tolist(), np.roll(v, -1, axis=0).tolist(), strict=True):
        if y0 == y1:
            continue
        straddle = (y0 > py) != (y1 > py)
        x_cross = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
        inside ^= straddle & (px < x_cross)
    return inside


def _orient(p: FloatArray, q: FloatArray, r: FloatArray) -> FloatArray:
    """Sign of the turn p → q → r, broadcast over leading axes."""
    return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                   - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))


def _on_segment(p: FloatArray, q: FloatArray, r: FloatArray) -> BoolArray:
    """Whether r (collinear with p–q) lies within the box of p–q."""
    return ((np.minimum(p[..., 0], q[..., 0]) <= r[..., 0])
            & (r[..., 0] <= np.maximum(p[..., 0], q[..., 0]))
            & (np.minimum(p[..., 1], q[..., 1]) <= r[..., 1])
            & (r[..., 1] <= np.maximum(p[..., 1], q[..., 1])))


def crossing_edges(polygon: FloatArray) -> tuple[int, int] | None:
    """The first pair of non-adjacent edges of the closed polygon that touch or cross, or None.

    All pairs are tested at once (a polygon has few edges): the classic
    orientation test, collinear overlaps and touching vertices included.
    """
    v = np.asarray(polygon, np.float64)
    n = v.shape[0]
    p, q = v, np.roll(v, -1, axis=0)
    i, j = np.triu_indices(n, k=2)
    keep = ~((i == 0) & (j == n - 1))          # the first and last edges share a vertex
    i, j = i[keep], j[keep]
    p1, q1, p2, q2 = p[i], q[i], p[j], q[j]
    o1, o2 = _orient(p1, q1, p2), _orient(p1, q1, q2)
    o3, o4 = _orient(p2, q2, p1), _orient(p2, q2, q1)
    hit = (o1 != o2) & (o3 != o4) & (o1 * o2 <= 0) & (o3 * o4 <= 0)
    hit |= (o1 == 0) & _on_segment(p1, q1, p2)
    hit |= (o2 == 0) & _on_segment(p1, q1, q2)
    hit |= (o3 == 0) & _on_segment(p2, q2, p1)
    hit |= (o4 == 0) & _on_segment(p2, q2, q1)
    k = np.flatnonzero(hit)
    return (int(i[k[0]]), int(j[k[0]])) if k.size else None


# ---------------------------------------------------------------------------- parsing
def _point(value: Any, ctx: str) -> list[float]:
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(c, int | float) and not isinstance(c, bool) for c in value)):
        raise ConfigError(f"{ctx}: expected a point [x, y] of two numbers, got {value!r}")
    if not all(math.isfinite(c) for c in value):
        raise ConfigError(f"{ctx}: {value!r} must be finite")
    return [float(value[0]), float(value[1])]


def _polygon(value: Any, ctx: str) -> FloatArray:
    if not isinstance(value, list) or len(value) < 3:
        raise ConfigError(f"{ctx}: expected a list of at least 3 points [[x, y], …], "
                          f"got {value!r}")
    pts = np.array([_point(p, f"{ctx} vertex {k}") for k, p in enumerate(value)])
    step = np.hypot(*(np.roll(pts, -1, axis=0) - pts).T)
    if (step == 0).any():
        k = int(np.flatnonzero(step == 0)[0])
        raise ConfigError(f"{ctx}: vertex {k} {pts[k].tolist()} is repeated (zero-length edge)")
    crossing = crossing_edges(pts)
    if crossing is not None:
        a, b = crossing
        raise ConfigError(f"{ctx}: the polygon intersects itself (edge {a}–{a + 1} meets "
                          f"edge {b}–{(b + 1) % len(pts)})")
    if polygon_signed_area(pts) == 0:
        raise ConfigError(f"{ctx}: the polygon has zero area")
    return pts


def _keys(entry: Any, known: Sequence[str], required: Sequence[str], ctx: str) -> None:
    if not isinstance(entry, Mapping):
        raise ConfigError(f"{ctx}: expected a table, got {entry!r}")
    for key in entry:
        if key not in known:
            raise ConfigError(f"{ctx}: unknown key {key!r} (known: {', '.join(known)})")
    for key in required:
        if key not in entry:
            raise ConfigError(f"{ctx}: missing key {key!r}")


def _name(entry: Mapping[str, Any], seen: set[str], ctx: str) -> str:
    name = entry["name"]
    if not isinstance(name, str) or not name.strip():
        raise ConfigError(f"{ctx}: name = {name!r}: expected a non-empty string")
    if any(c in name for c in ',"\n\r'):
        raise ConfigError(f"{ctx}: name {name!r} must not contain a comma, quote or newline")
    if name in seen:
        raise ConfigError(f"{ctx}: name {name!r} appears twice")
    seen.add(name)
    return name


def _tables(data: Mapping[str, Any], key: str, src: str) -> list[Any]:
    value = data.get(key, [])
    if not isinstance(value, list):
        raise ConfigError(f"{src}{key}: expected [[{key}]] tables, got {value!r}")
    return value


def zones_from_dict(data: Mapping[str, Any], source: str = "zones") -> ZoneSet:
    """Build and validate a :class:`ZoneSet` from a parsed ``zones.toml`` (module docstring)."""
    src = f"{source}: "
    for key in data:
        if key not in _TOP_KEYS:
            raise ConfigError(f"{src}unknown key {key!r} (known: {', '.join(_TOP_KEYS)})")
    floor = None
    if "floor" in data:
        _keys(data["floor"], _FLOOR_KEYS, _FLOOR_KEYS, f"{src}[floor]")
        floor = _polygon(data["floor"]["points"], f"{src}[floor] points")
    analysis = data.get("analysis", {})
    if not isinstance(analysis, Mapping):
        raise ConfigError(f"{src}[analysis] must be a table")
    try:
        params = params_from_dict(AnalyticsParams, analysis, "analysis")
    except ConfigError as err:
        raise ConfigError(f"{src}{err}") from err
    zones, lines, names = [], [], set[str]()
    for k, entry in enumerate(_tables(data, "zone", src)):
        ctx = f"{src}[[zone]] {k}"
        _keys(entry, _ZONE_KEYS, _ZONE_KEYS, ctx)
        name = _name(entry, names, ctx)
        zone = Zone(name, _polygon(entry["points"], f"{ctx} ({name}): points"))
        if floor is not None:
            out = ~points_in_polygon(zone.points, floor) & ~_on_boundary(zone.points, floor)
            if out.any():
                v = int(np.flatnonzero(out)[0])
                raise ConfigError(f"{ctx} ({name}): vertex {v} {zone.points[v].tolist()} is "
                                  "outside the [floor]")
        zones.append(zone)
    names = set()
    for k, entry in enumerate(_tables(data, "line", src)):
        ctx = f"{src}[[line]] {k}"
        _keys(entry, _LINE_KEYS, _LINE_KEYS, ctx)
        name = _name(entry, names, ctx)
        a, b = _point(entry["a"], f"{ctx} ({name}): a"), _point(entry["b"], f"{ctx} ({name}): b")
        if a == b:
            raise ConfigError(f"{ctx} ({name}): a = b = {a}: the line has zero length")
        lines.append(Line(name, np.array(a), np.array(b)))
    if not zones and not lines:
        raise ConfigError(f"{src}no [[zone]] and no [[line]]: nothing to measure")
    return ZoneSet(tuple(zones), tuple(lines), floor, params)


def _on_boundary(xy: FloatArray, polygon: FloatArray, tol: float = 1e-9) -> BoolArray:
    """(N,) whether each point lies on an edge of the polygon (within ``tol`` metres)."""
    p, q = polygon, np.roll(polygon, -1, axis=0)
    d = q - p
    t = np.clip(np.einsum("nek,ek->ne", xy[:, None, :] - p[None], d)
                / np.einsum("ek,ek->e", d, d), 0.0, 1.0)
    nearest = p[None] + t[..., None] * d[None]
    return np.asarray((np.hypot(*(xy[:, None, :] - nearest).transpose(2, 0, 1)) <= tol)
                      .any(axis=1))


def load_zones(path: str | PathLike[str]) -> ZoneSet:
    """Read and validate ``zones.toml`` (missing → InputError, anything wrong → ConfigError)."""
    return zones_from_dict(load_toml(path), str(path))
