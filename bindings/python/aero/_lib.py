"""Finding and loading `libaero`, binding the prototypes of `_abi.FUNCTIONS`, checking statuses.

Search order: the `AERO_LIBRARY` environment variable (a file path), a library next to this
package, then `target/release` of the source tree the package sits in. The library is loaded on
first use, so importing `aero` never fails for lack of it.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
from typing import Any

from . import _abi
from .errors import AeroError, InvalidArgumentError, UnsupportedError, for_status

_NAMES = {
    "linux": ("libaero.so",),
    "darwin": ("libaero.dylib",),
    "win32": ("aero.dll",),
}


def _file_names() -> tuple[str, ...]:
    return _NAMES.get(sys.platform, _NAMES["linux"])


def candidates() -> list[str]:
    """Paths tried, in order, to find the library."""
    here = os.path.dirname(os.path.abspath(__file__))
    out = []
    env = os.environ.get("AERO_LIBRARY")
    if env:
        out.append(env)
    out.extend(os.path.join(here, n) for n in _file_names())
    repo = os.path.normpath(os.path.join(here, "..", "..", ".."))
    out.extend(os.path.join(repo, "target", "release", n) for n in _file_names())
    return out


class _Library:
    """The loaded library with every prototype of the header bound."""

    def __init__(self, path: str):
        self.path = path
        self.dll = ctypes.CDLL(path)
        self.missing: set[str] = set()
        for name, (restype, argtypes, _params) in _abi.FUNCTIONS.items():
            try:
                fn = getattr(self.dll, name)
            except AttributeError:
                self.missing.add(name)
                continue
            fn.restype = restype
            fn.argtypes = argtypes
        # The C ABI is exact-version: structs may change between versions, so these bindings
        # (generated from one aero.h) must load the library of that same header.
        found = int(self.dll.aero_version())
        if found != _abi.AERO_VERSION_NUMBER:
            raise UnsupportedError(
                f"{path} is aero version number {found}, but these bindings are for "
                f"{_abi.AERO_VERSION_NUMBER}; install the library and the bindings of one release"
            )

    def fn(self, name: str) -> Any:
        if name not in _abi.FUNCTIONS:
            raise UnsupportedError(f"{name} is not declared in aero.h")
        if name in self.missing:
            raise UnsupportedError(f"{self.path} does not export {name}; rebuild the library")
        return getattr(self.dll, name)


_lock = threading.Lock()
_loaded: _Library | None = None


def library() -> _Library:
    """The loaded library (loads it on first call); `AeroError` if none is found."""
    global _loaded
    if _loaded is not None:
        return _loaded
    with _lock:
        if _loaded is None:
            tried = candidates()
            for path in tried:
                if os.path.isfile(path):
                    _loaded = _Library(path)
                    break
            else:
                raise AeroError(
                    "libaero not found; build it with `cargo build --release` or set "
                    "AERO_LIBRARY to its path. Tried: " + ", ".join(tried)
                )
    return _loaded


def last_error() -> str:
    """The library's message for the last failure on this thread ("" if none)."""
    raw = library().fn("aero_last_error")()
    return raw.decode("utf-8", "replace") if raw else ""


def status_string(status: int) -> str:
    """The library's name for a status code."""
    raw = library().fn("aero_status_string")(status)
    return raw.decode("utf-8", "replace") if raw else ""


def check(status: int) -> None:
    """Raises the exception of `status` (with `aero_last_error()`) unless it is AERO_OK."""
    if status != _abi.AERO_OK:
        message = last_error() or status_string(status)
        raise for_status(status, message)


def _unwrap(arg: Any) -> Any:
    # Handles become their raw pointer here (not inside ctypes), so that a closed handle
    # raises ClosedError itself rather than a ctypes.ArgumentError around it.
    return arg.ptr if hasattr(arg, "_free_fn") else arg


def _no_nul(name: str, args: tuple[Any, ...]) -> None:
    # C reads a string up to its first NUL, so "f1\0x" would pass as "f1".
    for position, arg in enumerate(args):
        if isinstance(arg, bytes) and b"\0" in arg:
            raise InvalidArgumentError(
                f"{name}: string argument {position + 1} contains a NUL character at "
                f"offset {arg.index(0)}",
                1,
            )


def call(name: str, *args: Any) -> None:
    """Calls a status-returning function and raises on failure; a string argument with a
    NUL character is refused before the call."""
    fn = library().fn(name)
    _no_nul(name, args)
    check(fn(*[_unwrap(a) for a in args]))


def raw(name: str) -> Any:
    """The bound foreign function `name` (for functions that return a value, not a status)."""
    return library().fn(name)
