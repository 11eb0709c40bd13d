"""``benchmarks/count_comparison.py`` for the tests ([R] Table 1 on a simulation).

``benchmarks/`` is no package; the module is loaded from its file, as
``tests/tracking`` loads ``bench_rbmcdaf.py``.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "count_comparison.py"
_SPEC = importlib.util.spec_from_file_location("count_comparison", _PATH)
assert _SPEC is not None and _SPEC.loader is not None
count_comparison = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(count_comparison)

compare_on_simulation = count_comparison.compare_on_simulation
