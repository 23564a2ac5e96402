"""What a Ray task of `aero.ray.reproduce` runs: one cell of the paper's matrix, by the
`aero` command line installed on the task's node (`aero reproduce --cell`), in a temporary
folder of that node. The cell's input files (the F1 policy for a transfer) arrive as bytes
and its output folder goes back as bytes, so nodes share no file system with the driver."""

from __future__ import annotations

import os
import subprocess
import tempfile
from typing import Sequence

#: Name of the configuration file inside a cell's temporary folder.
CONFIG_NAME = "reproduce.toml"
#: Lines of a failed cell's standard error kept in the error raised on the driver.
STDERR_LINES = 20


class CellError(RuntimeError):
    """`aero reproduce --cell` failed on a node; the message holds its standard error."""


def cli() -> str:
    """The `aero` executable of the package installed here (as `python -m aero` finds it)."""
    from ..__main__ import cli_path

    return cli_path()


def read_tree(root: str, sub: str) -> dict[str, bytes]:
    """Every file under `root/sub`, keyed by its path relative to `root` (with `/`)."""
    out: dict[str, bytes] = {}
    base = os.path.join(root, sub)
    for folder, _, names in os.walk(base):
        for name in sorted(names):
            path = os.path.join(folder, name)
            rel = os.path.relpath(path, root).replace(os.sep, "/")
            with open(path, "rb") as f:
                out[rel] = f.read()
    return out


def write_tree(root: str, files: dict[str, bytes]) -> None:
    """Writes `files` (relative paths with `/`) under `root`; refuses paths that leave it."""
    top = os.path.realpath(root)
    for rel, data in files.items():
        path = os.path.realpath(os.path.join(top, *rel.split("/")))
        if os.path.commonpath([top, path]) != top or os.path.isabs(rel):
            raise ValueError(f"a cell returned a file outside its folder: {rel!r}")
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "wb") as f:
            f.write(data)


def run_cell(
    cell: str,
    folder: str,
    flags: Sequence[str],
    config_text: str | None,
    inputs: dict[str, bytes],
    threads: int | None,
) -> dict[str, bytes]:
    """Runs `cell` with the settings `flags` (and the TOML `config_text`, if any) in a fresh
    temporary folder holding `inputs`, and returns the files of its output `folder`."""
    with tempfile.TemporaryDirectory(prefix="aero-cell-") as tmp:
        write_tree(tmp, inputs)
        args = [cli(), "reproduce", "--cell", cell, "--out", tmp, *flags]
        if config_text is not None:
            path = os.path.join(tmp, CONFIG_NAME)
            with open(path, "w", encoding="utf-8") as f:
                f.write(config_text)
            args += ["--config", path]
        env = dict(os.environ)
        if threads is not None:
            # The cell uses the CPUs its task reserved (results do not depend on it).
            env["RAYON_NUM_THREADS"] = str(threads)
        done = subprocess.run(args, env=env, capture_output=True, text=True)
        if done.returncode != 0:
            tail = "\n".join(done.stderr.strip().splitlines()[-STDERR_LINES:])
            raise CellError(f"cell {cell} failed (exit {done.returncode}):\n{tail}")
        return read_tree(tmp, folder)


def run_cell_task(
    cell: str,
    folder: str,
    flags: Sequence[str],
    config_text: str | None,
    inputs: dict[str, bytes],
    threads: int | None,
) -> tuple[str, dict[str, bytes]]:
    """`run_cell` inside a Ray task, with the id of the node that ran it."""
    import ray

    node = ray.get_runtime_context().get_node_id()
    return node, run_cell(cell, folder, flags, config_text, inputs, threads)
