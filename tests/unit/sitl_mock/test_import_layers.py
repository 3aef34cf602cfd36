"""The mock's layers: no import cycle, the kernels a leaf, each package importing only the
layers below it, and none of the pure packages reaching I/O.

Layers, bottom up (the package docstrings say what each holds): ``base`` (rotations,
array helpers, clock, compiled kernels) < ``plant`` < ``fcu`` < ``world``
(with its ``samples`` records) < ``px4`` (PX4's behaviour; it reads the samples and hands
the flight controller its setpoint, never the plant) < ``io`` < ``cli``.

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
CORE = ("fcu.position_control", "fcu.inner_loop", "base.kernels",
        "plant.physics")
PURE = ("base.rotation", "base.arrays", "base.kernels", "base.jit", "plant.rotors", "plant.aero",
        "plant.physics", "fcu.position_control", "fcu.inner_loop",
        "plant.collision", "plant.disturbance", "plant.wind", "plant.airframe")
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
            # "from sitl_mock.plant import physics" names the module sitl_mock.plant.physics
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


@pytest.mark.parametrize("leaf", ["base.kernels", "base.rotation", "base.arrays", "samples"])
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
    allowed = {PACKAGE, "companion", "companion.units", *(f"{PACKAGE}.{m}" for m in PURE),
               *(f"{PACKAGE}.{m.split('.')[0]}" for m in PURE)}
    assert set(loaded) <= allowed, f"{module} loads {sorted(set(loaded) - allowed)}"
    for mod in loaded:
        io = {m.split(".")[0] for m in _imports(mod)} & IO_MODULES
        assert not io, f"{mod} (loaded by {module}) imports {sorted(io)}"


# What each package may load of this repository (besides ``sitl_mock`` itself), from the
# layer order in the module docstring; companion gives only its wire-level conventions.
_BASE = ("sitl_mock.base",)
_PLANT = (*_BASE, "sitl_mock.plant", "companion.units")
_FC = (*_PLANT, "sitl_mock.fcu")
LAYERS = {
    "base": _BASE,
    "plant": _PLANT,
    "fcu": _FC,
    "samples": ("sitl_mock.samples",),
    "world": (*_FC, "sitl_mock.samples", "sitl_mock.world"),
    "px4": (*_BASE, "sitl_mock.samples", "sitl_mock.fcu.setpoint", "sitl_mock.px4",
            "companion.units", "companion.link.wire"),
}
PURE_PACKAGES = ("base", "plant", "fcu", "samples", "world", "px4")

_PACKAGE_PROBE = """
import importlib, json, pkgutil, sys
name = sys.argv[1]
mod = importlib.import_module(name)
for sub in pkgutil.iter_modules(getattr(mod, '__path__', []), name + '.'):
    importlib.import_module(sub.name)
print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('sitl_mock', 'companion'))))
"""


def _within(module: str, prefixes: tuple[str, ...]) -> bool:
    """``module`` is in one of ``prefixes``, or is a package above one (its ``__init__``
    loads with it; what that imports is loaded and checked itself)."""
    return any(module == p or module.startswith(p + ".") or p.startswith(module + ".")
               for p in prefixes)


def test_layer_check_rejects_a_module_from_above() -> None:
    """The checker itself: px4 reaching the plant, or the plant reaching io, is refused."""
    assert not _within("sitl_mock.plant.physics", LAYERS["px4"])
    assert not _within("sitl_mock.io.link", LAYERS["plant"])
    assert _within("sitl_mock.fcu.setpoint", LAYERS["px4"])
    assert not _within("sitl_mock.fcu.inner_loop", LAYERS["px4"])
    assert _within("sitl_mock.fcu", LAYERS["px4"])  # the package above setpoint


@pytest.mark.parametrize("package", PURE_PACKAGES)
def test_each_pure_package_loads_only_lower_layers_and_no_io(package: str) -> None:
    """A fresh interpreter imports every module of the package; everything of this
    repository that loads lies in the package's own or a lower layer, and none of those
    modules' sources imports a socket, select, a subprocess or an event loop (sys.modules'
    own 'socket' comes from numpy/scipy/numba and says nothing of our code)."""
    out = subprocess.run([sys.executable, "-c", _PACKAGE_PROBE, f"{PACKAGE}.{package}"], cwd=ROOT,
                         capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr
    loaded = json.loads(out.stdout.strip().splitlines()[-1])
    above = [m for m in loaded if not _within(m, LAYERS[package])]
    assert not above, f"{package} loads {above}"
    for mod in loaded:
        if _module_file(mod).exists():
            io = {m.split(".")[0] for m in _imports(mod)} & IO_MODULES
            assert not io, f"{mod} (loaded by {package}) imports {sorted(io)}"


def test_the_mock_has_no_flat_modules_left() -> None:
    """Every module lives in its layer's package; at the top only the entry point, the world
    and its samples."""
    top = sorted(p.stem for p in (ROOT / PACKAGE).glob("*.py"))
    assert top == ["__init__", "cli", "samples", "world"], top
