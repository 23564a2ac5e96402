"""Compares the design optimisers on a set of cars in the lattice tunnel: the flow-reading
policy (`aero improve`) against CMA-ES, random search and PPO from scratch (`aero train`).

    python3 scripts/compare_general.py --aero target/release/aero --out runs/compare \
        --cars cars/heldout-9.png cars/heldout-19.png ... \
        --policy runs/general/policy.safetensors \
        [--methods shipped:1,shipped:8,...] [--stop-at 17:40] \
        [--table table.md] [--per-car docs/results/general_comparison.md]

A car is a height-map PNG (`aero car --generate S --out FILE`, read with `--heightmap`) or a
built-in name (`f1`, `duesen-bayern`, `corvette-c8`, read with `--car`). A method is NAME:K
with K the lattice evaluations of proposals:

- `shipped:K`  `aero improve --evaluations K` with the policy shipped with aero
- `trained:K`  `aero improve --evaluations K --policy FILE` (the file of `--policy`)
- `cmaes:K`, `random:K`, `ppo:K`  `aero train --solver lattice --method NAME
  --evaluations K --seed 1`

Each run writes its own folder, OUT/runs/CAR/NAME-K, and one JSON line per (car, method, K)
goes to OUT/results.jsonl. Re-running resumes: rows already in the results are skipped, and a
finished run's report.json is read instead of running it again. With `--stop-at HH:MM` (UTC)
no run starts after that time and a run still going then is stopped (its row is not written).

The figures are the report's own: the relative drag change of the reported (best) design on
the training grid (`improvement_pct.drag_force`) and on the grid 1.5 times finer
(`improvement_pct_finer_grid.drag_force`), and the change of the height-map sum H_s
(`improvement_pct.heightmap_sum`). Negative drag change = less drag. The table gives, per
method, the mean ± standard error across cars and how many cars have less drag on both grids.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import subprocess
import sys
import time

DEFAULT_METHODS = (
    "shipped:1,shipped:8,shipped:32,trained:1,trained:8,trained:32,"
    "random:32,cmaes:32,cmaes:128,cmaes:450,ppo:450"
)
TRAIN_METHODS = ("cmaes", "random", "ppo")
POLICY_METHODS = ("shipped", "trained")
PRESETS = ("f1", "duesen-bayern", "corvette-c8")
LABELS = {
    "shipped": "policy, shipped",
    "trained": "policy, --policy file",
    "cmaes": "CMA-ES",
    "random": "random search",
    "ppo": "PPO from scratch",
}


def parse_methods(text: str) -> list[tuple[str, int]]:
    methods = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        name, sep, k = item.partition(":")
        if not sep or name not in TRAIN_METHODS + POLICY_METHODS:
            sys.exit(f"bad method {item!r}: expected NAME:K with NAME one of "
                     f"{', '.join(POLICY_METHODS + TRAIN_METHODS)}")
        try:
            evaluations = int(k)
        except ValueError:
            sys.exit(f"bad method {item!r}: K must be a whole number")
        if evaluations < 1:
            sys.exit(f"bad method {item!r}: K must be at least 1")
        methods.append((name, evaluations))
    if not methods:
        sys.exit("no methods given")
    return methods


def car_name(car: str) -> str:
    """The car's label: a preset's name or the PNG's file name without extension."""
    if car in PRESETS:
        return car
    return os.path.splitext(os.path.basename(car))[0]


def car_args(car: str) -> list[str]:
    if car in PRESETS:
        return ["--car", car]
    if not car.lower().endswith(".png"):
        sys.exit(f"car {car!r} is neither a preset ({', '.join(PRESETS)}) nor a .png height map")
    if not os.path.isfile(car):
        sys.exit(f"height map {car!r} not found (make it with `aero car --generate S --out FILE`)")
    return ["--heightmap", car]


