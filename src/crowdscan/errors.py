"""The error hierarchy: one root, two kinds, one-line messages that say where.

Every message names what is wrong and where: the file, the topic, the scan index
and the offending value, as far as they are known.  :func:`where` builds the
location prefix so that every module formats it the same way.
"""

from __future__ import annotations

from os import PathLike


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
