"""Run every ``benchmarks/bench_*.py`` and print one JSON object with all their numbers.

Each benchmark module defines ``run() -> dict``; a module that fails is reported
under ``"errors"`` and the others still run.  Usage: ``make bench`` or
``python benchmarks/run_all.py [NAME ...]`` to run only some (``io``, ``legs`` …).
"""

from __future__ import annotations

import importlib.util
import json
import platform
import sys
import time
import traceback
from pathlib import Path


def main(argv: list[str]) -> int:
    here = Path(__file__).resolve().parent
    wanted = set(argv)
    results: dict[str, object] = {}
    errors: dict[str, str] = {}
    for path in sorted(here.glob("bench_*.py")):
        name = path.stem.removeprefix("bench_")
        if wanted and name not in wanted:
            continue
        print(f"running {path.name} …", file=sys.stderr, flush=True)
        start = time.perf_counter()
        try:
            spec = importlib.util.spec_from_file_location(path.stem, path)
            assert spec is not None and spec.loader is not None
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            results[name] = module.run()
        except Exception as err:  # report and go on: one broken bench must not hide the rest
            errors[name] = f"{type(err).__name__}: {err}"
            traceback.print_exc(file=sys.stderr)
        print(f"  {path.name}: {time.perf_counter() - start:.1f} s", file=sys.stderr, flush=True)
    out = {
        "machine": {"python": platform.python_version(), "processor": platform.machine(),
                    "system": platform.system()},
        "benchmarks": results,
    }
    if errors:
        out["errors"] = errors
    print(json.dumps(out, indent=2, default=str))
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
