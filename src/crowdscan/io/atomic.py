"""Outputs are written completely or not at all: temp files beside the targets, then renames.

Every output goes to a temp file (or folder) ``.<name>.<pid>.<random>.tmp`` beside
its target and is renamed over it when complete; on any exception (a
:class:`~crowdscan.errors.CrowdscanError`, ``KeyboardInterrupt``, the
exceptions the CLI raises for SIGTERM and SIGHUP) the temp is removed.  A
process killed outright (SIGKILL, a power cut) cannot clean up: the pid in
the name tells the next run whose temp it is, and :func:`sweep_stale` (called
by every write and by :func:`outputs`) removes those of processes that no
longer exist, never a live one's.

One command's outputs form one *transaction* (:func:`outputs`, the
:func:`writes_outputs` decorator of every command function in
:mod:`crowdscan.app`): the writes inside it are renamed into place together
when the whole command succeeds — with SIGINT, SIGTERM and SIGHUP held off
for the renames, so a signal never leaves half a results folder — and on
failure none is, and an output folder the command created is removed again
when it is empty.  A write outside any transaction is renamed when it is
complete.

An ``OSError`` while writing (a full disk, a file-size limit, a vanished
folder) becomes an :class:`~crowdscan.errors.InputError` naming the target:
``<target>: cannot write: No space left on device``.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import inspect
import os
import re
import shutil
import signal
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any, TypeVar

from crowdscan.errors import InputError

F = TypeVar("F", bound=Callable[..., Any])

#: ``.<target name>.<pid>.<random>.tmp`` — a temp file or folder of a run of process ``pid``
TEMP_NAME = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.[a-z0-9_]+\.tmp$")
#: the signals held off while a transaction renames its files into place
HELD_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP")
                     if hasattr(signal, n))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# mkstemp creates 0600 files; results should get the permissions any new file gets
_FILE_MODE = 0o666 & ~_umask()


def temp_prefix(target: Path) -> str:
    """The prefix of this process's temp names for ``target`` (``.<name>.<pid>.``)."""
    return f".{target.name}.{os.getpid()}."


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True   # someone else's process (or unknowable): not ours to judge
    return True


def sweep_stale(folder: str | os.PathLike[str], name: str | None = None) -> list[Path]:
    """Remove the temp files and folders of dead runs in ``folder``.

    Parameters
    ----------
    folder : path-like
    name : str, optional
        Only the temps of this target name (default: every target).

    Returns
    -------
    list of Path
        What was removed.  Temps of live processes (this one included) stay.
    """
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return []
    removed = []
    for p in entries:
        m = TEMP_NAME.match(p.name)
        if m is None or (name is not None and m["name"] != name) or _alive(int(m["pid"])):
            continue
        with contextlib.suppress(OSError):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
            removed.append(p)
    return removed


class _Transaction:
    """The finished temps of one :func:`outputs` block, renamed together at its end."""

    def __init__(self) -> None:
        self.pending: list[tuple[Path, Path]] = []

    def commit(self) -> None:
        with held_signals():
            for tmp, target in self.pending:
                try:
                    os.replace(tmp, target)
                except OSError as err:
                    raise InputError(f"{target}: cannot write: {err.strerror or err}") from err
            self.pending.clear()

    def discard(self) -> None:
        for tmp, _ in self.pending:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self.pending.clear()


_CURRENT: contextvars.ContextVar[_Transaction | None] = contextvars.ContextVar(
    "crowdscan_outputs", default=None)


