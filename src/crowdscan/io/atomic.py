"""Outputs are written completely or not at all: temp file in the same folder, then rename."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from crowdscan.errors import InputError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# mkstemp creates 0600 files; results should get the permissions any new file gets
_FILE_MODE = 0o666 & ~_umask()


def ensure_dir(path: str | os.PathLike[str]) -> Path:
    """Create the output folder ``path`` (and parents); unwritable → :class:`InputError`."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"{p}: cannot create output folder: {err.strerror}") from err
    if not os.access(p, os.W_OK):
        raise InputError(f"{p}: output folder is not writable")
    return p


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO[str]]:
    """Open a temp file beside ``path`` for writing; rename it over ``path`` on success.

    On any exception the temp file is removed and ``path`` is left untouched.
    """
    target = Path(path)
    ensure_dir(target.parent if str(target.parent) else ".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as err:
        raise InputError(f"{target}: cannot write: {err.strerror}") from err
    try:
        with os.fdopen(fd, mode, newline="" if "b" not in mode else None) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write(path: str | os.PathLike[str], data: str | bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path, "wb" if isinstance(data, bytes) else "w") as handle:
        handle.write(data)  # type: ignore[arg-type]


def atomic_replace(tmp: str | os.PathLike[str], target: str | os.PathLike[str]) -> None:
    """Move a finished temp file or folder over ``target`` (for writers that need a path)."""
    try:
        os.replace(tmp, target)
    except OSError as err:
        raise InputError(f"{target}: cannot write: {err.strerror}") from err
