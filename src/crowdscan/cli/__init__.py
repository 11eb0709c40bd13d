"""The ``crowdscan`` command line: the only module that prints or exits.

Each command lives in its own module here and registers itself on :data:`main`
when imported; add new command modules to the import list below.
"""

from crowdscan.cli.base import main

# command modules (each registers itself on `main`)
from crowdscan.cli import info  # noqa: F401  isort: skip
from crowdscan.cli import foreground  # noqa: F401  isort: skip
from crowdscan.cli import register  # noqa: F401  isort: skip
from crowdscan.cli import export  # noqa: F401  isort: skip
from crowdscan.cli import plot  # noqa: F401  isort: skip
from crowdscan.cli import demo  # noqa: F401  isort: skip
from crowdscan.cli import simulate  # noqa: F401  isort: skip
from crowdscan.cli import detect  # noqa: F401  isort: skip
from crowdscan.cli import count  # noqa: F401  isort: skip
from crowdscan.cli import track  # noqa: F401  isort: skip
from crowdscan.cli import analyze  # noqa: F401  isort: skip
from crowdscan.cli import batch  # noqa: F401  isort: skip
from crowdscan.cli import live  # noqa: F401  isort: skip


__all__ = ["main"]
