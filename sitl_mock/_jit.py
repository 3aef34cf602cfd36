"""Optional numba compilation for the mock's hot loops.

``njit`` compiles with numba (cached on disk) when numba is installed, and is the
identity otherwise: the decorated kernels are plain Python on arrays and still run (slowly),
so their tests run either way. ``HAVE_JIT`` tells callers whether to prefer them over the
vectorized numpy paths. Set SWARMNAV_NO_JIT=1 to force the numpy paths.
"""

from __future__ import annotations

import os
from typing import Any, Callable

try:  # pragma: no cover - depends on the environment
    import numba

    HAVE_JIT = os.environ.get("SWARMNAV_NO_JIT", "") not in ("1", "true", "yes")
except ImportError:  # pragma: no cover
    numba = None
    HAVE_JIT = False


def njit(*args: Any, **kwargs: Any) -> Callable:
    """numba.njit(cache=True, ...) when available and enabled, else the identity decorator."""
    if HAVE_JIT:
        return numba.njit(*args, **kwargs)
    if args and callable(args[0]):
        return args[0]
    return lambda f: f
