"""Run every ``benchmarks/bench_*.py`` and print one JSON object with all their numbers.

Each benchmark module defines ``run() -> dict``; a module that fails is reported
under ``"errors"`` and the others still run.  Usage: ``make bench`` or
``python benchmarks/run_all.py [NAME ...]`` to run only some (``io``, ``legs`` …).

Every module runs in a fresh process of its own: timed code in one process
after the others had run was measurably slower (the legs pipeline on
``hall`` 2.14 against 1.95–1.97 ms per frame run alone), and a benchmark
must not depend on which ran before it.
"""

from __future__ import annotations

import importlib.util
import json
import platform
import subprocess
import sys
import time
from pathlib import Path


def run_module(path: Path) -> None:
    """Import one benchmark module, call its ``run()`` and print the JSON (the worker)."""
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    print(json.dumps(module.run(), default=str))


def main(argv: list[str]) -> int:
    if argv[:1] == ["--worker"]:
        run_module(Path(argv[1]))
        return 0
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
        done = subprocess.run([sys.executable, __file__, "--worker", str(path)],
                              capture_output=True, text=True, check=False)
        sys.stderr.write(done.stderr)
        if done.returncode == 0:
            results[name] = json.loads(done.stdout)
        else:  # report and go on: one broken bench must not hide the rest
            last = done.stderr.strip().splitlines()[-1:] or [f"exit status {done.returncode}"]
            errors[name] = last[0]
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
