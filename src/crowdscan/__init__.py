"""crowdscan — detect, count and track people in crowds from 2-D laser range scanners.

The library never prints or exits; :mod:`crowdscan.cli` is the only module that does.
"""

from crowdscan.errors import ConfigError, CrowdscanError, InputError

__version__ = "0.1.0"
__all__ = ["ConfigError", "CrowdscanError", "InputError", "__version__"]
