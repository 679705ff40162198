"""Argument checks shared by the Python wrappers: Python-side values that
the native module would otherwise refuse with an OverflowError or a bare
TypeError become the ValueError / TypeError the command line's words name."""

from __future__ import annotations

import numbers
from typing import Any, Optional

import numpy as np

U64_MAX = 2**64 - 1


def count(name: str, value: Any, lo: int = 0, hi: int = U64_MAX) -> int:
    """``value`` as an int in ``lo..=hi``: TypeError for a non-integer,
    ValueError (naming the range) outside it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an int, got {type(value).__name__} {value!r}")
    v = int(value)
    if not lo <= v <= hi:
        raise ValueError(f"invalid value '{v}' for '{name}': {v} is not in {lo}..={hi}")
    return v


def optional_count(name: str, value: Any, lo: int = 0, hi: int = U64_MAX) -> Optional[int]:
    """As :func:`count`, with ``None`` passed through."""
    return None if value is None else count(name, value, lo, hi)


def numeric(name: str, x: Any, max_ndim: int = 2) -> np.ndarray:
    """``x`` as a float64 array without a copy where it already is one;
    TypeError for non-numeric input, ValueError for a wrong shape."""
    a = x if isinstance(x, np.ndarray) else np.asarray(x)
    if a.dtype.kind not in "biuf":
        raise TypeError(f"{name}: expected numbers (a bool, int or float array), got dtype {a.dtype}")
    if a.ndim == 0 or a.ndim > max_ndim:
        dims = "a 1-D" if max_ndim == 1 else f"a 1-D to {max_ndim}-D"
        raise ValueError(f"{name}: expected {dims} array, got shape {a.shape}")
    return a if a.dtype == np.float64 else a.astype(np.float64)
