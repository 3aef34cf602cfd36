"""Which implementation of the mock's hot loops runs: the compiled kernels
(``sitl_mock.base.kernels``, numba) or the vectorized numpy references.

The choice is a parameter of each entry point (``compiled=`` of ``physics.step``,
``flight_control.position_control``, ``inner_loop.InnerLoop`` / ``run_inner_loop``,
``collision.update``): True or False forces one, None takes the default, the compiled
kernels when numba is installed. Nothing here reads the environment; the default is
logged once, when it is first taken.
"""

from __future__ import annotations

import logging

from sitl_mock.base.kernels import COMPILED

HAVE_JIT = COMPILED
"""numba is installed and the kernels are compiled (the default implementation)."""

_log = logging.getLogger("sitl_mock.base.kernels")
_logged = False


def use_compiled(compiled: bool | None) -> bool:
    """The implementation to run: ``compiled`` when given, else the default (compiled
    kernels when numba is installed, else numpy), logged the first time it is taken."""
    global _logged
    if compiled is not None:
        return bool(compiled)
    if not _logged:
        _logged = True
        _log.info("hot loops: %s", "compiled kernels (numba)" if HAVE_JIT
                  else "numpy references (numba is not installed)")
    return HAVE_JIT