def command(aero: str, car: str, name: str, k: int, folder: str, policy: str | None) -> list[str]:
    if name in POLICY_METHODS:
        cmd = [aero, "improve", *car_args(car), "--evaluations", str(k)]
        if name == "trained":
            cmd += ["--policy", policy]
        return cmd + ["--out", folder, "--force", "--json"]
    return [aero, "train", *car_args(car), "--solver", "lattice", "--method", name,
            "--evaluations", str(k), "--seed", "1", "--out", folder, "--force", "--json"]


def load_rows(path: str) -> list[dict]:
    rows = []
    if not os.path.exists(path):
        return rows
    with open(path, encoding="utf-8") as f:
        for number, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError as e:
                sys.exit(f"{path}:{number}: not a JSON line ({e}); fix or remove it")
    return rows


def row_from_report(report: dict, car: str, name: str, k: int, wall: float | None) -> dict:
    def get(*keys):
        value = report
        for key in keys:
            if not isinstance(value, dict) or key not in value:
                return None
            value = value[key]
        return value

    finer = get("finer_grid") or {}
    row = {
        "car": car_name(car),
        "method": name,
        "k": k,
        "nx": None,
        "drag_pct": get("improvement_pct", "drag_force"),
        "drag_pct_stderr": get("improvement_stderr_pct", "drag_force"),
        "drag_pct_finer": get("improvement_pct_finer_grid", "drag_force"),
        "drag_pct_finer_stderr": get("finer_grid", "improvement_stderr_pct", "drag_force"),
        "hs_pct": get("improvement_pct", "heightmap_sum"),
        "hs_pct_finer": get("improvement_pct_finer_grid", "heightmap_sum"),
        "drag_original_n": get("original", "drag_force"),
        "drag_optimised_n": get("optimised", "drag_force"),
        "finer_nx": finer.get("nx"),
        "tunnel_evaluations": get("tunnel_evaluations"),
        "report_seconds": get("seconds"),
        "wall_seconds": wall,
        "completed": get("completed"),
    }
    policy = get("policy")
    if isinstance(policy, dict):
        row["policy_source"] = policy.get("source")
        row["policy_improvements"] = policy.get("improvements")
        row["kept_original"] = policy.get("kept_original")
    if row["drag_pct"] is None or row["drag_pct_finer"] is None:
        sys.exit(f"report of {car_name(car)} {name}:{k} lacks improvement_pct.drag_force or "
                 "improvement_pct_finer_grid.drag_force (not a lattice run?)")
    return row


def deadline_from(text: str | None) -> float | None:
    """Seconds since the epoch of the next HH:MM UTC (today, or tomorrow if passed long ago)."""
    if text is None:
        return None
    try:
        hours, minutes = (int(x) for x in text.split(":"))
    except ValueError:
        sys.exit(f"--stop-at {text!r}: expected HH:MM (UTC)")
    now = dt.datetime.now(dt.timezone.utc)
    stop = now.replace(hour=hours, minute=minutes, second=0, microsecond=0)
    if stop < now - dt.timedelta(hours=12):
        stop += dt.timedelta(days=1)
    return stop.timestamp()


def run_one(cmd: list[str], folder: str, deadline: float | None) -> tuple[dict | None, float]:
    """Runs one aero command; returns its report (None if stopped or failed) and wall time."""
    os.makedirs(folder, exist_ok=True)
    start = time.time()
    with open(os.path.join(folder, "stdout.json"), "wb") as out, \
            open(os.path.join(folder, "stderr.txt"), "wb") as err:
        process = subprocess.Popen(cmd, stdout=out, stderr=err)
        try:
            timeout = None if deadline is None else max(1.0, deadline - time.time())
            code = process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
            print(f"  stopped at --stop-at after {time.time() - start:.0f} s", flush=True)
            return None, time.time() - start
    wall = time.time() - start
    if code != 0:
        with open(os.path.join(folder, "stderr.txt"), encoding="utf-8", errors="replace") as f:
            tail = f.read()[-600:]
        print(f"  failed (exit {code}) after {wall:.0f} s:\n{tail}", flush=True)
        return None, wall
    report_path = os.path.join(folder, "report.json")
    try:
        with open(report_path, encoding="utf-8") as f:
            return json.load(f), wall
    except (OSError, json.JSONDecodeError) as e:
        print(f"  no readable {report_path}: {e}", flush=True)
        return None, wall


