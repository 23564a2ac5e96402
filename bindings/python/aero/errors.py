"""Exceptions: one class per `AeroStatus`, all derived from `AeroError`.

Every failing library call raises the class of its status with the library's message
(`aero_last_error()`); `err.status` is the numeric status, `err.message` the text.
"""

from __future__ import annotations


class AeroError(Exception):
    """Base of every aero failure. `status` is the `AeroStatus` code, `message` the detail."""

    status = -1

    def __init__(self, message: str, status: int | None = None):
        super().__init__(message)
        self.message = message
        if status is not None:
            self.status = status

    def __str__(self) -> str:
        return self.message


class InvalidArgumentError(AeroError, ValueError):
    """A value is out of range, inconsistent or not finite (AERO_ERROR_INVALID_ARGUMENT)."""

    status = 1


class NullPointerError(AeroError, ValueError):
    """A required pointer was NULL, e.g. a closed handle (AERO_ERROR_NULL_POINTER)."""

    status = 2


class BufferTooSmallError(AeroError, ValueError):
    """An output buffer does not match the size the call needs (AERO_ERROR_BUFFER_TOO_SMALL)."""

    status = 3


class AeroIOError(AeroError, OSError):
    """A file could not be opened, read or written (AERO_ERROR_IO)."""

    status = 4

    def __init__(self, message: str, status: int | None = None):
        AeroError.__init__(self, message, status)


class FormatError(AeroError, ValueError):
    """A file's content is not what it must be (AERO_ERROR_FORMAT)."""

    status = 5


class UnsupportedError(AeroError):
    """A feature is compiled out or a runtime is missing (AERO_ERROR_UNSUPPORTED)."""

    status = 6


class NumericalError(AeroError, ArithmeticError):
    """A computation produced NaN or infinity (AERO_ERROR_NUMERICAL)."""

    status = 7


class CancelledError(AeroError):
    """Work was stopped on request, e.g. by a progress callback (AERO_ERROR_CANCELLED)."""

    status = 8


class UninitializedError(AeroError):
    """A definition struct did not come from its `*_def_default()` (AERO_ERROR_UNINITIALIZED)."""

    status = 9


class PanicError(AeroError):
    """The library hit an internal bug and recovered at the C boundary (AERO_ERROR_PANIC)."""

    status = 10


class OutOfMemoryError(AeroError, MemoryError):
    """A large allocation failed; nothing changed (AERO_ERROR_OUT_OF_MEMORY)."""

    status = 11


class BusyError(AeroError):
    """The handle is in use by another call, e.g. from its own progress callback
    (AERO_ERROR_BUSY)."""

    status = 12


class ClosedError(NullPointerError):
    """A handle was used after `close()`; raised before the library is called."""


#: status → exception class.
BY_STATUS: dict[int, type[AeroError]] = {
    cls.status: cls
    for cls in (
        InvalidArgumentError,
        NullPointerError,
        BufferTooSmallError,
        AeroIOError,
        FormatError,
        UnsupportedError,
        NumericalError,
        CancelledError,
        UninitializedError,
        PanicError,
        OutOfMemoryError,
        BusyError,
    )
}


def for_status(status: int, message: str) -> AeroError:
    """The exception for a non-zero status; unknown codes give a plain `AeroError`."""
    cls = BY_STATUS.get(status)
    if cls is None:
        return AeroError(f"unknown status {status}: {message}", status)
    return cls(message, status)
