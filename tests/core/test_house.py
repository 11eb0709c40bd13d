"""The house rules hold: no module over 800 lines, no function over 80, no import cycle,
no function-level import but the allowed heavy ones (``benchmarks/house.py``)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

HOUSE = Path(__file__).resolve().parents[2] / "benchmarks" / "house.py"


def _house() -> ModuleType:
    spec = importlib.util.spec_from_file_location("house", HOUSE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    # (registered first: its dataclasses look their module up)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_house_rules_hold() -> None:
    report = _house().measure()
    assert report.modules, "no module measured"
    assert report.offences == []


def test_house_finds_what_it_forbids(tmp_path: Path) -> None:
    # a package that breaks every rule once: the measure must see each
    house = _house()
    pkg = tmp_path / "crowdscan"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from crowdscan import b\n")
    body = "\n".join(f"    x{i} = {i}" for i in range(house.MAX_FUNCTION_LINES))
    (pkg / "b.py").write_text("from crowdscan.a import *\n\n\ndef long():\n" + body
                              + "\n    import json\n    import matplotlib\n"
                              + "\n" * house.MAX_MODULE_LINES)
    report = house.measure(tmp_path)
    assert report.cycles == [["crowdscan.a", "crowdscan.b"]]
    assert [f.split()[1] for f in report.long_functions] == ["long"]
    assert len(report.long_modules) == 1
    assert len(report.lazy_imports) == 1 and report.lazy_imports[0].endswith("json")

