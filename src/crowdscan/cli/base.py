"""The ``crowdscan`` click group and the error boundary every command shares."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any, TypeVar

import click

from crowdscan import __version__
from crowdscan.errors import CrowdscanError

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
