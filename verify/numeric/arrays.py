"""Read-only numpy arrays for frozen result types (``frozen=True`` does not freeze an ndarray)."""

from __future__ import annotations

from typing import Any

import numpy as np


def readonly(a: Any, dtype: Any = float) -> np.ndarray:
    """A new array of ``a`` with the given dtype, marked read-only."""
    arr: np.ndarray = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


def readonly_or_none(a: Any, dtype: Any = float) -> np.ndarray | None:
    """:func:`readonly` of ``a``, or None when ``a`` is None."""
    return None if a is None else readonly(a, dtype)