@contextlib.contextmanager
def held_signals() -> Iterator[None]:
    """Hold off SIGINT, SIGTERM and SIGHUP inside the block (delivered when it ends)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, HELD_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _finish(tmp: Path, target: Path) -> None:
    """A complete temp: rename it now, or at the end of the transaction around us."""
    tx = _CURRENT.get()
    if tx is not None:
        tx.pending.append((tmp, target))
        return
    try:
        os.replace(tmp, target)
    except OSError as err:
        raise InputError(f"{target}: cannot write: {err.strerror or err}") from err


def _missing_ancestor(path: Path) -> Path | None:
    """The outermost of ``path`` and its parents that does not exist (None: it exists)."""
    missing = None
    for p in (path, *path.parents):
        if p.exists():
            break
        missing = p
    return missing


def _remove_if_empty(path: Path, up_to: Path) -> None:
    """``rmdir`` ``path`` and its parents up to ``up_to`` while they are empty."""
    for p in (path, *path.parents):
        try:
            p.rmdir()
        except OSError:
            return
        if p == up_to:
            return


@contextlib.contextmanager
def outputs(folder: str | os.PathLike[str] | None = None) -> Iterator[None]:
    """One command's outputs: renamed into place together when the block succeeds.

    Parameters
    ----------
    folder : path-like, optional
        The command's output folder (or, for a one-file command, the folder
        of its file).  Stale temps of dead runs in it are removed first; a
        folder the block created is removed on failure when it is empty.
    """
    root = Path(folder) if folder is not None else None
    created = _missing_ancestor(root) if root is not None else None
    if root is not None and created is None:
        sweep_stale(root)
    tx = _Transaction()
    token = _CURRENT.set(tx)
    try:
        yield
        tx.commit()
    except BaseException:
        tx.discard()
        if root is not None and created is not None:
            _remove_if_empty(root, created)
        raise
    finally:
        _CURRENT.reset(token)


def writes_outputs(argument: str, *, file: bool = False) -> Callable[[F], F]:
    """Decorator: the call is one :func:`outputs` transaction for its ``argument`` path.

    Parameters
    ----------
    argument : str
        The parameter that names the output folder (or file, with ``file=True``:
        then its folder is the transaction's).
    """

    def wrap(func: F) -> F:
        sig = inspect.signature(func)

        @functools.wraps(func)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            target = Path(sig.bind(*args, **kwargs).arguments[argument])
            folder = target.parent if file else target
            with outputs(folder if str(folder) else "."):
                return func(*args, **kwargs)

        return wrapper  # type: ignore[return-value]

    return wrap


def ensure_dir(path: str | os.PathLike[str]) -> Path:
    """Create the output folder ``path`` (and parents); unwritable → :class:`InputError`."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{p}: cannot create output folder: a file of that name exists")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"{p}: cannot create output folder: {err.strerror}") from err
    if not os.access(p, os.W_OK):
        raise InputError(f"{p}: output folder is not writable")
    return p


class _Guarded:
    """A file being written whose ``OSError`` becomes an :class:`InputError` naming the target."""

    def __init__(self, handle: IO[Any], target: Path) -> None:
        self._handle = handle
        self._target = target

    def write(self, data: Any) -> int:
        try:
            return self._handle.write(data)
        except OSError as err:
            raise _cannot_write(self._target, err) from err

    def __getattr__(self, name: str) -> Any:
        return getattr(self._handle, name)


def _cannot_write(target: Path, err: OSError) -> InputError:
    return InputError(f"{target}: cannot write: {err.strerror or err}")


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO[str]]:
    """Open a temp file beside ``path`` for writing; rename it over ``path`` on success.

    On any exception the temp file is removed and ``path`` is left untouched;
    inside an :func:`outputs` transaction the rename waits for its end.  An
    ``OSError`` writing the file (a full disk) is an :class:`InputError` naming
    ``path``.
    """
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    ensure_dir(folder)
    sweep_stale(folder, target.name)
    try:
        fd, tmp = tempfile.mkstemp(prefix=temp_prefix(target), suffix=".tmp", dir=folder)
    except OSError as err:
        raise _cannot_write(target, err) from err
    handle = os.fdopen(fd, mode, newline="" if "b" not in mode else None)
    finishing = False   # past the caller's block: an OSError now is this file's
    try:
        yield _Guarded(handle, target)  # type: ignore[misc]
        finishing = True
        handle.flush()
        os.fsync(handle.fileno())
        handle.close()
        os.chmod(tmp, _FILE_MODE)
        _finish(Path(tmp), target)
    except BaseException as err:
        with contextlib.suppress(OSError):   # what is still buffered may not fit either
            handle.close()
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if finishing and isinstance(err, OSError):
            raise _cannot_write(target, err) from err
        raise


def atomic_write(path: str | os.PathLike[str], data: str | bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path, "wb" if isinstance(data, bytes) else "w") as handle:
        handle.write(data)  # type: ignore[arg-type]


@contextlib.contextmanager
def atomic_folder(target: str | os.PathLike[str]) -> Iterator[Path]:
    """A temp folder beside ``target`` for writers that need a folder; removed at the end.

    Yields the folder; the block moves its finished file over ``target`` with
    :func:`commit_file`.  Unwritable → :class:`InputError`.
    """
    t = Path(target)
    parent = t.parent if str(t.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        sweep_stale(parent, t.name)
        tmpdir = tempfile.mkdtemp(prefix=temp_prefix(t), suffix=".tmp", dir=parent)
    except OSError as err:
        raise InputError(f"{t}: cannot write: {err.strerror}") from err
    try:
        yield Path(tmpdir)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def commit_file(done: str | os.PathLike[str], target: str | os.PathLike[str]) -> None:
    """Move a finished file (inside an :func:`atomic_folder`) over ``target`` atomically."""
    t = Path(target)
    parent = t.parent if str(t.parent) else Path(".")
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=temp_prefix(t), suffix=".tmp", dir=parent)
        os.close(fd)
        os.replace(done, tmp)
        os.chmod(tmp, _FILE_MODE)
    except OSError as err:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        raise InputError(f"{t}: cannot write: {err.strerror or err}") from err
    _finish(Path(tmp), t)
