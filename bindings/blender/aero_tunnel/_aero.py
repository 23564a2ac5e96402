"""Imports the `aero` Python bindings: a copy vendored inside the extension (with libaero next
to it) when packaged, else the `aero` package on `sys.path` (development, tests)."""

try:
    from . import aero  # noqa: F401  (vendored: aero_tunnel/aero/ with libaero inside)
except ImportError:
    import aero  # noqa: F401
