"""Default zones and lines for the simulator's presets (what the demo analyses).

Every vertical line runs north → south, so *forward* is eastward (+x);
every horizontal line west → east, so *forward* is northward (+y).

``hall`` (30 × 30 m, [C]'s set-up)
    lines ``x=0``, ``x=-7.5`` (vertical, across the floor), ``y=0``,
    ``y=7.5`` (horizontal); zones ``centre`` (−5…5)², ``west``
    (−15…−5 × −5…5), ``east`` (5…15 × −5…5), ``north`` (−5…5 × 5…15).
``lab`` (8 × 6 m, [R]'s room, door at (4, 6))
    lines ``middle`` (x = 4, forward east) and ``door`` (y = 5.2 from
    x = 3 to 5, forward towards the door); zones ``door`` (3…5 × 4.5…6),
    ``desk`` (5.4…8 × 0…2.2), ``centre`` (2.5…5.5 × 1.5…4.5), ``shelf``
    (0…1.5 × 2.8…5.2).
``corridor`` (20 × 3 m)
    lines ``west`` (x = −5), ``middle`` (x = 0), ``east`` (x = 5), each
    across the corridor; zones ``west end`` (x −10…−6), ``middle``
    (x −2…2), ``east end`` (x 6…10).
any other floor (``crowd``, a scene file)
    the two centre lines ``x=c``, ``y=c``; the four quadrants as zones
    ``south-west``, ``south-east``, ``north-east``, ``north-west``.

Each has the preset's floor as ``[floor]`` and the default ``[analysis]``.
"""

from __future__ import annotations

from typing import Any

from crowdscan.analytics.zones import ZoneSet, zones_from_dict

Box = tuple[float, float, float, float]


def _rect(x0: float, x1: float, y0: float, y1: float) -> list[list[float]]:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def _vertical(name: str, x: float, y0: float, y1: float) -> dict[str, Any]:
    return {"name": name, "a": [x, y1], "b": [x, y0]}


def _horizontal(name: str, y: float, x0: float, x1: float) -> dict[str, Any]:
    return {"name": name, "a": [x0, y], "b": [x1, y]}


def _layout(preset: str, floor: Box) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The preset's ``[[zone]]`` and ``[[line]]`` tables."""
    xmin, xmax, ymin, ymax = floor
    if preset == "hall":
        return ([{"name": "centre", "points": _rect(-5, 5, -5, 5)},
                 {"name": "west", "points": _rect(-15, -5, -5, 5)},
                 {"name": "east", "points": _rect(5, 15, -5, 5)},
                 {"name": "north", "points": _rect(-5, 5, 5, 15)}],
                [_vertical("x=0", 0.0, ymin, ymax), _vertical("x=-7.5", -7.5, ymin, ymax),
                 _horizontal("y=0", 0.0, xmin, xmax), _horizontal("y=7.5", 7.5, xmin, xmax)])
    if preset == "lab":
        return ([{"name": "door", "points": _rect(3, 5, 4.5, 6)},
                 {"name": "desk", "points": _rect(5.4, 8, 0, 2.2)},
                 {"name": "centre", "points": _rect(2.5, 5.5, 1.5, 4.5)},
                 {"name": "shelf", "points": _rect(0, 1.5, 2.8, 5.2)}],
                [_vertical("middle", 4.0, ymin, ymax), _horizontal("door", 5.2, 3.0, 5.0)])
    if preset == "corridor":
        return ([{"name": "west end", "points": _rect(xmin, -6, ymin, ymax)},
                 {"name": "middle", "points": _rect(-2, 2, ymin, ymax)},
                 {"name": "east end", "points": _rect(6, xmax, ymin, ymax)}],
                [_vertical(n, x, ymin, ymax) for n, x in (("west", -5.0), ("middle", 0.0),
                                                         ("east", 5.0))])
    cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
    return ([{"name": "south-west", "points": _rect(xmin, cx, ymin, cy)},
             {"name": "south-east", "points": _rect(cx, xmax, ymin, cy)},
             {"name": "north-east", "points": _rect(cx, xmax, cy, ymax)},
             {"name": "north-west", "points": _rect(xmin, cx, cy, ymax)}],
            [_vertical(f"x={cx:g}", cx, ymin, ymax), _horizontal(f"y={cy:g}", cy, xmin, xmax)])


def preset_zones(preset: str, floor: Box) -> ZoneSet:
    """The default zones of ``preset`` on ``floor = (xmin, xmax, ymin, ymax)`` (see above)."""
    zones, lines = _layout(preset, floor)
    xmin, xmax, ymin, ymax = floor
    return zones_from_dict({"floor": {"points": _rect(xmin, xmax, ymin, ymax)},
                            "zone": zones, "line": lines}, f"preset {preset}")
