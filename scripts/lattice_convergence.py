#!/usr/bin/env python3
"""Grid and domain studies of the lattice tunnel's drag.

    scripts/lattice_convergence.py grid   [--cars f1,...] [--nx 32] [--cells 1,2,3,4] [--out DIR]
    scripts/lattice_convergence.py domain [--cars f1,...] [--nx 32] [--cells 1] [--scales 1,2,4]

`grid` runs `aero evaluate --solver lattice` for each car at each number of lattice cells per
voxel (the car's voxels stay the same: only the flow is resolved more finely), then fits
`D(h) = D_inf + C h^p` with h = 1/cells through the three finest runs (Richardson
extrapolation with a non-uniform refinement ratio) and reports the extrapolated drag, the
observed order p and each run's distance from D_inf. When the three finest runs do not change
monotonically, or fit an order below 1 (the staircase wall's), they are not in the
asymptotic range and no extrapolation is reported.

`domain` runs each car with every margin (upstream, downstream, sides, top) multiplied by each
scale, starting from the margins the tunnel chose itself (read back from `--lattice-case`),
and reports each run's drag change against the next larger domain and the blockage ratio.

Each run is one `aero evaluate ... --json`; results go to DIR/<study>.json (one object per run,
appended as they finish, so an interrupted study resumes where it stopped) and DIR/<study>.md.
Needs the release CLI (`cargo build --release`), or `--aero PATH`.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

# An observed order below the staircase wall's first order means the runs are not in the
# asymptotic range yet, and an extrapolation from them means nothing.
MIN_ORDER = 1.0

DEFAULT_CARS = "f1,duesen-bayern,corvette-c8,blunt-body,tapered-body,streamlined-body"


def parse_list(text: str, kind: type, flag: str) -> list:
    try:
        values = [kind(v) for v in text.split(",") if v.strip()]
    except ValueError:
        sys.exit(f"{flag}: expected a comma-separated list of {kind.__name__}s, got {text!r}")
    if not values:
        sys.exit(f"{flag}: empty list")
    return values


def evaluate(aero: str, car: str, nx: int, extra: list[str]) -> dict:
    """One lattice evaluation; its metrics plus the wall time in s."""
    cmd = [aero, "evaluate", "--car", car, "--nx", str(nx), "--solver", "lattice", "--json", *extra]
    start = time.monotonic()
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr.strip()}")
    metrics = json.loads(done.stdout)
    metrics["seconds"] = time.monotonic() - start
    return metrics


def richardson(h: list[float], d: list[float]) -> tuple[float, float] | None:
    """`(D_inf, p)` of `D = D_inf + C h^p` through three runs with h[0] > h[1] > h[2]."""
    d01, d12 = d[0] - d[1], d[1] - d[2]
    if d01 == 0.0 or d12 == 0.0 or (d01 > 0) != (d12 > 0):
        return None
    ratio = d01 / d12

    def gap(p: float) -> float:
        return (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p) - ratio

    lo, hi = 0.05, 12.0
    if gap(lo) * gap(hi) > 0:
        return None
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if gap(lo) * gap(mid) <= 0:
            hi = mid
        else:
            lo = mid
    p = 0.5 * (lo + hi)
    c = d12 / (h[1] ** p - h[2] ** p)
    return d[2] - c * h[2] ** p, p


class Store:
    """Runs of one study, kept in a JSON-lines file so a study resumes."""

    def __init__(self, path: Path):
        self.path = path
        self.runs: dict[str, dict] = {}
        if path.exists():
            for line in path.read_text().splitlines():
                if line.strip():
                    run = json.loads(line)
                    self.runs[run["key"]] = run

    def get(self, key: str, make) -> dict:
        if key not in self.runs:
            run = make()
            run["key"] = key
            with self.path.open("a") as f:
                f.write(json.dumps(run) + "\n")
            self.runs[key] = run
        return self.runs[key]


def grid_study(args, store: Store) -> str:
    cells = sorted(parse_list(args.cells, int, "--cells"))
    rows = [
        f"| car | {' | '.join(f'{k} cells/voxel' for k in cells)} | extrapolated | observed order | "
        f"finest − extrapolated |",
        "|---|" + "---|" * (len(cells) + 3),
    ]
    for car in parse_list(args.cars, str, "--cars"):
        runs = []
        for k in cells:
            key = f"grid/{car}/{args.nx}/{k}"
            print(f"{key} ...", flush=True)
            run = store.get(
                key,
                lambda: evaluate(args.aero, car, args.nx, ["--lattice-cells-per-voxel", str(k), *args.extra]),
            )
            print(f"  drag {run['drag_force']:.1f} ± {run['drag_force_stderr']:.1f} N, "
                  f"{run['lattice_steps']} steps, {run['seconds']:.0f} s", flush=True)
            runs.append(run)
        drags = [r["drag_force"] for r in runs]
        fit = richardson([1.0 / k for k in cells[-3:]], drags[-3:]) if len(cells) >= 3 else None
        cellsfmt = " | ".join(f"{r['drag_force']:.0f} ± {r['drag_force_stderr']:.0f}" for r in runs)
        if fit and fit[1] < MIN_ORDER:
            rows.append(f"| {car} | {cellsfmt} | not yet asymptotic | {fit[1]:.2f} | – |")
        elif fit:
            d_inf, p = fit
            rows.append(f"| {car} | {cellsfmt} | {d_inf:.0f} | {p:.2f} | "
                        f"{100 * (drags[-1] / d_inf - 1):+.1f} % |")
        else:
            rows.append(f"| {car} | {cellsfmt} | not monotone | – | – |")
    return "\n".join(rows)


def domain_study(args, store: Store, out: Path) -> str:
    scales = sorted(parse_list(args.scales, float, "--scales"))
    k = parse_list(args.cells, int, "--cells")[0]
    rows = [
        "| car | margin scale | blockage | drag | change from the next larger domain |",
        "|---|---|---|---|---|",
    ]
    for car in parse_list(args.cars, str, "--cars"):
        case = out / f"case-{car}-{args.nx}-{k}.json"
        if not case.exists():
            evaluate(args.aero, car, args.nx,
                     ["--lattice-cells-per-voxel", str(k), "--lattice-max-steps", "2",
                      "--lattice-case", str(case), *args.extra])
        margins = json.loads(case.read_text())["margins"]
        runs = []
        for s in scales:
            config = out / f"margins-{car}-{s:g}.toml"
            config.write_text("".join(f"{name} = {s * value!r}\n" for name, value in margins.items()))
            key = f"domain/{car}/{args.nx}/{k}/{s:g}"
            print(f"{key} ...", flush=True)
            run = store.get(
                key,
                lambda: evaluate(args.aero, car, args.nx,
                                 ["--lattice-cells-per-voxel", str(k), "--config", str(config), *args.extra]),
            )
            print(f"  drag {run['drag_force']:.1f} N, blockage {100 * run['blockage_ratio']:.1f} %, "
                  f"{run['seconds']:.0f} s", flush=True)
            runs.append((s, run))
        for i, (s, run) in enumerate(runs):
            change = (f"{100 * (run['drag_force'] / runs[i + 1][1]['drag_force'] - 1):+.1f} %"
                      if i + 1 < len(runs) else "–")
            rows.append(f"| {car} | {s:g} | {100 * run['blockage_ratio']:.1f} % | "
                        f"{run['drag_force']:.0f} ± {run['drag_force_stderr']:.0f} N | {change} |")
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("study", choices=["grid", "domain"])
    parser.add_argument("--cars", default=DEFAULT_CARS, help="comma-separated built-in cars and bodies")
    parser.add_argument("--nx", type=int, default=32, help="columns along each car (default 32)")
    parser.add_argument("--cells", default=None, help="lattice cells per voxel: grid default 1,2,3,4; domain 1")
    parser.add_argument("--scales", default="1,2,4", help="domain: margin scales (default 1,2,4)")
    parser.add_argument("--aero", default="target/release/aero", help="the aero CLI")
    parser.add_argument("--out", default="out/lattice-convergence", help="folder for the runs and tables")
    parser.epilog = "Arguments after -- go to every `aero evaluate` unchanged."
    # argparse cannot take a trailing `-- flags...` after a positional, so split it off first.
    argv = sys.argv[1:]
    cut = argv.index("--") if "--" in argv else len(argv)
    args = parser.parse_args(argv[:cut])
    args.extra = argv[cut + 1 :]
    if args.cells is None:
        args.cells = "1,2,3,4" if args.study == "grid" else "1"
    if args.nx < 16:
        sys.exit(f"--nx: at least 16 columns, got {args.nx}")
    if not Path(args.aero).exists():
        sys.exit(f"--aero: {args.aero} not found; build it with `cargo build --release`")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    store = Store(out / f"{args.study}.jsonl")
    start = time.monotonic()
    table = grid_study(args, store) if args.study == "grid" else domain_study(args, store, out)
    (out / f"{args.study}.md").write_text(table + "\n")
    print(table)
    print(f"\n{args.study} study: {time.monotonic() - start:.0f} s; table in {out / (args.study + '.md')}")


if __name__ == "__main__":
    main()
