"""`Model`: a read-only voxel car (height map), shared freely between tunnels and threads."""

from __future__ import annotations

import ctypes
import os
from typing import Any, Callable

import numpy as np
import numpy.typing as npt

from . import _abi, _lib
from ._arrays import as_float32, as_uint32, check_uint, fptr, uptr
from ._types import StrPath
from ._handle import Handle, new_handle_slot
from .errors import InvalidArgumentError

VoxelizeProgress = Callable[[int, int], object]
"""`progress(columns_done, columns_total)` while a mesh is voxelised; False stops."""


def _call_with_progress(
    function: str, args: tuple[Any, ...], progress: VoxelizeProgress | None
) -> None:
    """Calls a `*_with_progress` export: `progress` runs about every 50 ms on this thread;
    returning False stops the work (`CancelledError`), and an exception it raises stops it
    and is re-raised here."""
    failure: list[BaseException] = []

    def on_progress(done: int, total: int, _user: object) -> int:
        try:
            if progress is not None and progress(done, total) is False:
                return 1
        except BaseException as e:  # noqa: BLE001 — re-raised below, never into C
            failure.append(e)
            return 1
        return 0

    callback = _abi.AeroVoxelizeProgressFn(on_progress)  # kept alive for the whole call
    try:
        _lib.call(function, *args[:-1], callback, None, args[-1])
    except BaseException:
        if failure:
            raise failure[0] from None
        raise


class Model(Handle):
    """A solid voxel car: column heights in metres on an `nx` × `ny` grid of `voxel_size` m.

    Build one with `Model.preset`, `Model.generate`, `Model.from_heights`, `Model.from_mesh` or `Model.load`.
    """

    _free_fn = "aero_model_free"

    def __init__(self, ptr: ctypes.c_void_p):
        super().__init__(ptr)
        nx, ny, dx = ctypes.c_uint32(), ctypes.c_uint32(), ctypes.c_float()
        _lib.call("aero_model_dims", self, ctypes.byref(nx), ctypes.byref(ny), ctypes.byref(dx))
        self._dims = (nx.value, ny.value, dx.value)

    @classmethod
    def preset(cls, name: str, nx: int = 256) -> "Model":
        """A built-in car (`f1`, `duesen-bayern`, `corvette-c8`) with `nx` columns along x."""
        if not isinstance(name, str):
            raise TypeError(f"preset name must be a str, got {type(name).__name__}")
        out = new_handle_slot()
        _lib.call("aero_model_preset", name.encode(), check_uint(nx, "nx"), ctypes.byref(out))
        return cls(out)

    @classmethod
    def generate(cls, seed: int, kind: str | None = None, nx: int = 32) -> "Model":
        """A car of the procedural family from its `seed` (0 to 2**64 - 1), `nx` columns along x.

        `kind` is one of `racer`, `hatchback`, `saloon`, `estate`, `van`, `sports-car`,
        `pickup`, or None for the kind the seed picks (the same car as that kind gives). Seeds
        with `seed % 10 == 9` are held out, all others are for training.
        """
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**64:
            raise InvalidArgumentError(f"seed must be an int within 0..2**64-1, got {seed!r}", 1)
        if kind is not None and not isinstance(kind, str):
            raise TypeError(f"kind must be a str or None, got {type(kind).__name__}")
        out = new_handle_slot()
        name = None if kind is None else kind.encode()
        _lib.call("aero_model_generate", seed, name, check_uint(nx, "nx"), ctypes.byref(out))
        return cls(out)

    @classmethod
    def from_heights(cls, heights: npt.ArrayLike, voxel_size: float) -> "Model":
        """A model from a 2-D array `[ny][nx]` of column heights (m) and a column width (m)."""
        arr = as_float32(heights, "heights")
        if arr.ndim != 2:
            raise InvalidArgumentError(f"heights must be 2-D [ny][nx], got shape {arr.shape}", 1)
        ny, nx = arr.shape
        out = new_handle_slot()
        _lib.call(
            "aero_model_from_heights",
            fptr(arr),
            check_uint(nx, "nx"),
            check_uint(ny, "ny"),
            float(voxel_size),
            ctypes.byref(out),
        )
        return cls(out)

    @classmethod
    def from_mesh(
        cls,
        vertices: npt.ArrayLike,
        triangles: npt.ArrayLike,
        nx: int = 256,
        progress: VoxelizeProgress | None = None,
    ) -> "Model":
        """Voxelises a triangle mesh: `vertices` (n, 3) in metres (x forward, y left, z up),
        `triangles` (m, 3) vertex indices; `nx` columns along the car.

        `progress(columns_done, columns_total)`, if given, is called about every 50 ms on
        this thread; returning False stops the voxelisation with `CancelledError`, and an
        exception it raises stops it and is re-raised."""
        v = as_float32(vertices, "vertices")
        if v.ndim == 1 and v.size % 3 == 0:
            v = v.reshape(-1, 3)
        if v.ndim != 2 or v.shape[1] != 3:
            raise InvalidArgumentError(f"vertices has shape {v.shape}, expected (n, 3)", 1)
        t = as_uint32(triangles, "triangles", 3)
        out = new_handle_slot()
        args = (fptr(v), v.shape[0], uptr(t), t.shape[0], check_uint(nx, "nx"), ctypes.byref(out))
        if progress is None:
            _lib.call("aero_model_from_mesh", *args)
        else:
            _call_with_progress("aero_model_from_mesh_with_progress", args, progress)
        return cls(out)

    @classmethod
    def load(
        cls, path: StrPath, voxel_size: float = 0.0, progress: VoxelizeProgress | None = None
    ) -> "Model":
        """A model from a height-map PNG, OBJ or STL file; `voxel_size` 0 = from the file.

        `progress(columns_done, columns_total)`, if given, is called about every 50 ms while
        a mesh is read and voxelised (on this thread); returning False stops with
        `CancelledError`, and an exception it raises stops the load and is re-raised."""
        out = new_handle_slot()
        args = (os.fsencode(path), float(voxel_size), ctypes.byref(out))
        if progress is None:
            _lib.call("aero_model_load", *args)
        else:
            _call_with_progress("aero_model_load_with_progress", args, progress)
        return cls(out)

    @property
    def nx(self) -> int:
        """Columns along the car (flow direction x)."""
        return self._dims[0]

    @property
    def ny(self) -> int:
        """Columns across the car (y)."""
        return self._dims[1]

    @property
    def voxel_size(self) -> float:
        """Column width and voxel edge, m."""
        return self._dims[2]

    @property
    def shape(self) -> tuple[int, int]:
        """`(ny, nx)`: the shape of `heights()`."""
        return (self.ny, self.nx)

    def heights(self) -> npt.NDArray[np.float32]:
        """Column heights, m, as a new float32 array `[ny][nx]`."""
        out = np.empty(self.shape, dtype=np.float32)
        self._call("aero_model_heights", fptr(out), out.size)
        return out

    def __repr__(self) -> str:
        if self.closed:
            return "Model(closed)"
        return f"Model(nx={self.nx}, ny={self.ny}, voxel_size={self.voxel_size:g})"
