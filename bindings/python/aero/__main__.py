"""`python -m aero ARGS` (and the `aero` console script): runs the aero CLI shipped inside the
package (`aero/aero`, `aero/aero.exe` on Windows), or the source tree's `target/release/aero`,
with ARGS."""

from __future__ import annotations

import os
import subprocess
import sys


def cli_path() -> str:
    """Path of the aero CLI executable; `FileNotFoundError` if there is none."""
    exe = "aero.exe" if sys.platform == "win32" else "aero"
    here = os.path.dirname(os.path.abspath(__file__))
    tried = [
        os.path.join(here, exe),
        os.path.normpath(os.path.join(here, "..", "..", "..", "target", "release", exe)),
    ]
    for path in tried:
        if os.path.isfile(path):
            return path
    raise FileNotFoundError("the aero CLI is not installed; tried " + ", ".join(tried))


def main(argv: list[str] | None = None) -> int:
    """Runs the CLI with `argv` (default: this process's arguments) and returns its exit code."""
    args = sys.argv[1:] if argv is None else argv
    try:
        exe = cli_path()
    except FileNotFoundError as e:
        print(f"aero: {e}", file=sys.stderr)
        return 127
    if sys.platform != "win32" and argv is None:
        # Replace this process, so signals (Ctrl-C checkpoints a training run) reach the CLI.
        os.execv(exe, [exe, *args])
    return subprocess.call([exe, *args])


if __name__ == "__main__":
    sys.exit(main())
