#!/usr/bin/env python3
"""Side-by-side lattice-Boltzmann speed on this machine: lbmpy vs aero vs the memory roofline.

Measures, in one run:

1. lbmpy's generated D3Q19 SRT kernel (FP32, OpenMP, structure-of-arrays `fzyx` layout) on a
   fully periodic box, set up the way an lbmpy user would: `LBMConfig` + `LBMOptimisation` +
   `create_lb_function` with a `pystencils.CreateKernelConfig` that enables OpenMP, a
   `create_data_handling(periodicity=True)` data handling and lbmpy's `LBMPeriodicityHandling`
   for the ghost-layer exchange. Two streaming patterns are timed by default:
   `pull` (two fields, swapped every step; lbmpy's default) and `aa` (one field, in place,
   even/odd kernels; the pattern aero uses). A step is sync + kernel (+ swap).
2. aero: `cargo bench -p aero-benches --bench lattice -- --noplot`, only if `benches/lattice.rs` exists; the
   criterion `thrpt` point estimate (Melem/s) of each bench id is taken as aero's MLUPs.
3. The copy bandwidth measured with numpy (a 512 MiB float32 array copied into another, bytes read
   + written per second, median of several runs; once with one thread and once split over
   `--threads` threads) and the D3Q19 FP32 roofline = bandwidth / 152 B per cell update
   (19 populations read and written, 4 B each). Each MLUPs figure is given as a fraction of it
   (a D3Q27 bench row of aero against its own roofline, bandwidth / 216 B).

lbmpy and pystencils are installed with pip into a venv (default `.venv-lbmpy` at the repo root),
created on the first run and reused afterwards; the script then re-runs itself inside it.
lbmpy generates C++ and compiles it with the system g++ (`-Ofast -march=native -fopenmp`).

Usage (from the repo root):
    python3 scripts/lbm_speed.py                 # full run: 256 x 128 x 128, 2 threads
    python3 scripts/lbm_speed.py --quick         # small grid, few steps, aero skipped (< 1 min)
    python3 scripts/lbm_speed.py --threads 2 --grid 256x128x128 --steps 50 --repeats 5
    python3 scripts/lbm_speed.py --patterns aa --aero off
Run `python3 scripts/lbm_speed.py --help` for every flag.
"""

import argparse
import datetime
import os
import platform
import re
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BYTES_PER_CELL = 19 * 4 * 2  # D3Q19, FP32, every population read once and written once
INNER_ENV = "LBM_SPEED_INNER"  # set when the script re-runs itself inside the venv
CMDLINE_ENV = "LBM_SPEED_CMDLINE"


def log(msg):
    print(f"[lbm_speed] {msg}", file=sys.stderr, flush=True)


