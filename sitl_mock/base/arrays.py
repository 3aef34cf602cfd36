"""Array plumbing of the mock's compiled paths (numpy only, nothing else of the mock)."""

from __future__ import annotations

import numpy as np


def as_c(a: np.ndarray | float, shape: tuple[int, ...], dtype: type = np.float64) -> np.ndarray:
    """C-contiguous array of ``shape`` and ``dtype`` holding ``a`` (broadcast), without a
    copy when ``a`` already is one; what the compiled kernels take."""
    if a.__class__ is np.ndarray and a.shape == shape and a.dtype == dtype and a.flags.c_contiguous:
        return a
    out = np.empty(shape, dtype=dtype)
    out[...] = a
    return out
