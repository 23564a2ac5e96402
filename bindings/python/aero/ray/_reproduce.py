"""`aero.ray.reproduce`: the paper's matrix (`aero reproduce`) with each cell as a Ray task.

The driver asks its own `aero` command line for the cells (`aero reproduce --plan`), sends
every cell whose inputs exist as a task (the transfer cells once the F1 policy is back),
writes the folders the tasks return under `out_dir`, and writes the tables with the same
command line (`aero reproduce --assemble`), so the output is that of `aero reproduce`."""

from __future__ import annotations

import json
import os
import subprocess
import time
from typing import Any, Callable, TextIO

from ..errors import InvalidArgumentError, UnsupportedError
from ._cells import cli, run_cell, run_cell_task, write_tree
from ._runner import TASK_RETRIES, Reporter, connect, stream_for


def settings_flags(
    quick: bool, steps: int | None, nx: int | None, seed: int, lattice_check: bool
) -> list[str]:
    """The `aero reproduce` flags of these settings (the configuration file aside)."""
    flags = ["--seed", str(int(seed))]
    if quick:
        flags.append("--quick")
    if steps is not None:
        flags += ["--steps", str(int(steps))]
    if nx is not None:
        flags += ["--nx", str(int(nx))]
    if not lattice_check:
        flags.append("--no-lattice-check")
    return flags


def _aero(args: list[str]) -> str:
    """Standard output of the driver's `aero` with `args`; its message as an error."""
    done = subprocess.run([cli(), *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise InvalidArgumentError(f"aero {args[0]}: {done.stderr.strip()}", done.returncode)
    return done.stdout


class _Matrix:
    """The cells of one experiment and the output folders returned so far."""

    def __init__(self, plan: list[dict[str, Any]], out: str, report: Callable[..., None]):
        self.plan = plan
        self.out = out
        self.report = report
        self.done: dict[str, dict[str, bytes]] = {}
        self.started = time.monotonic()

    def inputs_of(self, cell: dict[str, Any]) -> dict[str, bytes]:
        """The files `cell` reads, from the cell it needs."""
        need = cell["needs"]
        if need is None:
            return {}
        return {k: self.done[need][k] for k in cell["inputs"]}

    def ready(self) -> list[dict[str, Any]]:
        """Cells not yet handed out whose inputs are back, in table order."""
        return [
            c for c in self.plan
            if c["cell"] not in self.done and (c["needs"] is None or c["needs"] in self.done)
        ]

    def finish(self, name: str, files: dict[str, bytes], nodes: int) -> None:
        """Writes a cell's returned folder under the output folder."""
        write_tree(self.out, files)
        self.done[name] = files
        self.report(len(self.done), len(self.plan), nodes, self.started, f" ({name} done)")


def _run_local(m: _Matrix, flags: list[str], config_text: str | None) -> None:
    while cells := m.ready():
        cell = cells[0]
        files = run_cell(cell["cell"], cell["dir"], flags, config_text, m.inputs_of(cell), None)
        m.finish(cell["cell"], files, 0)


def _run_on_cluster(
    m: _Matrix, flags: list[str], config_text: str | None, address: str, cpus: int,
    timeout: float | None,
) -> None:
    ray = connect(address)
    # SPREAD: the cells go over every node instead of queueing on the first one.
    remote = ray.remote(max_retries=TASK_RETRIES, num_cpus=cpus, scheduling_strategy="SPREAD")(
        run_cell_task
    )
    pending: dict[Any, str] = {}
    nodes: set[str] = set()

    def submit_ready() -> None:
        for cell in m.ready():
            if cell["cell"] not in pending.values():
                ref = remote.remote(
                    cell["cell"], cell["dir"], flags, config_text, m.inputs_of(cell), cpus
                )
                pending[ref] = cell["cell"]

    deadline = None if timeout is None else m.started + timeout
    try:
        submit_ready()
        while pending:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=wait)
            if not ready:
                raise TimeoutError(
                    f"{len(pending)} cells unfinished after {timeout} s: "
                    + ", ".join(sorted(pending.values()))
                )
            for ref in ready:
                name = pending.pop(ref)
                node, files = ray.get(ref)
                nodes.add(node)
                m.finish(name, files, len(nodes))
            submit_ready()
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise


def reproduce(
    out_dir: str | os.PathLike[str],
    *,
    quick: bool = True,
    steps: int | None = None,
    nx: int | None = None,
    seed: int = 1,
    config: str | os.PathLike[str] | None = None,
    lattice_check: bool = True,
    solver: str | None = None,
    address: str | None = None,
    cpus_per_cell: int = 1,
    progress: bool | TextIO | None = None,
    timeout: float | None = None,
) -> list[dict[str, Any]]:
    """See `aero.ray.reproduce`."""
    if solver not in (None, "free"):
        raise UnsupportedError(
            f"solver={solver!r}: aero.ray.reproduce runs the paper's matrix in the particle "
            "tunnel; the lattice cross-check (aero reproduce --solver lattice) is not split "
            "into cells and runs with the aero command line only"
        )
    if cpus_per_cell < 1:
        raise ValueError(f"cpus_per_cell must be >= 1, got {cpus_per_cell}")
    out = os.fspath(out_dir)
    flags = settings_flags(quick, steps, nx, seed, lattice_check)
    config_text = None
    driver_flags = list(flags)
    if config is not None:
        with open(config, encoding="utf-8") as f:
            config_text = f.read()
        driver_flags += ["--config", os.fspath(config)]
    os.makedirs(out, exist_ok=True)
    # Bad settings fail here, on the driver, before any task.
    plan = json.loads(_aero(["reproduce", "--plan", "--out", out, *driver_flags]))
    m = _Matrix(plan, out, Reporter(stream_for(progress), "reproduce"))
    if address is None:
        _run_local(m, flags, config_text)
    else:
        _run_on_cluster(m, flags, config_text, address, cpus_per_cell, timeout)
    missing = [c["cell"] for c in plan if c["cell"] not in m.done]
    if missing:
        raise RuntimeError("cells never ran: " + ", ".join(missing))
    seconds = time.monotonic() - m.started
    _aero([
        "reproduce", "--assemble", "--out", out, *driver_flags, "--wall-time", f"{seconds:.3f}",
    ])
    with open(os.path.join(out, "results.json"), encoding="utf-8") as f:
        rows: list[dict[str, Any]] = json.load(f)
    return rows
