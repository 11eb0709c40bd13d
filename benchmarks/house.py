"""The house rules that keep the code readable, measured on ``src/crowdscan``.

- no module over :data:`MAX_MODULE_LINES` lines;
- no function (or method) over :data:`MAX_FUNCTION_LINES` lines, from its
  ``def`` (decorators excluded) to its last line, docstring included;
- no import cycle among crowdscan's modules (module-level imports, including
  those under ``if TYPE_CHECKING:``);
- no function-level import, except of the optional heavy dependencies
  (:data:`LAZY_OK`) and inside the command-line layer (``crowdscan.cli``),
  whose start-up time they keep short.

Run ``python benchmarks/house.py`` for the report (JSON on stdout, the
offences on stderr, exit 1 if any); ``tests/core/test_house.py`` asserts it.
"""

from __future__ import annotations

import ast
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

MAX_MODULE_LINES = 800
MAX_FUNCTION_LINES = 80
LAZY_OK = ("matplotlib", "PIL", "motmetrics", "pandas", "stonesoup", "dask", "distributed",
           "pyarrow", "trackeval", "sklearn", "zenoh", "foxglove", "websockets")
"""Top-level packages that may be imported inside a function (optional or heavy)."""
LAZY_LAYERS = ("crowdscan.cli",)
"""Packages whose modules may import anything inside a function (start-up time)."""

ROOT = Path(__file__).resolve().parents[1] / "src"


@dataclass
class Report:
    """What :func:`measure` found."""

    modules: dict[str, int] = field(default_factory=dict)
    long_modules: list[str] = field(default_factory=list)
    long_functions: list[str] = field(default_factory=list)
    cycles: list[list[str]] = field(default_factory=list)
    lazy_imports: list[str] = field(default_factory=list)

    @property
    def offences(self) -> list[str]:
        """Every broken rule, one line each."""
        return ([f"module over {MAX_MODULE_LINES} lines: {m}" for m in self.long_modules]
                + [f"function over {MAX_FUNCTION_LINES} lines: {f}"
                   for f in self.long_functions]
                + [f"import cycle: {' -> '.join([*c, c[0]])}" for c in self.cycles]
                + [f"function-level import: {i}" for i in self.lazy_imports])


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, *([node.module] if node.module else [])])


def _imports(tree: ast.Module, module: str, is_package: bool, known: set[str]
             ) -> set[str]:
    """The crowdscan modules ``tree`` imports at module level."""
    out: set[str] = set()
    # module level: the body, and the bodies of module-level if/try blocks
    stack: list[ast.stmt] = list(tree.body)
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If | ast.Try):
            stack.extend(node.body)
            stack.extend(getattr(node, "orelse", []))
            for handler in getattr(node, "handlers", []):
                stack.extend(handler.body)
            stack.extend(getattr(node, "finalbody", []))
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name in known)
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(node, module, is_package)
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if sub in known:
                    out.add(sub)
                elif target in known:
                    out.add(target)
    out.discard(module)
    return out


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _function_findings(tree: ast.Module, module: str, rel: str, report: Report) -> None:
    lazy_ok_module = any(module == p or module.startswith(p + ".") for p in LAZY_LAYERS)

    def walk(node: ast.AST, qual: str, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                name = f"{qual}.{child.name}" if qual else child.name
                length = (child.end_lineno or child.lineno) - child.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    report.long_functions.append(f"{rel}:{child.lineno} {name} ({length})")
                walk(child, name, True)
            elif isinstance(child, ast.ClassDef):
                walk(child, f"{qual}.{child.name}" if qual else child.name, in_function)
            else:
                if in_function and not lazy_ok_module and isinstance(
                        child, ast.Import | ast.ImportFrom):
                    names = ([a.name for a in child.names] if isinstance(child, ast.Import)
                             else [child.module or ""])
                    if child.__class__ is ast.ImportFrom and child.level:
                        names = ["crowdscan"]
                    if not all(n.split(".")[0] in LAZY_OK for n in names):
                        report.lazy_imports.append(f"{rel}:{child.lineno} {qual}: "
                                                   f"{', '.join(names)}")
                walk(child, qual, in_function)

    walk(tree, "", False)


def measure(root: Path = ROOT) -> Report:
    """Measure every module under ``root/crowdscan``."""
    files = sorted((root / "crowdscan").rglob("*.py"))
    names = {_module_name(f, root): f for f in files}
    known = set(names)
    report = Report()
    graph: dict[str, set[str]] = {}
    for module, path in names.items():
        text = path.read_text(encoding="utf-8")
        rel = str(path.relative_to(root.parent))
        n_lines = len(text.splitlines())
        report.modules[module] = n_lines
        if n_lines > MAX_MODULE_LINES:
            report.long_modules.append(f"{rel} ({n_lines})")
        tree = ast.parse(text, filename=str(path))
        graph[module] = _imports(tree, module, path.name == "__init__.py", known)
        _function_findings(tree, module, rel, report)
    report.cycles = _cycles(graph)
    return report


def main() -> int:
    """Print the report as JSON; the offences on stderr; exit 1 if any."""
    r = measure()
    summary = {
        "modules": len(r.modules),
        "lines": sum(r.modules.values()),
        "largest_module": max(r.modules.items(), key=lambda kv: kv[1]),
        "long_modules": len(r.long_modules),
        "long_functions": len(r.long_functions),
        "cycles": len(r.cycles),
        "lazy_imports": len(r.lazy_imports),
    }
    print(json.dumps(summary, indent=2))
    for line in r.offences:
        print(line, file=sys.stderr)
    return 1 if r.offences else 0


if __name__ == "__main__":
    sys.exit(main())
