"""The pure parts of `mission` import no I/O: the protocol state machines and the message
types load without pymavlink or sockets (STYLE: pure core, thin shells), and the model
loads without `companion` (the mock reads missions through it)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]


def _modules_after(imports: str) -> set[str]:
    code = f"import sys; {imports}; print(' '.join(sorted(sys.modules)))"
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return set(r.stdout.split())


def test_protocol_core_imports_no_io():
    mods = _modules_after("import mission.protocol, mission.messages")
    roots = {m.split(".")[0] for m in mods}
    assert not roots & {"pymavlink", "socket", "asyncio", "selectors", "subprocess", "companion", "sitl_mock"}


def test_model_imports_no_companion_and_no_mavlink():
    roots = {m.split(".")[0] for m in _modules_after("import mission.model, mission.validate")}
    assert not roots & {"companion", "pymavlink", "sitl_mock"}
