"""TOML dumps → loads round trips; params_from_dict errors; atomic writes."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Literal

import pytest
from hypothesis import given
from hypothesis import strategies as st

from crowdscan.errors import ConfigError, InputError
from crowdscan.io.atomic import atomic_open, atomic_write, ensure_dir
from crowdscan.params import check, params_from_dict, params_to_dict
from crowdscan.tomlio import dumps_toml, load_toml

keys = st.sampled_from(["a", "b_c", "gate", "x", "y", "yaw", "topic"])
scalars = st.one_of(
    st.booleans(), st.integers(-(2**63), 2**63 - 1),
    st.floats(allow_nan=False), st.text(max_size=10))
values = st.one_of(scalars, st.lists(st.integers(-100, 100), max_size=3),
                   st.lists(st.floats(allow_nan=False, allow_infinity=False), max_size=3))
tables = st.dictionaries(keys, values, max_size=4)
# distinct key namespaces for scalars, tables and arrays of tables
docs = st.builds(
    lambda top, sections, arr: {**top, **sections, **({"scanner": arr} if arr else {})},
    tables, st.dictionaries(st.sampled_from(["frames", "tracker"]), tables, max_size=2),
    st.lists(tables.filter(bool), max_size=3))


@given(docs)
def test_dumps_loads_round_trip(doc: dict[str, object]) -> None:
    assert tomllib.loads(dumps_toml(doc)) == doc


def test_dumps_special_floats_and_escapes() -> None:
    doc = {"a": math.inf, "b": -math.inf, "s": 'quote " back \\ nl \n', "t": True}
    back = tomllib.loads(dumps_toml(doc))
    assert back["a"] == math.inf and back["b"] == -math.inf and back["s"] == doc["s"]
    assert math.isnan(tomllib.loads(dumps_toml({"n": math.nan}))["n"])
    with pytest.raises(TypeError, match="cannot write object"):
        dumps_toml({"x": object()})


def test_load_toml_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_toml(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("x = = 1\n")
    with pytest.raises(ConfigError, match=r"bad\.toml: not valid TOML"):
        load_toml(bad)


@dataclass(frozen=True)
class DemoParams:
    """A stage's parameters, for the tests."""

    gate: float = 3.0
    steps: int = 5
    mode: Literal["legs", "bodies"] = "legs"
    name: str | None = None
    sizes: tuple[float, ...] = (1.0,)
    enabled: bool = True

    def __post_init__(self) -> None:
        check(self.gate > 0, f"gate = {self.gate}: must be > 0")


def test_params_from_dict_round_trip() -> None:
    p = params_from_dict(DemoParams, {"gate": 2, "steps": 7, "mode": "bodies",
                                      "sizes": [0.5, 2.0], "enabled": False}, "demo")
    assert p == DemoParams(2.0, 7, "bodies", None, (0.5, 2.0), False)
    assert isinstance(p.gate, float)
    assert params_from_dict(DemoParams, params_to_dict(p)) == p
    assert tomllib.loads(dumps_toml({"demo": params_to_dict(p)}))["demo"] == params_to_dict(p)


@pytest.mark.parametrize(("table", "match"), [
    ({"gates": 1.0}, r"\[demo\] unknown key 'gates' \(known: enabled, gate, mode"),
    ({"gate": "3"}, r"\[demo\] gate = '3': expected float"),
    ({"steps": 1.5}, r"\[demo\] steps = 1\.5: expected int"),
    ({"steps": True}, r"\[demo\] steps = True: expected int"),
    ({"enabled": 1}, r"\[demo\] enabled = 1: expected bool"),
    ({"mode": "feet"}, r"\[demo\] mode = 'feet'"),
    ({"sizes": [1.0, "x"]}, r"\[demo\] sizes = \[1\.0, 'x'\]"),
    ({"gate": -1.0}, r"\[demo\] gate = -1\.0: must be > 0"),
])
def test_params_from_dict_errors(table: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        params_from_dict(DemoParams, table, "demo")


def test_params_helpers_reject_non_dataclasses() -> None:
    with pytest.raises(TypeError):
        params_from_dict(dict, {})
    with pytest.raises(TypeError):
        params_to_dict(DemoParams)


def test_atomic_write_and_failure(tmp_path: Path) -> None:
    target = tmp_path / "deep" / "out.txt"
    atomic_write(target, "hello\n")
    assert target.read_text() == "hello\n"
    atomic_write(target, b"bytes")
    assert target.read_bytes() == b"bytes"
    with pytest.raises(ValueError, match="stop"), atomic_open(target) as handle:
        handle.write("partial")
        raise ValueError("stop")
    assert target.read_bytes() == b"bytes"
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.txt"]


def test_ensure_dir_errors(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(InputError, match="cannot create output folder"):
        ensure_dir(f / "sub")


@dataclass(frozen=True)
class _Inner:
    radius: float = 0.5

    def __post_init__(self) -> None:
        check(self.radius > 0, f"radius = {self.radius}: must be > 0")


@dataclass(frozen=True)
class _Outer:
    MOVED: ClassVar[dict[str, str]] = {"radius": "outer.inner"}
    REMOVED: ClassVar[dict[str, str]] = {"speed": "the rate says it all"}

    rate: float = 1.0
    inner: _Inner = field(default_factory=_Inner)


def test_nested_params_tables_round_trip() -> None:
    p = params_from_dict(_Outer, {"rate": 2, "inner": {"radius": 0.25}}, "outer")
    assert p == _Outer(2.0, _Inner(0.25))
    assert params_to_dict(p) == {"rate": 2.0, "inner": {"radius": 0.25}}
    assert params_from_dict(_Outer, params_to_dict(p), "outer") == p
    assert params_from_dict(_Outer, {}, "outer") == _Outer()


@pytest.mark.parametrize(("table", "match"), [
    ({"radius": 0.2}, r"^\[outer\] radius has moved: set it in \[outer\.inner\]$"),
    ({"speed": 0.2}, r"^\[outer\] speed was removed: the rate says it all$"),
    ({"inner": 0.2}, r"^\[outer\] inner must be a table \[outer\.inner\]$"),
    ({"inner": {"radius": -1.0}}, r"^\[outer\.inner\] radius = -1\.0: must be > 0$"),
    ({"inner": {"r": 1.0}}, r"^\[outer\.inner\] unknown key 'r' \(known: radius\)$"),
])
def test_nested_params_errors(table: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        params_from_dict(_Outer, table, "outer")
