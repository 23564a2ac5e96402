"""Builds the Blender extension zips with Blender's own builder (`extension build`), one per
platform, with the aero wheels (and so the native library) inside.

    python scripts/build_blender_extension.py --out dist --work target/blender WHEEL...

Run it with a Python that has `bpy` (the Blender test venv): the builder is Blender's
`bl_pkg/cli/blender_ext.py`, the code behind `blender --command extension build`. The
manifest gets `wheels = [...]` for the given wheels; `--split-platforms` then writes
`aero_tunnel-VERSION-linux_x64.zip`, `...-windows_x64.zip`, each with its platform's wheel.
"""

from __future__ import annotations

import argparse
import glob
import importlib.util
import os
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SOURCE = os.path.join(ROOT, "bindings", "blender", "aero_tunnel")


def blender_ext() -> str:
    """Path of Blender's extension command-line tool inside the installed bpy module."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        sys.exit("bpy is not installed in this Python (make venv-blender)")
    pattern = os.path.join(
        os.path.dirname(spec.origin), "*", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py"
    )
    found = sorted(glob.glob(pattern))
    if not found:
        sys.exit(f"Blender's extension builder not found ({pattern})")
    return found[-1]


def stage(work: str, wheels: list[str]) -> str:
    """A copy of the add-on with the wheels in `wheels/` and listed in its manifest."""
    staged = os.path.join(work, "aero_tunnel")
    shutil.rmtree(staged, ignore_errors=True)
    shutil.copytree(SOURCE, staged, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    os.makedirs(os.path.join(staged, "wheels"))
    names = []
    for wheel in wheels:
        shutil.copy2(wheel, os.path.join(staged, "wheels"))
        names.append(f'"./wheels/{os.path.basename(wheel)}"')
    manifest = os.path.join(staged, "blender_manifest.toml")
    with open(manifest, encoding="utf-8") as f:
        lines = f.read().splitlines()
    # Top-level keys must come before the first table.
    first_table = next(k for k, line in enumerate(lines) if line.startswith("["))
    lines[first_table:first_table] = [f"wheels = [{', '.join(names)}]", ""]
    with open(manifest, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    return staged


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="directory for the zips")
    parser.add_argument("--work", required=True, help="scratch directory for the staged add-on")
    parser.add_argument("wheels", nargs="+", help="aero wheels to ship (one per platform)")
    args = parser.parse_args()
    staged = stage(args.work, args.wheels)
    os.makedirs(args.out, exist_ok=True)
    command = [sys.executable, blender_ext(), "build", "--source-dir", staged,
               "--output-dir", args.out, "--split-platforms"]
    return subprocess.call(command)


if __name__ == "__main__":
    sys.exit(main())
