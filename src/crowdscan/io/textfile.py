"""Read a whole input text file, with one-line errors naming it."""

from __future__ import annotations

from os import PathLike
from pathlib import Path

from crowdscan.errors import InputError


def read_bytes(path: str | PathLike[str]) -> bytes:
    """The bytes of a regular file; missing, a folder, a FIFO or unreadable → :class:`InputError`.

    A FIFO (or a device) is refused before it is opened: reading one blocks
    until someone writes to it.
    """
    p = Path(path)
    if p.exists() and not p.is_file():
        kind = "a folder" if p.is_dir() else "a FIFO, socket or device"
        raise InputError(f"{p}: cannot read: not a regular file ({kind})")
    try:
        return p.read_bytes()
    except FileNotFoundError as err:
        raise InputError(f"{p}: no such file") from err
    except OSError as err:
        raise InputError(f"{p}: cannot read: {err.strerror or err}") from err


def read_text(path: str | PathLike[str]) -> str:
    """:func:`read_bytes` decoded as UTF-8 (not UTF-8 → :class:`InputError` naming the byte)."""
    data = read_bytes(path)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError(f"{path}: not a UTF-8 text file (byte {err.start}: {err.reason})") \
            from err
