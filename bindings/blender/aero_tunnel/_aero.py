"""Imports the `aero` Python bindings: a copy vendored inside the extension when there is one,
else the `aero` package on `sys.path` — in a built extension, the aero wheel it ships, which
Blender installs into its extension site-packages (libaero inside); in development and tests,
bindings/python."""

try:
    from . import aero  # noqa: F401  (vendored: aero_tunnel/aero/ with libaero inside)
except ImportError:
    import aero  # noqa: F401
