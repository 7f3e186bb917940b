"""The layout of the package: no import cycle, no module over 600 lines, no function over 80
lines outside the compiled kernels, and what each layer may import (docs/architecture.md)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "src" / "grainflow"

#: Each package and the packages (and top-level modules) of grainflow it may import. A module
#: at the top of the package (``grainflow.grids``, ...) is listed by its own name.
LAYERS: dict[str, set[str]] = {
    "kernels": set(),
    "models": {"kernels", "errors", "grids"},
    "reference": {"kernels", "models", "grids"},
    "scenarios": {"kernels", "models", "errors", "grids", "limits", "readers", "rasters",
                  "units", "playback"},
    "run": {"kernels", "models", "scenarios", "errors", "grids", "limits", "io", "fields",
            "diagnostics", "locks", "readers", "cf", "units", "examples"},
    "viz": {"fields", "io", "errors", "playback"},
    "exporters": {"fields", "units", "io", "errors"},
    "report": {"viz", "fields", "io", "errors", "diagnostics", "playback"},
    "many": {"models", "scenarios", "run", "viz", "errors", "grids", "io", "fields",
             "diagnostics", "locks", "limits", "threads", "examples", "readers", "playback"},
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = path.relative_to(ROOT.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


MODULES = _modules()


def _imports(path: Path, everywhere: bool) -> set[str]:
    """The grainflow modules ``path`` imports: at its top level, or also inside functions
    (``everywhere``); never those under ``if TYPE_CHECKING``."""
    tree = ast.parse(path.read_text())
    typing_only = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If)
                   and "TYPE_CHECKING" in ast.unparse(node.test) for n in ast.walk(node)}
    nodes = ast.walk(tree) if everywhere else iter(tree.body)
    found: set[str] = set()
    for node in nodes:
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return {m for m in found if m in MODULES and m != "grainflow"}


def _cycle(everywhere: bool) -> list[str] | None:
    graph = {m: _imports(p, everywhere) for m, p in MODULES.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return [*stack[stack.index(n):], n]
            if n not in state and (found := visit(n)) is not None:
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)) is not None:
            return found
    return None


@pytest.mark.parametrize("everywhere", [False, True], ids=["top-level", "with-lazy-imports"])
def test_no_import_cycle(everywhere: bool) -> None:
    assert _cycle(everywhere) is None


def test_no_module_over_600_lines() -> None:
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > 600}
    assert not long


def _body_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines of a function without its docstring."""
    first = node.body[0]
    skip = 0
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) \
            and isinstance(first.value.value, str):
        skip = (first.end_lineno or first.lineno) - first.lineno + 1
    return (node.end_lineno or node.lineno) - node.lineno + 1 - skip


def test_no_function_over_80_lines_outside_the_kernels() -> None:
    long = {}
    for m, path in MODULES.items():
        if m.startswith("grainflow.kernels"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and \
                    (n := _body_lines(node)) > 80:
                long[f"{m}.{node.name}"] = n
    assert not long


@pytest.mark.parametrize("package", sorted(LAYERS))
def test_each_layer_imports_only_the_layers_below_it(package: str) -> None:
    allowed = {f"grainflow.{name}" for name in LAYERS[package]} | {f"grainflow.{package}"}
    wrong = {}
    for m, path in MODULES.items():
        if not m.startswith(f"grainflow.{package}"):
            continue
        bad = {i for i in _imports(path, everywhere=True)
               if not any(i == a or i.startswith(a + ".") for a in allowed)}
        if bad:
            wrong[m] = sorted(bad)
    assert not wrong


def test_the_references_are_imported_by_tests_and_benchmarks_only() -> None:
    users = [m for m, path in MODULES.items() if not m.startswith("grainflow.reference")
             and any(i.startswith("grainflow.reference") for i in _imports(path, True))]
    assert not users
