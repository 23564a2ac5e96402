"""`python -m aero.ray evaluate|search|reproduce ... [--address ADDR]`: batch evaluations,
searches and the paper's experiment on a Ray cluster (or in this process without
`--address`), with progress on standard error and the results as JSON on standard output.

    python -m aero.ray evaluate --car f1 --nx 48 --designs sweep.npy --set particles=16384 \\
        --address ray-head:6379
    python -m aero.ray search --car f1 --objective ke+df+vcc --evaluations 300 \\
        --checkpoint f1.search --best f1_best.npy --address auto
    python -m aero.ray reproduce --quick --out paper --address auto
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

from ..errors import AeroError
from ..model import Model
from . import evaluate_many, reproduce, search


def _value(text: str) -> Any:
    for parse in (int, float):
        try:
            return parse(text)
        except ValueError:
            pass
    return text


def _fields(pairs: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        if not sep or not name:
            raise SystemExit(f"--set takes FIELD=VALUE, got {pair!r}")
        out[name.strip()] = _value(value.strip())
    return out


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_safe(v) for v in value]
    return value


def _car(args: argparse.Namespace) -> Model:
    if args.model:
        return Model.load(args.model, args.voxel_size)
    return Model.preset(args.car, args.nx)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m aero.ray", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    for name, text in (
        ("evaluate", "measure many designs of one car"),
        ("search", "CMA-ES or random search, each generation as Ray tasks"),
    ):
        c = sub.add_parser(name, help=text)
        c.add_argument("--car", default="f1", help="built-in car (f1, duesen-bayern, corvette-c8)")
        c.add_argument("--nx", type=int, default=48, help="columns along a built-in car")
        c.add_argument("--model", help="height-map PNG or OBJ/STL mesh instead of --car")
        c.add_argument("--voxel-size", type=float, default=0.0, help="column width of --model, m")
        c.add_argument(
            "--set", action="append", default=[], metavar="FIELD=VALUE",
            help="AeroTunnelDef field, e.g. particles=16384 or yaw_deg=5 (repeatable)",
        )
        c.add_argument("--address", help="Ray cluster (host:port or auto); none = this process")
        c.add_argument("--chunk-size", type=int, help="designs per Ray task")
        c.add_argument("--timeout", type=float, help="longest wait for one batch, s")
        c.add_argument("--quiet", action="store_true", help="no progress lines")
        if name == "evaluate":
            c.add_argument(
                "--designs", help=".npy array (count, ny, nx) of heights, m; default: the car"
            )
        else:
            c.add_argument("--objective", default="ke+df+vcc", help="ke, ke+df or ke+df+vcc")
            c.add_argument("--method", default="cmaes", help="cmaes or random")
            c.add_argument("--evaluations", type=int, default=300, help="tunnel evaluations")
            c.add_argument("--seed", type=int, default=1, help="seed of the search")
            c.add_argument("--grid", default="8x4", help="control cells, XxY (default 8x4)")
            c.add_argument("--checkpoint", help="file written after every generation; resumed")
            c.add_argument("--best", help="write the best heights to this .npy file")
            c.add_argument(
                "--stop-after", type=int, help="stop after this many generations (resumable)"
            )
    r = sub.add_parser("reproduce", help="the paper's matrix (aero reproduce), a task per cell")
    r.add_argument("--out", required=True, help="output folder (as aero reproduce --out)")
    r.add_argument("--quick", action="store_true", help="the small budget of aero reproduce")
    r.add_argument("--steps", type=int, help="PPO environment steps per run")
    r.add_argument("--nx", type=int, help="columns along each car")
    r.add_argument("--seed", type=int, default=1, help="seed of every run")
    r.add_argument("--config", help="TOML configuration shared by all runs (sent to the tasks)")
    r.add_argument(
        "--no-lattice-check", action="store_true", help="skip the lattice re-measurement"
    )
    r.add_argument("--solver", help="only the particle matrix runs here; lattice is refused")
    r.add_argument("--cpus-per-cell", type=int, default=1, help="CPUs (threads) of each task")
    r.add_argument("--address", help="Ray cluster (host:port or auto); none = this process")
    r.add_argument("--timeout", type=float, help="longest wait for the whole matrix, s")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    progress = None if args.quiet else sys.stderr
    try:
        if args.command == "reproduce":
            rows = reproduce(
                args.out, quick=args.quick, steps=args.steps, nx=args.nx, seed=args.seed,
                config=args.config, lattice_check=not args.no_lattice_check,
                solver=args.solver, address=args.address, cpus_per_cell=args.cpus_per_cell,
                progress=progress, timeout=args.timeout,
            )
            out: Any = [
                {k: row[k] for k in ("car", "objective", "method")}
                | {"improvement_pct": row["report"]["improvement_pct"]}
                for row in rows
            ]
            json.dump(_json_safe(out), sys.stdout, indent=1)
            print()
            return 0
        fields = _fields(args.set)
        with _car(args) as car:
            if args.command == "evaluate":
                designs = (
                    np.load(args.designs) if args.designs else car.heights()[np.newaxis]
                )
                metrics = evaluate_many(
                    car, list(designs), address=args.address, chunk_size=args.chunk_size,
                    progress=progress, timeout=args.timeout, **fields,
                )
                out = [m.as_dict() for m in metrics]
            else:
                gx, sep, gy = args.grid.lower().partition("x")
                if not sep:
                    raise SystemExit(f"--grid takes XxY, got {args.grid!r}")
                result = search(
                    car, objective=args.objective, method=args.method,
                    evaluations=args.evaluations, seed=args.seed, address=args.address,
                    checkpoint=args.checkpoint, env=dict(grid_x=int(gx), grid_y=int(gy)),
                    chunk_size=args.chunk_size, progress=progress, timeout=args.timeout,
                    stop_after=args.stop_after, **fields,
                )
                if args.best:
                    np.save(args.best, result.best_heights)
                out = {
                    "best_score": result.best_score,
                    "improvement_pct": result.improvement_pct,
                    "evaluations": result.evaluations,
                    "generations": result.generations,
                }
    except (AeroError, TypeError, ValueError, OSError) as e:
        print(f"python -m aero.ray: {e}", file=sys.stderr)
        return 1
    json.dump(_json_safe(out), sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