def parse_grid(text):
    m = re.fullmatch(r"\s*(\d+)\s*[x,]\s*(\d+)\s*[x,]\s*(\d+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"grid must look like 256x128x128, got {text!r}")
    g = tuple(int(v) for v in m.groups())
    if min(g) < 2:
        raise argparse.ArgumentTypeError("every grid extent must be at least 2")
    return g


def parse_args(argv):
    p = argparse.ArgumentParser(
        description="Measure lbmpy and aero D3Q19 MLUPs against the numpy copy-bandwidth roofline.")
    p.add_argument("--grid", type=parse_grid, default=None,
                   help="lbmpy box NXxNYxNZ (default 256x128x128; 64x32x32 with --quick)")
    p.add_argument("--threads", type=int, default=2,
                   help="threads for lbmpy (OMP_NUM_THREADS), aero (RAYON_NUM_THREADS) and the "
                        "threaded copy (default 2)")
    p.add_argument("--steps", type=int, default=None, help="timed steps per repeat (default 50; 20 quick)")
    p.add_argument("--repeats", type=int, default=None, help="timed repeats, median reported (default 5; 3 quick)")
    p.add_argument("--warmup", type=int, default=None, help="untimed warm-up steps (default 10; 4 quick)")
    p.add_argument("--patterns", default="pull,aa",
                   help="lbmpy streaming patterns to time, comma separated: pull, aa (default pull,aa)")
    p.add_argument("--methods", default="srt",
                   help="lbmpy collision operators, comma separated: srt (lbmpy's default incompressible SRT), "
                        "trt-smagorinsky (compressible TRT, magic 3/16, Smagorinsky C = 0.16, as aero's "
                        "d3q19_trt_smagorinsky bench row) (default srt)")
    p.add_argument("--omega", type=float, default=1.8, help="(shear) relaxation rate (default 1.8)")
    p.add_argument("--copy-mb", type=int, default=None, help="copy-bandwidth array size in MiB (default 512; 128 quick)")
    p.add_argument("--copy-runs", type=int, default=None, help="copy-bandwidth runs, median reported (default 7; 3 quick)")
    p.add_argument("--aero", choices=["auto", "on", "off"], default="auto",
                   help="auto: run the aero bench if benches/lattice.rs exists, except with --quick; "
                        "on: run it if it exists, even with --quick; off: skip it (default auto)")
    p.add_argument("--bench-args", default="",
                   help="extra arguments passed to criterion after --noplot, e.g. a filter or '--quick'")
    p.add_argument("--skip-lbmpy", action="store_true", help="do not run lbmpy")
    p.add_argument("--venv", default=".venv-lbmpy",
                   help="venv for lbmpy, relative to the repo root unless absolute (default .venv-lbmpy)")
    p.add_argument("--lbmpy-spec", default="lbmpy pystencils",
                   help="pip requirement(s) installed into a new venv (default 'lbmpy pystencils')")
    p.add_argument("--quick", action="store_true",
                   help="small grid and few steps, skips aero unless --aero on; for a try in under a minute")
    a = p.parse_args(argv)
    q = a.quick
    a.grid = a.grid or ((64, 32, 32) if q else (256, 128, 128))
    a.steps = a.steps or (20 if q else 50)
    a.repeats = a.repeats or (3 if q else 5)
    a.warmup = a.warmup if a.warmup is not None else (4 if q else 10)
    a.copy_mb = a.copy_mb or (128 if q else 512)
    a.copy_runs = a.copy_runs or (3 if q else 7)
    a.patterns = [s.strip() for s in a.patterns.split(",") if s.strip()]
    for s in a.patterns:
        if s not in ("pull", "aa"):
            p.error(f"unknown pattern {s!r} (pull or aa)")
    a.methods = [s.strip() for s in a.methods.split(",") if s.strip()]
    for s in a.methods:
        if s not in ("srt", "trt-smagorinsky"):
            p.error(f"unknown method {s!r} (srt or trt-smagorinsky)")
    if a.threads < 1:
        p.error("--threads must be at least 1")
    return a


# ---------------------------------------------------------------------------------------------
# venv bootstrap (runs under whatever python3 started the script; standard library only)
# ---------------------------------------------------------------------------------------------

def venv_python(venv):
    return venv / "bin" / "python"


def ensure_venv_and_reexec(args, argv):
    venv = Path(args.venv)
    if not venv.is_absolute():
        venv = REPO / venv
    py = venv_python(venv)
    if not py.exists():
        log(f"creating venv {args.venv}")
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    check = subprocess.run([str(py), "-c", "import lbmpy, pystencils, numpy"],
                           capture_output=True, text=True)
    if check.returncode != 0:
        log(f"installing {args.lbmpy_spec} into {args.venv} with pip")
        subprocess.run([str(py), "-m", "pip", "install", "--quiet", *shlex.split(args.lbmpy_spec), "numpy"],
                       check=True)
    env = dict(os.environ)
    env[INNER_ENV] = "1"
    env.setdefault(CMDLINE_ENV, shlex.join(["python3", sys.argv[0], *argv]))
    env["OMP_NUM_THREADS"] = str(args.threads)
    env["RAYON_NUM_THREADS"] = str(args.threads)
    sys.stdout.flush()
    sys.stderr.flush()
    os.execve(str(py), [str(py), str(Path(__file__).resolve()), *argv], env)


# ---------------------------------------------------------------------------------------------
# measurements (inside the venv)
# ---------------------------------------------------------------------------------------------

def copy_bandwidth(mb, runs, threads):
    """Median copy bandwidth (bytes read + written per second) for 1 and `threads` threads."""
    import numpy as np
    from concurrent.futures import ThreadPoolExecutor

    n = mb * 1024 * 1024 // 4
    src = np.ones(n, dtype=np.float32)
    dst = np.zeros(n, dtype=np.float32)  # touched, so page faults are not timed
    nbytes = 2 * src.nbytes

    def timed(fn):
        fn()  # warm-up
        ts = []
        for _ in range(runs):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        return nbytes / statistics.median(ts)

    one = timed(lambda: np.copyto(dst, src))
    bounds = [n * i // threads for i in range(threads + 1)]
    with ThreadPoolExecutor(max_workers=threads) as pool:
        def split():
            # numpy releases the GIL inside copyto for plain dtypes, so the slices copy in parallel
            list(pool.map(lambda i: np.copyto(dst[bounds[i]:bounds[i + 1]], src[bounds[i]:bounds[i + 1]]),
                          range(threads)))
        many = timed(split)
    ok = bool(dst[0] == 1.0 and dst[-1] == 1.0)
    return one, many, ok  # the arrays are freed on return


def omp_max_threads():
    try:
        import ctypes
        return ctypes.CDLL("libgomp.so.1").omp_get_max_threads()
    except Exception:
        return None


def lbmpy_run(args, pattern, method_name="srt"):
    """Build and time lbmpy's D3Q19 kernel (SRT by default) with the given streaming pattern."""
    import numpy as np
    import pystencils as ps
    import sympy as sp
    from lbmpy import (LBMConfig, LBMOptimisation, LBStencil, Method, Stencil, SubgridScaleModel,
                       create_lb_function, pdf_initialization_assignments, relaxation_rate_from_magic_number)
    from lbmpy.advanced_streaming import LBMPeriodicityHandling
    from lbmpy.advanced_streaming.utility import Timestep, get_timesteps, is_inplace

    nx, ny, nz = args.grid
    cells = nx * ny * nz
    stencil = LBStencil(Stencil.D3Q19)
    inplace = is_inplace(pattern)

    dh = ps.create_data_handling(domain_size=(nx, ny, nz), periodicity=True,
                                 default_target=ps.Target.CPU, default_ghost_layers=1)
    src = dh.add_array("src", values_per_cell=stencil.Q, dtype=np.float32, layout="fzyx")
    dst = None if inplace else dh.add_array_like("dst", "src")

    config = ps.CreateKernelConfig(target=ps.Target.CPU, default_dtype="float32")
    config.cpu.openmp.enable = True

    if method_name == "srt":
        method_kw = dict(method=Method.SRT, relaxation_rate=args.omega)
        kernel_params = {}
    else:  # lbmpy's Smagorinsky model needs the shear rate as a symbol, passed at run time
        omega = sp.Symbol("omega")
        method_kw = dict(method=Method.TRT, compressible=True,
                         relaxation_rates=[omega, relaxation_rate_from_magic_number(omega, sp.Rational(3, 16))],
                         subgrid_scale_model=(SubgridScaleModel.SMAGORINSKY, 0.16))
        kernel_params = {"omega": args.omega}

    t0 = time.perf_counter()
    kernels = []
    for ts in get_timesteps(pattern):  # (BOTH,) for pull, (EVEN, ODD) for aa
        lbm_config = LBMConfig(stencil=stencil, streaming_pattern=pattern, timestep=ts, **method_kw)
        lbm_opt = LBMOptimisation(symbolic_field=src, symbolic_temporary_field=dst)
        kernels.append(create_lb_function(lbm_config=lbm_config, lbm_optimisation=lbm_opt, config=config))
    method = kernels[0].method
    zeroth = Timestep.EVEN if inplace else Timestep.BOTH
    init = pdf_initialization_assignments(method, 1.0, (0.05, 0.02, 0.01), src,
                                          streaming_pattern=pattern, previous_timestep=zeroth)
    init_kernel = ps.create_kernel(init, config=ps.CreateKernelConfig(
        target=ps.Target.CPU, default_dtype="float32", ghost_layers=1)).compile()
    build_s = time.perf_counter() - t0

    dh.fill("src", 0.0, ghost_layers=True)
    if dst is not None:
        dh.fill("dst", 0.0, ghost_layers=True)
    dh.run_kernel(init_kernel)
    sync = LBMPeriodicityHandling(stencil, dh, "src", streaming_pattern=pattern)
    arr = dh.gather_array("src", ghost_layers=False)
    mass0 = float(arr.astype(np.float64).sum())
    scale = float(np.abs(arr).astype(np.float64).sum()) or 1.0
    del arr

    state = {"ts": zeroth}

    def step():
        sync(state["ts"])
        if inplace:
            state["ts"] = state["ts"].next()
            dh.run_kernel(kernels[state["ts"].idx], **kernel_params)
        else:
            dh.run_kernel(kernels[0], **kernel_params)
            dh.swap("src", "dst")

    for _ in range(args.warmup):
        step()

    times = []
    for _ in range(args.repeats):
        t = time.perf_counter()
        for _ in range(args.steps):
            step()
        times.append(time.perf_counter() - t)
    med = statistics.median(times)

    # how much of a step the Python-side periodic copy costs (timed alone); it also leaves every
    # population of the aa pattern back inside the interior for the mass check below
    t = time.perf_counter()
    for _ in range(args.steps):
        sync(state["ts"])
    sync_s = (time.perf_counter() - t) / args.steps

    arr = dh.gather_array("src", ghost_layers=False)
    finite = bool(np.isfinite(arr).all())
    # lbmpy stores f - w (zero-centred), so the sum is the total density deviation; a broken
    # periodic exchange would pull ghost-layer zeros and change it
    mass_drift = abs(float(arr.astype(np.float64).sum()) - mass0) / scale
    res = {
        "pattern": pattern,
        "method": method_name,
        "mlups": cells * args.steps / med / 1e6,
        "mlups_runs": [cells * args.steps / x / 1e6 for x in times],
        "step_ms": med / args.steps * 1e3,
        "sync_ms": sync_s * 1e3,
        "build_s": build_s,
        "finite": finite,
        "mass_drift": mass_drift,
        "omp_threads": omp_max_threads(),
        "compressible": method.conserved_quantity_computation.compressible,
    }
    return res  # the fields are freed on return, before aero's bench runs


BENCH_ID_SKIP = ("Benchmarking ", "Found ", "Gnuplot", "WARNING", "Warning", "Running ", "Compiling ",
                 "Finished ", "change:", "time:", "thrpt:", "Performance ", "No change", "Change within")
ELEM_UNIT = {"elem/s": 1e-6, "Kelem/s": 1e-3, "Melem/s": 1.0, "Gelem/s": 1e3}  # -> M elem/s
BYTE_UNIT = {"B/s": 1.0, "KiB/s": 2.0 ** 10, "MiB/s": 2.0 ** 20, "GiB/s": 2.0 ** 30,
             "KB/s": 1e3, "MB/s": 1e6, "GB/s": 1e9}  # -> B/s
THRPT_VALUE = re.compile(r"([0-9.]+)\s*(Gelem/s|Melem/s|Kelem/s|elem/s|GiB/s|MiB/s|KiB/s|GB/s|MB/s|KB/s|B/s)")


def parse_criterion(text):
    """Criterion's report lines -> [{"id", "time", "kind": "elem"|"bytes", "value"}].

    "value" is the thrpt point estimate (the middle of the three numbers): M elem/s for
    Throughput::Elements, bytes/s for Throughput::Bytes. The "change" block that follows a
    comparison with an earlier run also has a thrpt line, in percent; it is ignored.
    """
    ansi = re.compile(r"\x1b\[[0-9;]*m")
    out = []
    last_id = None
    current = None
    for raw in text.splitlines():
        line = ansi.sub("", raw.split("\r")[-1]).rstrip()
        if not line.strip():
            continue
        m = re.match(r"^(\S.*?)\s+time:\s+\[(.*)\]", line)
        if m:
            current = {"id": m.group(1).strip(), "time": m.group(2)}
            continue
        m = re.match(r"^\s+time:\s+\[(.*)\]", line)
        if m:
            current = {"id": last_id or "?", "time": m.group(1)}
            continue
        m = re.match(r"^\s+thrpt:\s+\[(.*)\]", line)
        if m and current is not None:
            vals = THRPT_VALUE.findall(m.group(1))
            if len(vals) == 3:
                v, unit = vals[1]
                t = current["time"].split()
                current["time"] = " ".join(t[2:4]) if len(t) == 6 else current["time"]
                if unit in ELEM_UNIT:
                    current.update(kind="elem", value=float(v) * ELEM_UNIT[unit])
                else:
                    current.update(kind="bytes", value=float(v) * BYTE_UNIT[unit])
                out.append(current)
                current = None
            continue
        if not line.startswith((" ", "\t")) and not line.startswith(BENCH_ID_SKIP):
            last_id = line.strip()
    return out


def bench_box():
    """The box size declared in benches/lattice.rs, if it is written as `BOX: [usize; 3] = [..]`."""
    try:
        src = (REPO / "benches" / "lattice.rs").read_text()
    except OSError:
        return None
    m = re.search(r"BOX\s*:\s*\[usize;\s*3\]\s*=\s*\[\s*(\d+)\s*,\s*(\d+)\s*,\s*(\d+)\s*\]", src)
    return " x ".join(m.groups()) if m else None


def aero_run(args):
    """Run aero's criterion bench; returns (results, extra lines it printed, note or None)."""
    bench = REPO / "benches" / "lattice.rs"
    if args.aero == "off":
        return [], [], "skipped (--aero off)"
    if not bench.exists():
        return [], [], "skipped: benches/lattice.rs does not exist yet"
    if args.quick and args.aero == "auto":
        return [], [], "skipped under --quick (pass --aero on to run it)"
    cmd = ["cargo", "bench", "-p", "aero-benches", "--bench", "lattice", "--", "--noplot", *shlex.split(args.bench_args)]
    env = dict(os.environ)
    env["RAYON_NUM_THREADS"] = str(args.threads)
    env.pop("OMP_NUM_THREADS", None)
    log("running: " + shlex.join(cmd) + f"  (RAYON_NUM_THREADS={args.threads})")
    try:
        proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True, errors="replace")
    except FileNotFoundError:
        return [], [], "skipped: cargo not found"
    lines = []
    for line in proc.stdout:
        lines.append(line)
        sys.stderr.write("  | " + line)
        sys.stderr.flush()
    rc = proc.wait()
    text = "".join(lines)
    results = parse_criterion(text)
    extra = [ln.strip() for ln in text.splitlines() if re.search(r"bytes per cell", ln)]
    if rc != 0:
        return results, extra, f"cargo bench exited with status {rc}"
    if not any(r["kind"] == "elem" for r in results):
        return results, extra, "cargo bench ran but printed no criterion thrpt line in elem/s"
    return results, extra, None


def stencil_of(bench_id):
    """(name, bytes per cell update) for a bench id: D3Q27 if it says so, else D3Q19."""
    if re.search(r"d3q27", bench_id, re.I):
        return "D3Q27", 27 * 4 * 2
    return "D3Q19", BYTES_PER_CELL


def last_level_cache():
    """(label, bytes) of the highest-level cache that sysfs reports for cpu0, e.g. ('L3 32768K', 33554432)."""
    best = (0, None, None)
    for d in Path("/sys/devices/system/cpu/cpu0/cache").glob("index*"):
        try:
            level = int((d / "level").read_text())
            size = (d / "size").read_text().strip()
        except (OSError, ValueError):
            continue
        m = re.fullmatch(r"(\d+)([KMG]?)", size)
        nbytes = int(m.group(1)) * {"": 1, "K": 2 ** 10, "M": 2 ** 20, "G": 2 ** 30}[m.group(2)] if m else None
        if level > best[0]:
            best = (level, f"L{level} {size}", nbytes)
    return best[1] or "unknown", best[2]


def cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def inner_main(args):
    # libgomp reads this when the first generated kernel is loaded, which happens below
    os.environ["OMP_NUM_THREADS"] = str(args.threads)
    import numpy as np
    started = datetime.datetime.now(datetime.timezone.utc)
    load0 = os.getloadavg()
    nx, ny, nz = args.grid
    grid = f"{nx} x {ny} x {nz}"
    cells = nx * ny * nz

    log(f"copy bandwidth: {args.copy_mb} MiB float32, {args.copy_runs} runs, 1 and {args.threads} threads")
    bw1, bwn, copy_ok = copy_bandwidth(args.copy_mb, args.copy_runs, args.threads)
    bw = bwn
    roof = bw / BYTES_PER_CELL / 1e6
    log(f"copy: {bw1 / 1e9:.2f} GB/s (1 thread), {bwn / 1e9:.2f} GB/s ({args.threads} threads); "
        f"roofline {roof:.1f} MLUPs")

    rows = []  # (engine, kernel, grid, threads, mlups or None, note, bytes per cell of its roofline)
    notes = []
    lb_results = []
    if not args.skip_lbmpy:
        for method_name in args.methods:
            mlabel = "SRT" if method_name == "srt" else "TRT + Smagorinsky (compressible)"
            for pattern in args.patterns:
                kernel = (f"D3Q19 {mlabel} FP32, " +
                          ("pull (two fields)" if pattern == "pull" else "aa (in place)"))
                log(f"lbmpy {method_name} {pattern}: building and timing on {grid} with {args.threads} threads")
                try:
                    r = lbmpy_run(args, pattern, method_name)
                except Exception as e:  # report, never invent a number
                    import traceback
                    traceback.print_exc()
                    rows.append(("lbmpy", kernel, grid, args.threads, None,
                                 f"failed: {type(e).__name__}: {e}", BYTES_PER_CELL))
                    continue
                lb_results.append(r)
                rows.append(("lbmpy", kernel, grid, args.threads, r["mlups"], None, BYTES_PER_CELL))
                log(f"lbmpy {method_name} {pattern}: {r['mlups']:.1f} MLUPs "
                    f"(runs {', '.join(f'{x:.1f}' for x in r['mlups_runs'])}), "
                    f"build {r['build_s']:.1f} s, finite={r['finite']}")
                if not r["finite"]:
                    notes.append(f"lbmpy {method_name} {pattern}: the field held non-finite values after the run")
                if not r["mass_drift"] < 2e-5:
                    notes.append(f"lbmpy {method_name} {pattern}: mass not conserved (drift {r['mass_drift']:.1e}); "
                                 "the periodic exchange may be wrong, treat its MLUPs with care")

    import gc
    gc.collect()  # give lbmpy's fields back before aero's bench allocates its own
    aero_results, aero_extra, aero_note = aero_run(args)
    aero_grid = bench_box() or "see benches/lattice.rs"
    aero_copy = []
    for r in aero_results:
        if r["kind"] == "elem":
            q, bpc = stencil_of(r["id"])
            rows.append(("aero", f"{r['id']} (criterion time {r['time']})", aero_grid, args.threads,
                         r["value"], None, bpc))
        else:
            aero_copy.append(r)
    if aero_note:
        rows.append(("aero", "benches/lattice.rs", "—", args.threads, None, aero_note, BYTES_PER_CELL))

    load1 = os.getloadavg()
    import lbmpy
    import pystencils
    gxx = subprocess.run(["g++", "--version"], capture_output=True, text=True).stdout.splitlines()

    print()
    print(f"## D3Q19 speed on this machine ({started:%Y-%m-%d %H:%M} UTC)")
    print()
    print("| engine | kernel | grid | threads | MLUPs (median) | fraction of roofline |")
    print("|---|---|---|---|---|---|")
    print(f"| numpy copy | {args.copy_mb} MiB float32, {args.threads} threads: {bwn / 1e9:.2f} GB/s "
          f"(1 thread: {bw1 / 1e9:.2f} GB/s) | — | {args.threads} | **roofline {roof:.1f}** "
          f"(= {bw / 1e9:.2f} GB/s / 152 B) | 1.00 |")
    for engine, kernel, g, th, mlups, note, bpc in rows:
        if mlups is None:
            print(f"| {engine} | {kernel} | {g} | {th} | — ({note}) | — |")
        elif bpc == BYTES_PER_CELL:
            print(f"| {engine} | {kernel} | {g} | {th} | {mlups:.1f} | {mlups / roof:.2f} |")
        else:  # D3Q27: against its own roofline, bandwidth / 216 B
            own = bw / bpc / 1e6
            print(f"| {engine} | {kernel} | {g} | {th} | {mlups:.1f} | {mlups / own:.2f} of the D3Q27 "
                  f"roofline ({own:.1f} = bandwidth / {bpc} B) |")
    print()
    print(f"- command: `{os.environ.get(CMDLINE_ENV, shlex.join(sys.argv))}`")
    print(f"- date: {started:%Y-%m-%d %H:%M:%S} UTC; load average at start {load0[0]:.2f}, "
          f"at end {load1[0]:.2f}; niceness {os.nice(0)}; {os.cpu_count()} logical CPUs: {cpu_model()}")
    print(f"- lbmpy {lbmpy.__version__}, pystencils {pystencils.__version__}, numpy {np.__version__}, "
          f"Python {platform.python_version()}, {gxx[0] if gxx else 'g++ ?'}")
    if not args.skip_lbmpy:
        print(f"- lbmpy: {cells} cells ({grid}), {args.warmup} warm-up steps, then {args.repeats} x "
              f"{args.steps} timed steps, median; a step = LBMPeriodicityHandling ghost-layer copy + "
              f"generated kernel (+ field swap for pull); (shear) relaxation rate {args.omega}, "
              f"layout fzyx (SoA), OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}")
    for r in lb_results:
        print(f"  - {r['method']} {r['pattern']}: {r['step_ms']:.2f} ms/step, of which periodic sync {r['sync_ms']:.2f} ms "
              f"({100 * r['sync_ms'] / r['step_ms']:.0f} %, single-threaded numpy); runs "
              f"{', '.join(f'{x:.1f}' for x in r['mlups_runs'])} MLUPs; code generation + compile "
              f"(or pystencils' cache) {r['build_s']:.1f} s; OpenMP max threads {r['omp_threads']}; "
              f"compressible={r['compressible']}; field finite after run: {r['finite']}; "
              f"mass drift {r['mass_drift']:.1e} (relative to sum |f - w|)")
    if aero_results:
        print(f"- aero: `cargo bench -p aero-benches --bench lattice -- --noplot{(' ' + args.bench_args) if args.bench_args else ''}` "
              f"with RAYON_NUM_THREADS={args.threads}; MLUPs = criterion thrpt point estimate in Melem/s "
              f"(the middle of its three numbers); grid read from benches/lattice.rs")
        try:
            head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True,
                                  text=True).stdout.strip()
            dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO,
                                   capture_output=True, text=True).stdout.strip()
            print(f"  - aero source: commit {head or '?'}"
                  + (" plus uncommitted changes in the work tree" if dirty else ", clean work tree"))
        except OSError:
            pass
        for r in aero_copy:
            print(f"  - {r['id']}: {r['value'] / 1e9:.2f} GB/s (Rust, criterion thrpt point estimate, "
                  f"as the bench counts bytes; numpy's figure above is the roofline basis)")
        for ln in aero_extra:
            print(f"  - the bench printed: {ln} (its own figure, not used here)")
    print(f"- roofline: {BYTES_PER_CELL} B per cell update (19 x 4 B read + 19 x 4 B written); copy bandwidth "
          f"counts bytes read + written and is the median of {args.copy_runs} copies"
          + ("" if copy_ok else " (copy check FAILED)")
          + "; a two-field pull kernel without streaming stores also pays write-allocate reads of the "
            "destination, so its real traffic is up to 228 B per cell")
    field_mb = (nx + 2) * (ny + 2) * (nz + 2) * 19 * 4 / 1e6
    llc_label, llc_bytes = last_level_cache()
    if not args.skip_lbmpy:
        print(f"- lbmpy working set: {field_mb:.0f} MB per PDF field (ghost layers included; pull holds two, "
              f"aa one); last-level cache reported by sysfs: {llc_label}")
        small = [pat for pat in args.patterns
                 if (field_mb * 1e6 * (2 if pat == "pull" else 1)) < (llc_bytes or 64e6)]
        if small:
            copy_fits = 2 * args.copy_mb * 2 ** 20 < (llc_bytes or 64e6)
            print(f"- CAUTION: the lbmpy field(s) of {', '.join(small)} fit in the {llc_label} cache this machine "
                  f"reports, so those MLUPs may exceed the memory roofline "
                  + (f"(the numpy copy's {2 * args.copy_mb} MiB fit in it too, so the roofline above is not a "
                     f"memory figure either; use --copy-mb 512 or more)" if copy_fits else
                     f"(the numpy copy's {2 * args.copy_mb} MiB do not fit in it)")
                  + "; a grid whose fields exceed the cache (e.g. --grid 512x256x128) gives a memory-bound figure")
        if llc_bytes and aero_extra:
            for ln in aero_extra:
                m = re.match(r"(\S+): ([0-9.]+) bytes per cell", ln)
                box = bench_box()
                if m and box:
                    bcells = 1
                    for v in box.split(" x "):
                        bcells *= int(v)
                    held = float(m.group(2)) * bcells
                    if held < llc_bytes:
                        print(f"- CAUTION: aero's {m.group(1)} holds {held / 1e6:.0f} MB, less than the {llc_label} "
                              f"cache, so its box is not larger than the caches on this machine")
    for n in notes:
        print(f"- {n}")


def main():
    argv = sys.argv[1:]
    args = parse_args(argv)
    os.chdir(REPO)
    if os.environ.get(INNER_ENV) != "1":
        ensure_venv_and_reexec(args, argv)  # does not return
    inner_main(args)


if __name__ == "__main__":
    main()
