"""The ``crowdscan`` click group and what every command shares: errors, config, progress.

The commands parse their options, build the effective configuration
(:func:`load_config`: the ``--config`` file, then the flags), call one
function of :mod:`crowdscan.app` and print its summary.  Library imports are
inside the commands, so that ``crowdscan --help`` starts fast.
"""

from __future__ import annotations

import contextlib
import functools
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any, NoReturn, TypeVar

import click

from crowdscan import __version__
from crowdscan.errors import CrowdscanError

if TYPE_CHECKING:
    from crowdscan.app.common import Progress
    from crowdscan.config import Config

F = TypeVar("F", bound=Callable[..., Any])


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived: unwind like an interrupt (temp files removed), then exit."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


#: the signals that end a command like SIGINT does (message, exit code 128 + signal)
STOP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))


def _on_signal(signum: int, frame: FrameType | None) -> None:
    # the first signal unwinds; more of them while cleaning up would only interrupt that
    for sig in (signal.SIGINT, *STOP_SIGNALS):
        signal.signal(sig, signal.SIG_IGN)
    raise Terminated(signum)


@contextlib.contextmanager
def _stop_signals() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`Terminated` inside the block (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {sig: signal.signal(sig, _on_signal) for sig in STOP_SIGNALS}
    old_int = signal.getsignal(signal.SIGINT)
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        signal.signal(signal.SIGINT, old_int)


def _interrupted(err: BaseException) -> NoReturn:
    """One line for an interrupt or a stop signal; exit 2 (SIGINT) or 128 + the signal."""
    if isinstance(err, Terminated):
        click.echo(f"crowdscan: error: stopped by {signal.Signals(err.signum).name}", err=True)
        sys.exit(128 + err.signum)
    fail("interrupted")


class CrowdscanGroup(click.Group):
    """The ``crowdscan`` group: usage errors in one line; SIGTERM/SIGHUP handled like SIGINT."""

    def main(self, args: Sequence[str] | None = None, prog_name: str | None = None,
             complete_var: str | None = None, standalone_mode: bool = True,
             **extra: Any) -> Any:
        run = functools.partial(super().main, args, prog_name, complete_var, False, **extra)
        if not standalone_mode:
            return run()
        try:
            with _stop_signals():
                code: Any = run()
        except click.exceptions.UsageError as err:
            name = err.ctx.command_path if err.ctx is not None else "crowdscan"
            fail(f"{err.format_message()} (see '{name} --help')")
        except click.ClickException as err:
            fail(err.format_message())
        except click.exceptions.Abort as err:
            _interrupted(err.__cause__ or err.__context__ or err)
        except KeyboardInterrupt as err:
            _interrupted(err)
        sys.exit(code if isinstance(code, int) else 0)


@click.group("crowdscan", cls=CrowdscanGroup,
             context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="crowdscan")
def main() -> None:
    """Detect, count and track people in crowds from 2-D laser range scanners."""


def fail(message: str) -> NoReturn:
    """Print one line ``crowdscan: error: …`` on stderr and exit with code 2."""
    click.echo(f"crowdscan: error: {message}", err=True)
    sys.exit(2)


def os_error_message(err: OSError) -> str:
    """An ``OSError`` that reached the boundary, as one line naming its file."""
    what = err.strerror or str(err) or type(err).__name__
    return f"{err.filename}: {what}" if err.filename is not None else \
        f"{type(err).__name__}: {what}"


def handle_errors(func: F) -> F:
    """Map :class:`CrowdscanError` (and OS errors) to a one-line message, exit 2.

    ``KeyboardInterrupt`` (SIGINT) is one line and exit 2 too; SIGTERM and SIGHUP
    one line and exit 143 / 129 (:class:`Terminated`).  Apply below
    ``@main.command()`` on every command.
    """

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except CrowdscanError as err:
            fail(str(err).splitlines()[0] if str(err) else type(err).__name__)
        except KeyboardInterrupt as err:
            _interrupted(err)
        except (BrokenPipeError, MemoryError) as err:
            fail(f"{type(err).__name__}: {err}")
        except OSError as err:
            fail(os_error_message(err))
        return None

    return wrapper  # type: ignore[return-value]


def load_config(path: Path | None, **pipeline: Any) -> Config:
    """``Config.load(path)`` (defaults without a file), with the ``[pipeline]`` values given.

    ``None`` values are flags the user did not give: the file's (or the
    default) value stays.
    """
    from crowdscan.config import Config

    cfg = Config.load(path) if path is not None else Config()
    changes = {k: v for k, v in pipeline.items() if v is not None}
    return cfg.with_pipeline(**changes) if changes else cfg


@contextlib.contextmanager
def progress_bar(*, transient: bool = True, disable: bool | None = None) -> Iterator[Progress]:
    """A progress bar on stderr, one task per stage; yields a ``progress(stage, done, total)``.

    ``disable``: default (and always) when stderr is not a terminal.  On an
    error the bar is cleared, so the error is the one line left on stderr.
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, TaskID, TextColumn, TimeElapsedColumn
    from rich.progress import Progress as Bar

    console = Console(stderr=True)
    with Bar(TextColumn("{task.description:<16}"), BarColumn(), MofNCompleteColumn(),
             TimeElapsedColumn(), console=console, transient=transient,
             disable=not console.is_terminal or bool(disable)) as bar:
        tasks: dict[str, TaskID] = {}

        def update(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=total or None)
            if total:
                bar.update(tasks[stage], completed=done, total=total)

        try:
            yield update
        except BaseException:
            bar.live.transient = True
            raise