def finished_report(folder: str) -> dict | None:
    """The report.json of a run that finished in `folder` earlier, if any."""
    try:
        with open(os.path.join(folder, "report.json"), encoding="utf-8") as f:
            report = json.load(f)
    except (OSError, json.JSONDecodeError):
        return None
    return report if report.get("completed") else None


def mean_se(values: list[float]) -> tuple[float, float | None]:
    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return mean, None
    var = sum((v - mean) ** 2 for v in values) / (n - 1)
    return mean, math.sqrt(var / n)


def fmt_mean(values: list[float]) -> str:
    if not values:
        return "not run"
    mean, se = mean_se(values)
    return f"{mean:+.2f} %" if se is None else f"{mean:+.2f} ± {se:.2f} %"


def label(name: str, k: int) -> str:
    return f"{LABELS[name]}, K = {k}"


def summary_table(rows: list[dict], cars: list[str], methods: list[tuple[str, int]]) -> str:
    names = [car_name(c) for c in cars]
    lines = [
        "| method | cars | drag, training grid | drag, grid 1.5× finer | ΔH_s | less drag on both grids |",
        "|---|---|---|---|---|---|",
    ]
    for name, k in methods:
        sel = [r for r in rows if r["method"] == name and r["k"] == k and r["car"] in names]
        sel.sort(key=lambda r: names.index(r["car"]))
        both = sum(1 for r in sel if r["drag_pct"] < 0 and r["drag_pct_finer"] < 0)
        lines.append(
            f"| {label(name, k)} | {len(sel)}/{len(names)} | {fmt_mean([r['drag_pct'] for r in sel])} | "
            f"{fmt_mean([r['drag_pct_finer'] for r in sel])} | {fmt_mean([r['hs_pct'] for r in sel])} | "
            + (f"{both}/{len(sel)} |" if sel else "not run |")
        )
    return "\n".join(lines) + "\n"


def pm(value, se) -> str:
    if value is None:
        return "–"
    return f"{value:+.2f} %" if se is None else f"{value:+.2f} ± {se:.2f} %"


