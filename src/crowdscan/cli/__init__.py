"""The ``crowdscan`` command line: the only module that prints or exits.

Each command lives in its own module here and registers itself on :data:`main`
when imported; add new command modules to the import list below.
"""

from crowdscan.cli.base import main

# command modules (each registers itself on `main`)
from crowdscan.cli import info  # noqa: E402,F401  isort: skip
from crowdscan.cli import foreground  # noqa: E402,F401  isort: skip
from crowdscan.cli import register  # noqa: E402,F401  isort: skip
from crowdscan.cli import export  # noqa: E402,F401  isort: skip
from crowdscan.cli import plot  # noqa: E402,F401  isort: skip
from crowdscan.cli import demo  # noqa: E402,F401  isort: skip
from crowdscan.cli import simulate  # noqa: E402,F401  isort: skip
from crowdscan.cli import detect  # noqa: E402,F401  isort: skip
from crowdscan.cli import count  # noqa: E402,F401  isort: skip
from crowdscan.cli import track  # noqa: E402,F401  isort: skip


__all__ = ["main"]
