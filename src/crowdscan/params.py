"""Frozen parameter dataclasses ↔ TOML tables, with validation.

Every stage declares a frozen ``…Params`` dataclass next to its code.  This
module turns a TOML table into such a dataclass (unknown key or wrong type →
:class:`ConfigError` naming the key) and back into a plain dict for writing the
effective configuration beside every result.

A field whose type is itself a parameter dataclass is a nested table
(``[tracker.initiation]`` for ``TrackerParams.initiation``).  A dataclass may
list keys that have moved to another table in a class attribute ``MOVED``
(``{"old_key": "new.table"}``): such a key is rejected with a message that
names its new place.  Keys an earlier version had and this one dropped may be
listed in ``REMOVED`` (``{"old_key": "why it went"}``): rejected with that
reason.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from crowdscan.errors import ConfigError

P = TypeVar("P")


def _accepts(annotation: Any, value: Any) -> bool:
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return any(_accepts(arg, value) for arg in typing.get_args(annotation))
    if annotation is type(None):
        return value is None
    if origin is typing.Literal:
        return value in typing.get_args(annotation)
    if annotation is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if annotation is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if annotation is bool:
        return isinstance(value, bool)
    if annotation is str:
        return isinstance(value, str)
    if origin is tuple:
        args = typing.get_args(annotation)
        if not isinstance(value, list | tuple):
            return False
        if len(args) == 2 and args[1] is Ellipsis:
            return all(_accepts(args[0], v) for v in value)
        return len(args) == len(value) and all(
            _accepts(a, v) for a, v in zip(args, value, strict=True)
        )
    return True


def params_from_dict(cls: type[P], table: Mapping[str, Any], section: str = "") -> P:
    """Build the frozen dataclass ``cls`` from a TOML table.

    Parameters
    ----------
    cls
        A frozen dataclass type whose fields have defaults.
    table
        The TOML table (missing keys take the defaults).
    section
        Name of the table, for error messages (e.g. ``"tracker"``).

    Raises
    ------
    ConfigError
        For an unknown, moved or removed key, a value of the wrong type, or
        a value the dataclass's own ``__post_init__`` refuses.
    """
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls} is not a dataclass")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    prefix = f"[{section}] " if section else ""
    moved: Mapping[str, str] = getattr(cls, "MOVED", {})
    removed: Mapping[str, str] = getattr(cls, "REMOVED", {})
    kwargs: dict[str, Any] = {}
    for key, value in table.items():
        if key not in fields:
            if key in moved:
                raise ConfigError(f"{prefix}{key} has moved: set it in [{moved[key]}]")
            if key in removed:
                raise ConfigError(f"{prefix}{key} was removed: {removed[key]}")
            known = ", ".join(sorted(fields))
            raise ConfigError(f"{prefix}unknown key {key!r} (known: {known})")
        if _is_params_class(hints[key]):
            if not isinstance(value, Mapping):
                raise ConfigError(f"{prefix}{key} must be a table [{section}.{key}]")
            kwargs[key] = params_from_dict(hints[key], value,
                                           f"{section}.{key}" if section else key)
            continue
        if not _accepts(hints[key], value):
            raise ConfigError(
                f"{prefix}{key} = {value!r}: expected {getattr(hints[key], '__name__', hints[key])}"
            )
        if typing.get_origin(hints[key]) is tuple and isinstance(value, list):
            value = tuple(value)
        if hints[key] is float and isinstance(value, int):
            value = float(value)
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except ConfigError as err:
        raise ConfigError(f"{prefix}{err}") from err
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{prefix}{err}") from err


def _is_params_class(annotation: Any) -> bool:
    return isinstance(annotation, type) and dataclasses.is_dataclass(annotation)


def params_to_dict(params: object) -> dict[str, Any]:
    """The fields of a parameter dataclass as a TOML-writable dict."""
    if not dataclasses.is_dataclass(params) or isinstance(params, type):
        raise TypeError(f"{params!r} is not a dataclass instance")
    out: dict[str, Any] = {}
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            out[f.name] = params_to_dict(value)
        elif isinstance(value, tuple):
            out[f.name] = list(value)
        elif value is not None:
            out[f.name] = value
    return out


def check(condition: bool, message: str) -> None:
    """Raise :class:`ConfigError` with ``message`` unless ``condition`` holds.

    For use in ``__post_init__`` of parameter dataclasses, e.g.
    ``check(0 <= self.c <= 1, f"c = {self.c} must be in [0, 1]")``.
    """
    if not condition:
        raise ConfigError(message)


def positive(params: object, *names: str) -> None:
    """Refuse (:class:`ConfigError`) a field of ``params`` that is not finite and > 0."""
    for name in names:
        value = getattr(params, name)
        check(math.isfinite(value) and value > 0, f"{name} = {value} must be > 0")


def non_negative(params: object, *names: str) -> None:
    """Refuse a field of ``params`` that is not finite and >= 0."""
    for name in names:
        value = getattr(params, name)
        check(math.isfinite(value) and value >= 0, f"{name} = {value} must be >= 0")
