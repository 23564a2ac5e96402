"""numpy conversion helpers: contiguous typed arrays in, fresh arrays out, pointers for ctypes."""

from __future__ import annotations

import ctypes
import numbers
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import InvalidArgumentError

FLOAT_P = ctypes.POINTER(ctypes.c_float)
UINT32_P = ctypes.POINTER(ctypes.c_uint32)


def as_float32(
    values: npt.ArrayLike, name: str, shape: tuple[int, ...] | None = None
) -> npt.NDArray[np.float32]:
    """`values` as a C-contiguous float32 array (no copy when it already is one).

    Integer, boolean and floating arrays are converted; other dtypes (complex, strings,
    objects) raise `TypeError`. A `shape` that does not match raises `InvalidArgumentError`
    naming both shapes; a flat array of the right size is accepted for any `shape`.
    """
    arr = np.asarray(values)
    if arr.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be a real numeric array, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.float32)
    if shape is not None and arr.shape != tuple(shape):
        if not (arr.ndim == 1 and arr.size == int(np.prod(shape))):
            raise InvalidArgumentError(
                f"{name} has shape {arr.shape}, expected {tuple(shape)}", 1
            )
    return arr


def as_uint32(values: npt.ArrayLike, name: str, columns: int) -> npt.NDArray[np.uint32]:
    """`values` as a C-contiguous uint32 array of shape (n, columns)."""
    arr = np.asarray(values)
    if arr.dtype.kind not in "iu":
        raise TypeError(f"{name} must be an integer array, got dtype {arr.dtype}")
    if arr.size and (arr.min() < 0 or arr.max() > 0xFFFFFFFF):
        raise InvalidArgumentError(f"{name} has values outside 0..2^32-1", 1)
    arr = np.ascontiguousarray(arr, dtype=np.uint32)
    if arr.ndim == 1 and arr.size % columns == 0:
        arr = arr.reshape(-1, columns)
    if arr.ndim != 2 or arr.shape[1] != columns:
        raise InvalidArgumentError(
            f"{name} has shape {arr.shape}, expected (n, {columns})", 1
        )
    return arr


def fptr(arr: npt.NDArray[np.float32]) -> "ctypes._Pointer[ctypes.c_float]":
    """`float *` to a float32 array's data."""
    return arr.ctypes.data_as(FLOAT_P)


def uptr(arr: npt.NDArray[np.uint32]) -> "ctypes._Pointer[ctypes.c_uint32]":
    """`uint32_t *` to a uint32 array's data."""
    return arr.ctypes.data_as(UINT32_P)


def check_uint(value: Any, name: str, bits: int = 32) -> int:
    """`value` as a Python int within the unsigned `bits`-bit range, else a clear error."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}")
    v = int(value)
    if not 0 <= v < (1 << bits):
        raise InvalidArgumentError(f"{name} must be within 0..2^{bits}-1, got {v}", 1)
    return v


def is_number(value: Any) -> bool:
    """Whether `value` is a real number (Python or numpy scalar), booleans excepted."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def check_real(value: Any, name: str) -> float:
    """`value` (a Python or numpy real scalar) as a float, else a TypeError naming `name`."""
    if not is_number(value):
        raise TypeError(f"{name} must be a number, got {value!r}")
    return float(value)
