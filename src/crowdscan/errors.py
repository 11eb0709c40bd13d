"""The error hierarchy: one root, two kinds, one-line messages that say where.

Every message names what is wrong and where: the file, the topic, the scan index
and the offending value, as far as they are known.  :func:`where` builds the
location prefix so that every module formats it the same way.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable, Iterable
from os import PathLike
from pathlib import Path
from typing import Any, TypeVar


class CrowdscanError(Exception):
    """Root of every error crowdscan raises on purpose."""


class InputError(CrowdscanError, ValueError):
    """A recording, a file or a value given to crowdscan is unusable."""


class ConfigError(CrowdscanError, ValueError):
    """A parameter or a configuration file is invalid."""


def where(
    file: str | PathLike[str] | None = None,
    topic: str | None = None,
    index: int | None = None,
    **extra: object,
) -> str:
    """Format a location prefix such as ``"scan.bag: topic /scan: scan 12: "``.

    Parameters
    ----------
    file, topic, index
        Whatever is known of the place; ``None`` parts are left out.
    **extra
        Further ``name=value`` context (e.g. ``beam=3``), appended in order.

    Returns
    -------
    str
        The prefix, ending in ``": "``, or ``""`` when nothing is known.
    """
    parts: list[str] = []
    if file is not None:
        parts.append(str(file))
    if topic is not None:
        parts.append(f"topic {topic}")
    if index is not None:
        parts.append(f"scan {index}")
    parts.extend(f"{key} {value}" for key, value in extra.items())
    return ": ".join(parts) + ": " if parts else ""


F = TypeVar("F", bound=Callable[..., Any])


def located(argument: str) -> Callable[[F], F]:
    """Decorator: a :class:`CrowdscanError` that names no file gets the file ``argument`` names.

    The stages know the scanner (``where(topic=…)``: ``"topic /scan: scan 12: …"``)
    or a parameter (``"window = 0.2 s is shorter than one frame period"``) but
    not the file being processed; the command function does.  An error raised
    inside the decorated call gets ``"<the path in argument>: "`` in front
    unless it already starts with one of the call's path arguments or with an
    existing file's name.
    """

    def wrap(func: F) -> F:
        sig = inspect.signature(func)

        @functools.wraps(func)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            try:
                return func(*args, **kwargs)
            except CrowdscanError as err:
                bound = sig.bind(*args, **kwargs).arguments
                text = str(err)
                if _names_a_file(text, bound.values()):
                    raise
                raise type(err)(f"{bound[argument]}: {text}") from err

        return wrapper  # type: ignore[return-value]

    return wrap


def _names_a_file(text: str, arguments: Iterable[object]) -> bool:
    """Does ``text`` start with a path argument of the call, or with an existing file?"""
    for value in arguments:
        if isinstance(value, str | PathLike) and text.startswith(f"{value}: "):
            return True
    head = text.split(": ", 1)[0]
    try:
        return head != text and Path(head).exists()
    except (OSError, ValueError):
        return False
