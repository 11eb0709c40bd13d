"""The ``crowdscan`` click group and what every command shares: errors, config, progress.

The commands parse their options, build the effective configuration
(:func:`load_config`: the ``--config`` file, then the flags), call one
function of :mod:`crowdscan.app` and print its summary.  Library imports are
inside the commands, so that ``crowdscan --help`` starts fast.
"""

from __future__ import annotations

import contextlib
import functools
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import click

from crowdscan import __version__
from crowdscan.errors import CrowdscanError

if TYPE_CHECKING:
    from crowdscan.app.common import Progress
    from crowdscan.config import Config

F = TypeVar("F", bound=Callable[..., Any])


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="crowdscan")
def main() -> None:
    """Detect, count and track people in crowds from 2-D laser range scanners."""


def fail(message: str) -> None:
    """Print one line ``crowdscan: error: …`` on stderr and exit with code 2."""
    click.echo(f"crowdscan: error: {message}", err=True)
    sys.exit(2)


def handle_errors(func: F) -> F:
    """Map :class:`CrowdscanError` (and a few OS errors) to a one-line message, exit 2.

    Apply below ``@main.command()`` on every command.
    """

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except CrowdscanError as err:
            fail(str(err).splitlines()[0] if str(err) else type(err).__name__)
        except KeyboardInterrupt:
            fail("interrupted")
        except (BrokenPipeError, MemoryError) as err:
            fail(f"{type(err).__name__}: {err}")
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

    ``disable``: default when stderr is not a terminal.
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, TaskID, TextColumn, TimeElapsedColumn
    from rich.progress import Progress as Bar

    console = Console(stderr=True)
    with Bar(TextColumn("{task.description:<16}"), BarColumn(), MofNCompleteColumn(),
             TimeElapsedColumn(), console=console, transient=transient,
             disable=not console.is_terminal if disable is None else disable) as bar:
        tasks: dict[str, TaskID] = {}

        def update(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=total or None)
            if total:
                bar.update(tasks[stage], completed=done, total=total)

        yield update
