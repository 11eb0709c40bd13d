"""``zones.toml``: every mistake is one ConfigError line naming the file, table and key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from crowdscan.analytics.zones import (
    ZoneSet,
    crossing_edges,
    load_zones,
    points_in_polygon,
    zones_from_dict,
)
from crowdscan.errors import ConfigError, InputError
from crowdscan.tomlio import dumps_toml

SQUARE = [[0, 0], [2, 0], [2, 2], [0, 2]]
LINE = {"name": "gate", "a": [0, 0], "b": [0, 1]}


def test_round_trip_through_toml(tmp_path: Path) -> None:
    data = {"floor": {"points": [[-1, -1], [5, -1], [5, 5], [-1, 5]]},
            "analysis": {"bin": 30.0, "cell": 0.25},
            "zone": [{"name": "a", "points": SQUARE}], "line": [LINE]}
    zs = zones_from_dict(data, "z.toml")
    (tmp_path / "z.toml").write_text(dumps_toml(zs.to_dict()))
    back = load_zones(tmp_path / "z.toml")
    assert back.to_dict() == zs.to_dict()
    assert back.params.bin == 30.0 and back.params.hysteresis == 0.2
    assert back.zones[0].area == 4.0 and back.lines[0].length == 1.0
    assert back.with_params(bin=10.0, cell=None).params.bin == 10.0


@pytest.mark.parametrize(("data", "message"), [
    ({"zone": [{"name": "a", "points": SQUARE}], "lines": []}, "unknown key 'lines'"),
    ({"zone": [{"name": "a", "points": SQUARE, "colour": "red"}]},
     "[[zone]] 0: unknown key 'colour'"),
    ({"zone": [{"points": SQUARE}]}, "[[zone]] 0: missing key 'name'"),
    ({"line": [{"name": "g", "a": [0, 0]}]}, "[[line]] 0: missing key 'b'"),
    ({"zone": [{"name": "bow", "points": [[0, 0], [2, 2], [2, 0], [0, 2]]}]},
     "[[zone]] 0 (bow): points: the polygon intersects itself (edge 0–1 meets edge 2–3)"),
    ({"zone": [{"name": "flat", "points": [[0, 0], [1, 0], [2, 0]]}]}, "zero area"),
    ({"zone": [{"name": "two", "points": [[0, 0], [1, 0]]}]}, "at least 3 points"),
    ({"zone": [{"name": "rep", "points": [[0, 0], [1, 0], [1, 0], [0, 1]]}]},
     "vertex 1 [1.0, 0.0] is repeated"),
    ({"zone": [{"name": "nan", "points": [[0, 0], [1, float("nan")], [0, 1]]}]},
     "must be finite"),
    ({"zone": [{"name": "s", "points": [[0, 0], ["1", 0], [0, 1]]}]},
     "expected a point [x, y] of two numbers"),
    ({"line": [{"name": "dot", "a": [1, 1], "b": [1, 1]}]},
     "[[line]] 0 (dot): a = b = [1.0, 1.0]: the line has zero length"),
    ({"line": [LINE, LINE]}, "[[line]] 1: name 'gate' appears twice"),
    ({"line": [{**LINE, "name": "a,b"}]}, "must not contain a comma"),
    ({"line": [{**LINE, "name": ""}]}, "expected a non-empty string"),
    ({"analysis": {"bin": 0}, "line": [LINE]}, "[analysis] bin = 0.0 must be > 0 s"),
    ({"analysis": {"bins": 5}, "line": [LINE]}, "[analysis] unknown key 'bins'"),
    ({"analysis": {}}, "no [[zone]] and no [[line]]"),
    ({"floor": {"points": SQUARE},
      "zone": [{"name": "out", "points": [[1, 1], [3, 1], [3, 1.5]]}]},
     "[[zone]] 0 (out): vertex 1 [3.0, 1.0] is outside the [floor]"),
])
def test_bad_zones_are_one_line_errors(data: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError) as err:
        zones_from_dict(data, "z.toml")
    text = str(err.value)
    assert text.startswith("z.toml: ") and "\n" not in text
    assert message in text, text


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_zones(tmp_path / "none.toml")
    (tmp_path / "bad.toml").write_text("[[zone]\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_zones(tmp_path / "bad.toml")


def test_a_zone_on_the_floor_edge_is_on_the_floor() -> None:
    zs = zones_from_dict({"floor": {"points": SQUARE},
                          "zone": [{"name": "edge", "points": [[0, 0], [2, 0], [1, 1]]}]})
    assert isinstance(zs, ZoneSet) and zs.zones[0].name == "edge"


def test_concave_polygon_and_crossing_edges() -> None:
    # an L-shape is simple; its notch is outside
    ell = np.array([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]], float)
    assert crossing_edges(ell) is None
    pts = np.array([[0.5, 0.5], [2, 0.5], [2, 2], [0.5, 2.5], [-0.1, 1]])
    assert points_in_polygon(pts, ell).tolist() == [True, True, False, True, False]
    # two edges touching at a vertex (a figure eight through one point)
    eight = np.array([[0, 0], [2, 2], [4, 0], [4, 4], [2, 2], [0, 4]], float)
    assert crossing_edges(eight) is not None


@given(st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10)), min_size=1, max_size=50),
       st.floats(0.1, 5), st.floats(0.1, 5), st.floats(-5, 5), st.floats(-5, 5))
def test_point_in_rectangle_agrees_with_the_box_test(pts: list[tuple[float, float]], w: float,
                                                     h: float, x0: float, y0: float) -> None:
    xy = np.array(pts)
    rect = np.array([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]])
    inside = points_in_polygon(xy, rect)
    strict = ((xy[:, 0] > x0) & (xy[:, 0] < x0 + w) & (xy[:, 1] > y0) & (xy[:, 1] < y0 + h))
    outside = ((xy[:, 0] < x0) | (xy[:, 0] > x0 + w) | (xy[:, 1] < y0) | (xy[:, 1] > y0 + h))
    assert not (inside & outside).any()
    assert inside[strict].all()
