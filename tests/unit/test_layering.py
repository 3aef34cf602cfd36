"""Layering rules of DESIGN §1 and STYLE.md, checked on the source.

- sitl_mock is the companion's test oracle: it may import only wire-level conventions
  from companion (companion.units, companion.link.wire, companion.link.signing: the key
  format and PX4's unsigned allowlist over pymavlink's own signing), never its math.
- companion.core is pure: no sockets, processes, asyncio, MAVLink or logging setup.
- mission.model is read by the mock, so it must not import companion.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
ALLOWED_FROM_MOCK = {"companion.units", "companion.link.wire", "companion.link.signing"}
IO_MODULES = {"socket", "subprocess", "asyncio", "pymavlink", "mavsdk", "select", "selectors", "threading", "multiprocessing"}


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def py_files(package: str) -> list[Path]:
    return sorted((REPO / package).rglob("*.py"))


@pytest.mark.parametrize("path", py_files("sitl_mock"), ids=lambda p: str(p.relative_to(REPO)))
def test_mock_does_not_share_companion_math(path):
    bad = {m for m in imports_of(path) if m.split(".")[0] == "companion" and m not in ALLOWED_FROM_MOCK}
    assert not bad, f"{path.name} imports {bad}; the mock may import only {ALLOWED_FROM_MOCK}"


@pytest.mark.parametrize("path", py_files("companion/core"), ids=lambda p: str(p.relative_to(REPO)))
def test_core_is_pure(path):
    bad = {m for m in imports_of(path) if m.split(".")[0] in IO_MODULES}
    assert not bad, f"{path.name} imports I/O modules {bad}"


def test_mission_model_does_not_import_companion():
    path = REPO / "mission" / "model.py"
    if not path.exists():
        pytest.fail("mission/model.py is missing")
    bad = {m for m in imports_of(path) if m.split(".")[0] == "companion"}
    assert not bad
