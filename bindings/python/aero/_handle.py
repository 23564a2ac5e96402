"""Base class of the opaque-handle wrappers: ownership, `close()`, context manager."""

from __future__ import annotations

import ctypes
import threading
from typing import Any, TypeVar

from . import _lib
from .errors import ClosedError


_H = TypeVar("_H", bound="Handle")


class Handle:
    """Owns one library handle and frees it exactly once (`close()`, `with`, or collection).

    A closed handle raises `aero.ClosedError` on use instead of passing NULL to the library.
    The library runs one call at a time per env, trainer, policy, tunnel or search (a second
    call from another thread fails with `aero.BusyError`); calls made through `_call` hold
    the handle's lock, so Python threads sharing a handle take turns instead. Models are
    read-only and may be shared; their calls take the lock too, so that a `close()` waits
    for them and a later call raises `ClosedError`.
    """

    _free_fn = ""  # name of the `aero_*_free` function

    def __init__(self, ptr: ctypes.c_void_p):
        if not ptr or not ptr.value:
            raise ClosedError(f"{type(self).__name__}: the library returned no handle")
        # Re-entrant: a callback running inside a call may call the handle again (the
        # library then decides what a nested call may do).
        self._lock = threading.RLock()
        self._ptr = ptr

    def _call(self, name: str, *args: Any) -> None:
        """`name(handle, *args)` with this handle's lock held (ctypes releases the GIL, so
        without it two threads could be inside the library on one handle)."""
        with self._lock:
            _lib.call(name, self, *args)

    def in_use(self) -> threading.RLock:
        """This handle's lock, for a call that passes the handle to another handle's
        constructor (`Tunnel(model)`): a `close()` on another thread then waits for it."""
        return self._lock

    @property
    def _as_parameter_(self) -> ctypes.c_void_p:
        # Lets a Handle be passed straight to a foreign function.
        return self.ptr

    @property
    def ptr(self) -> ctypes.c_void_p:
        """The raw handle; raises `ClosedError` after `close()`."""
        p = self.__dict__.get("_ptr")
        if p is None:
            raise ClosedError(f"{type(self).__name__} is closed")
        assert isinstance(p, ctypes.c_void_p)
        return p

    @property
    def closed(self) -> bool:
        """True after `close()`."""
        return self.__dict__.get("_ptr") is None

    def close(self) -> None:
        """Frees the handle (after a call running on another thread); again is a no-op."""
        lock = self.__dict__.get("_lock")
        if lock is None:
            return
        with lock:
            p = self.__dict__.pop("_ptr", None)
            if p is not None:
                _lib.raw(self._free_fn)(p)

    def __enter__(self: _H) -> _H:
        self.ptr  # noqa: B018 — entering a closed handle is an error
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 — interpreter shutdown: the library may be gone
            pass


def new_handle_slot() -> ctypes.c_void_p:
    """An out-parameter for a `T **out` argument."""
    return ctypes.c_void_p()
