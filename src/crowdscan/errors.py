"""The error hierarchy: one root, two kinds, one-line messages that say where.

Every message names what is wrong and where: the file, the topic, the scan index
and the offending value, as far as they are known.  :func:`where` builds the
location prefix so that every module formats it the same way.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from os import PathLike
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
    """Decorator: an :class:`InputError` that names a topic but no file gets the file's name.

    The stages know the scanner (``where(topic=…)``: ``"topic /scan: scan 12: …"``)
    but not the file it was read from; the command function does.  Errors
    raised inside the decorated call whose message starts with ``"topic "``
    get ``"<the path in argument>: "`` in front.
    """

    def wrap(func: F) -> F:
        sig = inspect.signature(func)

        @functools.wraps(func)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            try:
                return func(*args, **kwargs)
            except InputError as err:
                if not str(err).startswith("topic "):
                    raise
                path = sig.bind(*args, **kwargs).arguments[argument]
                raise InputError(f"{path}: {err}") from err

        return wrapper  # type: ignore[return-value]

    return wrap
