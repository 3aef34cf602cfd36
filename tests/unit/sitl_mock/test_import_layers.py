"""The layers of the mock's plant and flight control: no import cycle, kernels a leaf,
and none of these pure modules reaches I/O.

Import graph: read with ``ast`` from the sources, every ``import`` statement counted,
those inside functions too (the old cycle kernels -> flight_control -> kernels hid in
``kernels.warm_up``). Fresh interpreters: each module imported alone in a new
``python -c`` process, so that an order-dependent import (a cycle that works only when
another module was imported first) fails here.

Sockets: numpy/scipy/numba themselves load ``socket`` (scipy through importlib.metadata
and email.utils, numba likewise), so ``'socket' in sys.modules`` says nothing about our
code. What is checked instead, in the fresh process: every module of this repository the
import loaded (``sitl_mock.*``, ``companion.*``) is an allowed pure module, and none of
their sources imports socket, select, selectors, asyncio, ssl or subprocess.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
PACKAGE = "sitl_mock"
CORE = ("flight_control", "inner_loop", "kernels", "physics")
PURE = ("rotation", "arrays", "kernels", "_jit", "rotors", "aero", "physics", "flight_control",
        "inner_loop", "collision", "disturbance", "wind", "params")
IO_MODULES = frozenset({"socket", "select", "selectors", "asyncio", "ssl", "subprocess"})


def _module_file(name: str) -> Path:
    parts = name.split(".")
    path = ROOT.joinpath(*parts)
    return path / "__init__.py" if path.is_dir() else path.with_suffix(".py")


def _imports(name: str) -> set[str]:
    """Every module named by an import statement of module ``name`` (absolute names)."""
    tree = ast.parse(_module_file(name).read_text(), filename=str(_module_file(name)))
    package = name if _module_file(name).name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            out.add(base)
            # "from sitl_mock import physics" names the module sitl_mock.physics
            out.update(f"{base}.{alias.name}" for alias in node.names
                       if _module_file(f"{base}.{alias.name}").exists())
    return out


def _graph(start: tuple[str, ...]) -> dict[str, set[str]]:
    """Import edges between this package's modules, reachable from ``start``."""
    graph: dict[str, set[str]] = {}
    todo = [f"{PACKAGE}.{m}" for m in start]
    while todo:
        mod = todo.pop()
        if mod in graph:
            continue
        edges = {m for m in _imports(mod) if m.startswith(PACKAGE + ".") and _module_file(m).exists()}
        graph[mod] = edges
        todo.extend(edges)
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` as a list of modules, or None."""
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(mod: str) -> list[str] | None:
        state[mod] = 1
        path.append(mod)
        for nxt in sorted(graph.get(mod, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        path.pop()
        state[mod] = 2
        return None

    for mod in sorted(graph):
        if mod not in state and (found := visit(mod)):
            return found
    return None


def test_cycle_finder_finds_a_cycle() -> None:
    """The checker itself: a known cycle is reported, a chain is not."""
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_no_import_cycle_among_plant_and_flight_control() -> None:
    graph = _graph(CORE)
    assert _cycle(graph) is None, f"import cycle: {' -> '.join(_cycle(graph) or [])}"


@pytest.mark.parametrize("leaf", ["kernels", "rotation", "arrays"])
def test_leaves_import_nothing_of_the_mock(leaf: str) -> None:
    mine = {m for m in _imports(f"{PACKAGE}.{leaf}") if m == PACKAGE or m.startswith(PACKAGE + ".")
            or m.startswith("companion")}
    assert mine == set(), f"{leaf} imports {sorted(mine)}"


_PROBE = """
import importlib, json, sys
importlib.import_module(sys.argv[1])
print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('sitl_mock', 'companion'))))
"""


@pytest.mark.parametrize("module", PURE)
def test_each_module_imports_alone_and_reaches_no_io(module: str) -> None:
    """A fresh interpreter imports the module by itself; what it loads of this repository
    is pure (see the module docstring for why sys.modules' own 'socket' is not the test)."""
    out = subprocess.run([sys.executable, "-c", _PROBE, f"{PACKAGE}.{module}"], cwd=ROOT,
                         capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr
    loaded = json.loads(out.stdout.strip().splitlines()[-1])
    allowed = {PACKAGE, "companion", "companion.units", *(f"{PACKAGE}.{m}" for m in PURE)}
    assert set(loaded) <= allowed, f"{module} loads {sorted(set(loaded) - allowed)}"
    for mod in loaded:
        io = {m.split(".")[0] for m in _imports(mod)} & IO_MODULES
        assert not io, f"{mod} (loaded by {module}) imports {sorted(io)}"