def per_car_table(rows: list[dict], cars: list[str], methods: list[tuple[str, int]]) -> str:
    lines = [
        "| car | method | K | drag, training grid | drag, finer grid | ΔH_s | lattice runs | wall time |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for car in cars:
        for name, k in methods:
            match = [r for r in rows if r["car"] == car_name(car) and r["method"] == name and r["k"] == k]
            if not match:
                lines.append(f"| {car_name(car)} | {LABELS[name]} | {k} | not run | | | | |")
                continue
            r = match[-1]
            kept = " (original kept)" if r.get("kept_original") else ""
            seconds = r.get("wall_seconds") or r.get("report_seconds")
            wall = f"{seconds:.0f} s" if seconds is not None else "–"
            lines.append(
                f"| {r['car']} | {LABELS[name]} | {k} | {pm(r['drag_pct'], r['drag_pct_stderr'])}{kept} | "
                f"{pm(r['drag_pct_finer'], r['drag_pct_finer_stderr'])} | {pm(r['hs_pct'], None)} | "
                f"{r.get('tunnel_evaluations', '–')} | {wall} |"
            )
    return "\n".join(lines) + "\n"


PER_CAR_HEADER = """# Optimisers compared on cars (`scripts/compare_general.py`)

Each row is one run in the lattice tunnel: the reported (best) design's drag change against
the original, both run from rest, on the training grid and on a grid 1.5 times finer (± one
standard error of the drag's batch means), and the change of the height-map sum H_s on the
training grid. A negative drag change is less drag; 0 with "original kept" (or +0.00 from
`aero train`) means no proposal beat the original and the original is reported. K is the
lattice evaluations of proposals; "lattice runs" is the report's `tunnel_evaluations`.

## Mean ± standard error across cars

"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cars", nargs="+", required=True,
                        help="height-map PNGs or preset names (f1, duesen-bayern, corvette-c8)")
    parser.add_argument("--methods", default=DEFAULT_METHODS,
                        help=f"comma-separated NAME:K, run in this order, each on every car "
                             f"(default {DEFAULT_METHODS})")
    parser.add_argument("--aero", default="aero", help="the aero binary (default: aero on PATH)")
    parser.add_argument("--out", required=True, help="folder for the runs and results.jsonl")
    parser.add_argument("--policy", help="policy file for the `trained` methods (.safetensors)")
    parser.add_argument("--stop-at", help="HH:MM UTC: start no run after it, stop the one running")
    parser.add_argument("--table", help="write the mean ± s.e. table (markdown) here")
    parser.add_argument("--per-car", help="write the per-car table (markdown) here")
    parser.add_argument("--report-only", action="store_true",
                        help="run nothing; only write the tables from results.jsonl")
    args = parser.parse_args()

    methods = parse_methods(args.methods)
    if any(name == "trained" for name, _ in methods):
        if not args.policy:
            sys.exit("the `trained` methods need --policy FILE")
        if not os.path.isfile(args.policy):
            sys.exit(f"policy file {args.policy!r} not found")
    for car in args.cars:
        car_args(car)
    if not args.report_only and not os.path.isfile(args.aero) and "/" in args.aero:
        sys.exit(f"aero binary {args.aero!r} not found")

    os.makedirs(args.out, exist_ok=True)
    results = os.path.join(args.out, "results.jsonl")
    rows = load_rows(results)
    done = {(r["car"], r["method"], r["k"]) for r in rows}
    deadline = deadline_from(args.stop_at)

    if not args.report_only:
        start = time.time()
        for name, k in methods:
            for car in args.cars:
                key = (car_name(car), name, k)
                if key in done:
                    continue
                if deadline is not None and time.time() >= deadline:
                    print(f"--stop-at {args.stop_at} reached; the remaining runs are not run", flush=True)
                    break
                folder = os.path.join(args.out, "runs", car_name(car), f"{name}-{k}")
                cmd = command(args.aero, car, name, k, folder, args.policy)
                print(f"{dt.datetime.now(dt.timezone.utc):%H:%M:%S} {car_name(car)} {name}:{k}", flush=True)
                report, wall = finished_report(folder), None
                if report is None:
                    report, wall = run_one(cmd, folder, deadline)
                else:
                    print("  read the finished report.json", flush=True)
                if report is None:
                    continue
                row = row_from_report(report, car, name, k, None if wall is None else round(wall, 1))
                with open(results, "a", encoding="utf-8") as f:
                    f.write(json.dumps(row) + "\n")
                rows.append(row)
                done.add(key)
                print(f"  drag {row['drag_pct']:+.2f} % / finer {row['drag_pct_finer']:+.2f} %, "
                      f"ΔH_s {row['hs_pct']:+.2f} %", flush=True)
            else:
                continue
            break
        print(f"total {time.time() - start:.0f} s", flush=True)

    table = summary_table(rows, args.cars, methods)
    print(table)
    if args.table:
        with open(args.table, "w", encoding="utf-8") as f:
            f.write(table)
    if args.per_car:
        with open(args.per_car, "w", encoding="utf-8") as f:
            f.write(PER_CAR_HEADER)
            f.write(table)
            f.write("\n## Per car\n\n")
            f.write(per_car_table(rows, args.cars, methods))


if __name__ == "__main__":
    main()
