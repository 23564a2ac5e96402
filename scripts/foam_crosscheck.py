#!/usr/bin/env python3
"""Cross-check of aero's lattice tunnel with OpenFOAM on exactly the same cells.

For each case (the car, then each design height map) the script runs
`aero evaluate --solver lattice --lattice-case lattice.json`, builds an OpenFOAM case from
that description and runs it for the same physical time, then compares the drag averaged
over the same final window. Every setting comes from aero's JSON (cells, cell edge, solid
cells, faces, inflow, density, viscosity, Smagorinsky constant, times), so the script
follows aero's defaults, whatever they are.

    nice -n 10 scripts/foam_crosscheck.py --car f1 --nx 32 -- --lattice-reynolds 1000
    nice -n 10 scripts/foam_crosscheck.py --car-heightmap car.png --heightmap design.png \\
        --out out/foam -- --lattice-reynolds 1000

Arguments after `--` go to `aero evaluate` unchanged (the lattice's settings). Results:
`OUT/results.json`, `OUT/results.csv` (one row per case) and `OUT/results.md` (a markdown
table); each case's lattice JSON, OpenFOAM case and logs are under `OUT/<case>/`.

The OpenFOAM case (OpenFOAM v1912, incompressible `pimpleFoam`):

- Mesh: `blockMesh` of one block with aero's `nx x ny x nz` cubic cells of edge `dx`
  (blockMesh numbers cells x fastest, then y, then z, as aero does), then
  `subsetMesh fluid -patch car -overwrite` with the fluid cells as a cellSet: aero's lattice
  cell for cell, the faces between fluid and solid cells becoming the patch `car`. (aero's
  half-way bounce-back puts its walls on exactly those faces.)
- Boundaries, from each face's rule: inlet `fixedValue` U, zero-gradient p; outlet p = 0
  with U `inletOutlet` (zero gradient out, no backflow, as aero's outlet); an open side or
  top (aero's outlet rule on a face along the stream) p = 0 with U
  `pressureInletOutletVelocity` (zero gradient out; in, the flux's normal velocity and the
  free stream's tangential one, as aero's open faces); `slip` faces;
  a moving wall (the rolling road, or a yawed tunnel's sides) `fixedValue` at its velocity,
  zero-gradient p; car `noSlip`, zero-gradient p.
- Air: ν is the kinematic viscosity the lattice represents (|U| L / Re from aero), ρ only
  scales the forces (`forces` function object with `rhoInf` = aero's air density, so N).
- Turbulence: `laminar` when aero's Smagorinsky constant C_s is 0; else LES `Smagorinsky`
  with `cubeRootVol` delta (deltaCoeff 1, so Δ = dx, aero's filter width of one cell) and no
  wall damping (aero has none). OpenFOAM's model gives ν_t = C_k Δ √k with k from
  C_e, which for incompressible flow is ν_t = C_k √(C_k / C_e) Δ² |S|, |S| = √(2 S:S);
  aero's is ν_t = (C_s Δ)² |S|, so C_s² = C_k √(C_k / C_e). The script keeps OpenFOAM's
  C_e = 1.048 and sets C_k = (C_s² √C_e)^(2/3). ν_t on the walls is zero-gradient (the
  near-wall cell's), as the lattice relaxes its wall cells with their own eddy viscosity;
  with aero's `--wall-model spalding` the car's walls take `nutUSpaldingWallFunction` with
  the same constants (κ 0.41, E 9.8), which sets the wall's ν_t so that the stress is the
  law of the wall's for the near-wall cell's speed, as aero's slip wall does.
- Schemes, all second order: time `backward`; gradients `Gauss linear`; convection
  `Gauss LUST grad(U)` for LES, `Gauss limitedLinearV 1` when laminar (TVD, bounded on the
  coarse grid); Laplacians `Gauss linear corrected` (the mesh is orthogonal).
- Time: starts from the uniform inflow everywhere (as aero does), time step adjusted to a
  Courant number of at most 0.5 (`maxCo 0.5`, first step at Co 0.2 of the inflow), for aero's
  simulated time; the forces are averaged, weighted by time step, over aero's averaging
  window at the end. PIMPLE with one outer corrector and two pressure correctors (PISO).

What differs by construction: aero's lattice Boltzmann is weakly compressible (Mach
√3 × lattice speed) and its inlet and outlet are lattice boundary rules, not the finite-
volume ones; the flow is unsteady and both averages are over a finite window.
"""

import argparse
import csv
import json
import math
import os
import re
import shutil
import struct
import subprocess
import sys

from foam_results import ResultError, face_pressures, markdown, read_forces, window_mean
import time
import zlib
from pathlib import Path

FOAM_BASHRC = "/usr/share/openfoam/etc/bashrc"
# OpenFOAM's default C_e of the Smagorinsky model.
SMAGORINSKY_CE = 1.048
MAX_COURANT = 0.5
FIRST_COURANT = 0.2
# Column width of a --box, m.
BOX_VOXEL_SIZE = 0.1
# Flags the script sets itself and so refuses after `--`.
OWN_FLAGS = ("--solver", "--lattice-case", "--json", "--car", "--heightmap", "--mesh", "--nx")
FACES = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")
PATCH_FACES = {
    "x_min": "(0 4 7 3)",
    "x_max": "(1 2 6 5)",
    "y_min": "(0 1 5 4)",
    "y_max": "(3 7 6 2)",
    "z_min": "(0 3 2 1)",
    "z_max": "(4 5 6 7)",
}


class Failure(Exception):
    """A failure with a message for the user."""


def parse_args(argv):
    if "--" in argv:
        cut = argv.index("--")
        own, passed = argv[:cut], argv[cut + 1 :]
    else:
        own, passed = argv, []
    p = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="Arguments after -- go to `aero evaluate` unchanged.",
    )
    car = p.add_mutually_exclusive_group(required=True)
    car.add_argument("--car", help="built-in car (aero evaluate --car)")
    car.add_argument("--car-heightmap", type=Path, help="the car as a height-map PNG")
    car.add_argument(
        "--box",
        type=parse_box,
        help="the car as a box of LxWxH columns (a validation body, e.g. 16x8x6)",
    )
    p.add_argument(
        "--voxel-size",
        type=float,
        help=f"column width of --box, m (default {BOX_VOXEL_SIZE})",
    )
    p.add_argument("--nx", type=int, help="columns along a built-in car (aero evaluate --nx)")
    p.add_argument(
        "--heightmap",
        type=Path,
        action="append",
        default=[],
        help="a design's height-map PNG (repeatable): its drag change from the car is "
        "reported in both solvers",
    )
    p.add_argument(
        "--aero",
        type=Path,
        default=Path(__file__).resolve().parent.parent / "target" / "release" / "aero",
        help="aero binary (default: this tree's target/release/aero)",
    )
    p.add_argument("--out", type=Path, default=Path("out/foam_crosscheck"), help="output folder")
    p.add_argument(
        "--foam-bashrc",
        type=Path,
        default=Path(os.environ.get("FOAM_BASHRC", FOAM_BASHRC)),
        help=f"OpenFOAM's environment script (default {FOAM_BASHRC}, or $FOAM_BASHRC)",
    )
    p.add_argument(
        "--np",
        type=int,
        default=1,
        help="OpenFOAM processes (decomposePar + mpirun) (default 1)",
    )
    args = p.parse_args(own)
    if args.voxel_size is not None and args.box is None:
        p.error("--voxel-size: only for --box (give aero's own --voxel-size after --)")
    args.voxel_size = BOX_VOXEL_SIZE if args.voxel_size is None else args.voxel_size
    if not (math.isfinite(args.voxel_size) and 0.001 <= args.voxel_size <= 10):
        p.error(f"--voxel-size: must be within 0.001..10 m, got {args.voxel_size}")
    if args.nx is not None and args.car is None:
        p.error("--nx: only for --car (a height map has its own columns)")
    if args.nx is not None and args.nx < 4:
        p.error(f"--nx: at least 4 columns, got {args.nx}")
    if args.np < 1:
        p.error(f"--np: at least 1 process, got {args.np}")
    if args.heightmap and args.box is not None:
        p.error("--heightmap: a design needs --car or --car-heightmap (a box has no designs)")
    for flag in OWN_FLAGS:
        if any(a == flag or a.startswith(flag + "=") for a in passed):
            p.error(f"{flag} after --: the script sets it itself; give the car before --")
    for path in [args.car_heightmap, *args.heightmap]:
        if path is not None and not path.is_file():
            p.error(f"--heightmap/--car-heightmap: no such file {path}")
    if not (args.aero.is_file() and os.access(args.aero, os.X_OK)):
        p.error(f"--aero: {args.aero} is not an executable (build it: cargo build --release)")
    args.passed = passed
    return args


def parse_box(text):
    try:
        dims = [int(v) for v in text.lower().split("x")]
    except ValueError:
        dims = []
    if len(dims) != 3 or not all(1 <= d <= 255 for d in dims) or dims[0] < 4:
        raise argparse.ArgumentTypeError(
            f"must look like 16x8x6 (columns long, wide, high; length at least 4, each at "
            f"most 255), got {text!r}"
        )
    return dims


def write_box_png(path, length, width, height):
    """An 8-bit grayscale height map of `length x width` columns, each `height` voxels tall."""

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    raw = b"".join(b"\0" + bytes([height]) * length for _ in range(width))
    png = b"\x89PNG\r\n\x1a\n"
    png += chunk(b"IHDR", struct.pack(">IIBBBBB", length, width, 8, 0, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
    path.write_bytes(png)


# ---------------------------------------------------------------- aero


def run_aero(args, car_flags, case_dir):
    """Runs aero's lattice tunnel on one car; returns its lattice description and wall time."""
    case_json = case_dir / "lattice.json"
    cmd = [str(args.aero), "evaluate", *car_flags, "--solver", "lattice"]
    cmd += ["--lattice-case", str(case_json), "--json", *args.passed]
    start = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if out.returncode != 0:
        raise Failure(f"aero evaluate failed ({' '.join(cmd)}):\n{out.stderr.strip()}")
    (case_dir / "aero.json").write_text(out.stdout)
    lat = check_layout(json.loads(case_json.read_text()), case_json)
    report = json.loads(out.stdout)
    lat["drag_force_stderr"] = report.get("drag_force_stderr", float("nan"))
    # Where aero's drag acts, and the drag on its faces (pressure and wall stress, as
    # OpenFOAM takes them) beside its momentum exchange.
    lat["drag_breakdown"] = report.get("drag_breakdown", {})
    return lat, seconds


def check_layout(lat, path):
    """The parts of aero's lattice JSON the case needs, checked."""
    need = ["cells", "dx", "solid_height", "faces", "inflow_velocity", "air_density"]
    need += ["kinematic_viscosity", "smagorinsky", "simulated_time", "averaging_time"]
    missing = [k for k in need if k not in lat]
    if missing:
        raise Failure(f"{path}: missing {', '.join(missing)} (an older aero?)")
    nx, ny, nz = lat["cells"]
    rows = lat["solid_height"]
    if len(rows) != ny or any(len(r) != nx for r in rows):
        raise Failure(f"{path}: solid_height must be [ny][nx] = [{ny}][{nx}]")
    if any(not 0 <= h <= nz for r in rows for h in r):
        raise Failure(f"{path}: solid_height must be within 0..{nz}")
    for face in FACES:
        rule = lat["faces"][face]["rule"]
        if rule not in ("inlet", "outlet", "slip", "wall"):
            raise Failure(f"{path}: face {face} is '{rule}', which the cross-check cannot model")
    if lat["simulated_time"] <= 0 or not 0 < lat["averaging_time"] <= lat["simulated_time"]:
        raise Failure(f"{path}: no lattice run recorded (simulated_time, averaging_time)")
    return lat


# ---------------------------------------------------------------- OpenFOAM case files


def foam_file(path, cls, body, location=None):
    path.parent.mkdir(parents=True, exist_ok=True)
    loc = f'    location    "{location}";\n' if location else ""
    header = (
        "FoamFile\n{\n    version     2.0;\n    format      ascii;\n"
        f"    class       {cls};\n{loc}    object      {path.name};\n}}\n\n"
    )
    path.write_text(header + body)


def vec(v):
    return "(" + " ".join(f"{c:.10g}" for c in v) + ")"


def write_mesh_dicts(case, lat):
    nx, ny, nz = lat["cells"]
    dx = lat["dx"]
    lx, ly, lz = nx * dx, ny * dx, nz * dx
    corners = [(0, 0, 0), (lx, 0, 0), (lx, ly, 0), (0, ly, 0)]
    corners += [(x, y, lz) for x, y, _ in corners]
    patches = "".join(
        f"    {face}\n    {{\n        type {'patch' if rule in ('inlet', 'outlet') else 'wall'};\n"
        f"        faces ({PATCH_FACES[face]});\n    }}\n"
        for face, rule in ((f, lat["faces"][f]["rule"]) for f in FACES)
    )
    # `car` starts empty: subsetMesh moves the exposed faces into it.
    patches += "    car\n    {\n        type wall;\n        faces ();\n    }\n"
    body = (
        "scale 1;\n\nvertices\n(\n"
        + "".join(f"    {vec(c)}\n" for c in corners)
        + ");\n\nblocks\n(\n"
        + f"    hex (0 1 2 3 4 5 6 7) ({nx} {ny} {nz}) simpleGrading (1 1 1)\n);\n\n"
        + f"edges ();\n\nboundary\n(\n{patches});\n"
    )
    foam_file(case / "system" / "blockMeshDict", "dictionary", body, "system")


def fluid_cells(lat):
    """Indices (x fastest, then y, then z) of the fluid cells."""
    nx, ny, nz = lat["cells"]
    rows = lat["solid_height"]
    return [
        x + nx * (y + ny * z)
        for z in range(nz)
        for y in range(ny)
        for x in range(nx)
        if z >= rows[y][x]
    ]


def write_fluid_set(case, cells):
    body = f"{len(cells)}\n(\n" + "\n".join(map(str, cells)) + "\n)\n"
    path = case / "constant" / "polyMesh" / "sets" / "fluid"
    foam_file(path, "cellSet", body, "constant/polyMesh/sets")


def smagorinsky_ck(cs):
    """C_k that makes OpenFOAM's Smagorinsky model aero's for C_e = SMAGORINSKY_CE."""
    return (cs * cs * math.sqrt(SMAGORINSKY_CE)) ** (2.0 / 3.0)


def write_physics(case, lat):
    foam_file(
        case / "constant" / "transportProperties",
        "dictionary",
        f"transportModel Newtonian;\n\nnu {lat['kinematic_viscosity']:.10g};\n",
        "constant",
    )
    cs = lat["smagorinsky"]
    if cs == 0:
        turbulence = "simulationType laminar;\n"
    else:
        turbulence = (
            "simulationType LES;\n\nLES\n{\n    LESModel Smagorinsky;\n    turbulence on;\n"
            "    printCoeffs on;\n    delta cubeRootVol;\n"
            "    cubeRootVolCoeffs\n    {\n        deltaCoeff 1;\n    }\n"
            f"    SmagorinskyCoeffs\n    {{\n        Ck {smagorinsky_ck(cs):.10g};\n"
            f"        Ce {SMAGORINSKY_CE};\n    }}\n}}\n"
        )
    foam_file(case / "constant" / "turbulenceProperties", "dictionary", turbulence, "constant")


def write_fields(case, lat):
    """0/U, 0/p (and 0/nut for LES) from each face's rule."""
    inflow = lat["inflow_velocity"]
    u, p = {}, {}
    for face in FACES:
        f = lat["faces"][face]
        if f["rule"] == "inlet":
            u[face] = f"type fixedValue; value uniform {vec(f['velocity'])};"
            p[face] = "type zeroGradient;"
        elif f["rule"] == "outlet" and face == "x_max":
            u[face] = f"type inletOutlet; inletValue uniform (0 0 0); value uniform {vec(inflow)};"
            p[face] = "type fixedValue; value uniform 0;"
        elif f["rule"] == "outlet":
            # An open side or top, as aero's: the free stream's pressure; air leaves with a
            # zero-gradient velocity and enters with the flux's normal velocity and the
            # free stream's along the face.
            u[face] = (
                "type pressureInletOutletVelocity; "
                f"tangentialVelocity uniform {vec(inflow)}; value uniform {vec(inflow)};"
            )
            p[face] = "type fixedValue; value uniform 0;"
        elif f["rule"] == "slip":
            u[face] = p[face] = "type slip;"
        else:
            u[face] = f"type fixedValue; value uniform {vec(f['velocity'])};"
            p[face] = "type zeroGradient;"
    u["car"] = "type noSlip;"
    p["car"] = "type zeroGradient;"

    def field(name, cls, dims, internal, bcs):
        body = f"dimensions {dims};\n\ninternalField uniform {internal};\n\nboundaryField\n{{\n"
        body += "".join(f"    {k}\n    {{\n        {v}\n    }}\n" for k, v in bcs.items())
        foam_file(case / "0" / name, cls, body + "}\n", "0")

    field("U", "volVectorField", "[0 1 -1 0 0 0 0]", vec(inflow), u)
    field("p", "volScalarField", "[0 2 -2 0 0 0 0]", "0", p)
    # aero's law of the wall on the car is Spalding's, with OpenFOAM's constants; without
    # it the wall keeps the near-wall cell's eddy viscosity, as the lattice does.
    spalding = lat.get("wall_model", "no-slip") == "spalding"
    if spalding and lat["smagorinsky"] == 0:
        sys.exit("the law of the wall needs OpenFOAM's LES: give aero a Smagorinsky constant")
    if lat["smagorinsky"] != 0:
        nut = {k: "type zeroGradient;" for k in u}
        if spalding:
            nut["car"] = (
                "type nutUSpaldingWallFunction; kappa 0.41; E 9.8; value uniform 0;"
            )
        field("nut", "volScalarField", "[0 2 -1 0 0 0 0]", "0", nut)


def write_solver_dicts(case, lat, np):
    speed = math.sqrt(sum(c * c for c in lat["inflow_velocity"]))
    end = lat["simulated_time"]
    dt0 = FIRST_COURANT * lat["dx"] / speed
    forces = (
        "    forces\n    {\n        type forces;\n        libs (\"libforces.so\");\n"
        "        writeControl timeStep;\n        writeInterval 1;\n        log false;\n"
        "        patches (car);\n        rho rhoInf;\n"
        f"        rhoInf {lat['air_density']:.10g};\n        CofR (0 0 0);\n    }}\n"
    )
    # The time-mean pressure over aero's averaging window, for the pressure on the faces
    # across the stream (`face_pressures`).
    average = (
        "    pressureMean\n    {\n        type fieldAverage;\n"
        "        libs (\"libfieldFunctionObjects.so\");\n"
        f"        timeStart {end - lat['averaging_time']:.10g};\n"
        "        writeControl writeTime;\n"
        "        fields (p { mean on; prime2Mean off; base time; });\n    }\n"
    )
    control = (
        "application pimpleFoam;\n\nstartFrom startTime;\nstartTime 0;\nstopAt endTime;\n"
        f"endTime {end:.10g};\ndeltaT {dt0:.10g};\nadjustTimeStep yes;\n"
        f"maxCo {MAX_COURANT};\nmaxDeltaT 1;\n"
        f"writeControl adjustableRunTime;\nwriteInterval {end:.10g};\npurgeWrite 0;\n"
        "writeFormat ascii;\nwritePrecision 8;\ntimeFormat general;\ntimePrecision 10;\n"
        f"runTimeModifiable false;\n\nfunctions\n{{\n{forces}{average}}}\n"
    )
    foam_file(case / "system" / "controlDict", "dictionary", control, "system")
    convection = "Gauss LUST grad(U)" if lat["smagorinsky"] != 0 else "Gauss limitedLinearV 1"
    schemes = (
        "ddtSchemes\n{\n    default backward;\n}\n\n"
        "gradSchemes\n{\n    default Gauss linear;\n}\n\n"
        f"divSchemes\n{{\n    default none;\n    div(phi,U) {convection};\n"
        "    div((nuEff*dev2(T(grad(U))))) Gauss linear;\n}\n\n"
        "laplacianSchemes\n{\n    default Gauss linear corrected;\n}\n\n"
        "interpolationSchemes\n{\n    default linear;\n}\n\n"
        "snGradSchemes\n{\n    default corrected;\n}\n"
    )
    foam_file(case / "system" / "fvSchemes", "dictionary", schemes, "system")
    solution = (
        "solvers\n{\n"
        "    p\n    {\n        solver GAMG;\n        smoother GaussSeidel;\n"
        "        tolerance 1e-6;\n        relTol 0.05;\n    }\n"
        "    pFinal\n    {\n        $p;\n        relTol 0;\n    }\n"
        "    U\n    {\n        solver smoothSolver;\n        smoother symGaussSeidel;\n"
        "        tolerance 1e-7;\n        relTol 0;\n    }\n"
        "    UFinal\n    {\n        $U;\n    }\n}\n\n"
        "PIMPLE\n{\n    nOuterCorrectors 1;\n    nCorrectors 2;\n"
        "    nNonOrthogonalCorrectors 0;\n}\n"
    )
    foam_file(case / "system" / "fvSolution", "dictionary", solution, "system")
    if np > 1:
        foam_file(
            case / "system" / "decomposeParDict",
            "dictionary",
            f"numberOfSubdomains {np};\n\nmethod simple;\n\n"
            f"simpleCoeffs\n{{\n    n ({np} 1 1);\n    delta 0.001;\n}}\n",
            "system",
        )


# ---------------------------------------------------------------- running OpenFOAM


def foam_environment(bashrc):
    """The environment after sourcing OpenFOAM's bashrc."""
    if not bashrc.is_file():
        raise Failure(
            f"--foam-bashrc: {bashrc} not found; install OpenFOAM (apt-get install openfoam) "
            "or point --foam-bashrc at its etc/bashrc"
        )
    script = f'. "{bashrc}" >/dev/null 2>&1; env -0'
    out = subprocess.run(["bash", "-c", script], capture_output=True, check=False)
    env = dict(
        item.split("=", 1) for item in out.stdout.decode().split("\0") if "=" in item
    )
    if "WM_PROJECT_DIR" not in env or shutil.which("blockMesh", path=env.get("PATH")) is None:
        raise Failure(f"--foam-bashrc: sourcing {bashrc} did not give OpenFOAM (no blockMesh)")
    return env


def in_case(env, case):
    """`env` for a process running in `case` (OpenFOAM warns when PWD is not its folder)."""
    return {**env, "PWD": str(case.resolve())}


def foam(env, case, *cmd, log_name=None):
    """Runs one OpenFOAM utility in `case`, its output in log.<name>; returns the wall time."""
    log = case / f"log.{log_name or cmd[0]}"
    start = time.perf_counter()
    with open(log, "w") as out:
        r = subprocess.run(
            list(cmd), cwd=case, env=in_case(env, case), stdout=out, stderr=subprocess.STDOUT
        )
    if r.returncode != 0:
        tail = "\n".join(log.read_text().splitlines()[-15:])
        raise Failure(f"{' '.join(cmd)} failed in {case} (see {log}):\n{tail}")
    return time.perf_counter() - start


def run_solver(env, case, cmd, end_time, label):
    """Runs the solver, printing a progress line every 10 s; returns the wall time."""
    log = case / "log.pimpleFoam"
    start = time.perf_counter()
    last_print = start
    with open(log, "w") as out:
        proc = subprocess.Popen(
            cmd, cwd=case, env=in_case(env, case), stdout=out, stderr=subprocess.STDOUT
        )
        while proc.poll() is None:
            time.sleep(1.0)
            if time.perf_counter() - last_print >= 10.0:
                last_print = time.perf_counter()
                t = last_time(log)
                print(
                    f"  {label}: OpenFOAM t = {t:.4g} of {end_time:.4g} s "
                    f"({100 * t / end_time:.0f} %), {last_print - start:.0f} s wall",
                    flush=True,
                )
    if proc.returncode != 0:
        tail = "\n".join(log.read_text().splitlines()[-15:])
        raise Failure(f"{' '.join(cmd)} failed in {case} (see {log}):\n{tail}")
    return time.perf_counter() - start


def last_time(log):
    """The last `Time = ...` of a solver log (0 before the first)."""
    with open(log, "rb") as f:
        f.seek(max(0, os.path.getsize(log) - 20000))
        text = f.read().decode(errors="replace")
    times = re.findall(r"^Time = ([0-9.eE+-]+)", text, re.M)
    return float(times[-1]) if times else 0.0


def mesh_cells(case):
    """Cells of the mesh in constant/polyMesh (from the owner file's note)."""
    head = (case / "constant" / "polyMesh" / "owner").read_text(errors="replace")[:2000]
    m = re.search(r"nCells:\s*(\d+)", head)
    if not m:
        raise Failure(f"cannot read the cell count of {case}/constant/polyMesh/owner")
    return int(m.group(1))


def run_foam(args, env, lat, case_dir, label):
    """Builds and runs the OpenFOAM case for `lat`; returns its results."""
    case = case_dir / "foam"
    if case.exists():
        shutil.rmtree(case)
    case.mkdir(parents=True)
    nx, ny, nz = lat["cells"]
    write_mesh_dicts(case, lat)
    write_solver_dicts(case, lat, args.np)
    write_physics(case, lat)
    start = time.perf_counter()
    foam(env, case, "blockMesh")
    cells = fluid_cells(lat)
    write_fluid_set(case, cells)
    foam(env, case, "subsetMesh", "fluid", "-patch", "car", "-overwrite")
    if mesh_cells(case) != len(cells):
        raise Failure(f"{case}: the mesh has {mesh_cells(case)} cells, the lattice {len(cells)}")
    write_fields(case, lat)
    solver = ["pimpleFoam"]
    if args.np > 1:
        foam(env, case, "decomposePar", "-force")
        solver = ["mpirun", "-np", str(args.np)]
        if os.geteuid() == 0:
            solver.append("--allow-run-as-root")  # Open MPI refuses root otherwise
        solver += ["pimpleFoam", "-parallel"]
    mesh_seconds = time.perf_counter() - start
    print(
        f"  {label}: OpenFOAM mesh of {len(cells)} fluid cells in {mesh_seconds:.1f} s",
        flush=True,
    )
    solve_seconds = run_solver(env, case, solver, lat["simulated_time"], label)
    try:
        pressure, viscous = window_mean(
            read_forces(case), lat["simulated_time"] - lat["averaging_time"]
        )
    except ResultError as e:
        raise Failure(str(e)) from e
    steps = len(re.findall(r"^Time = ", (case / "log.pimpleFoam").read_text(), re.M))
    if args.np > 1:
        foam(env, case, "reconstructPar", "-latestTime")
    foam(env, case, "postProcess", "-func", "writeCellCentres", "-latestTime")
    try:
        front, rear = face_pressures(case, lat)
    except ResultError as e:
        raise Failure(str(e)) from e
    return {
        "foam_front_face_pressure_N": front,
        "foam_rear_face_pressure_N": rear,
        "foam_cells": len(cells),
        "foam_steps": steps,
        "foam_drag_pressure_N": pressure,
        "foam_drag_viscous_N": viscous,
        "foam_drag_N": pressure + viscous,
        "foam_mesh_s": mesh_seconds,
        "foam_solve_s": solve_seconds,
    }


# ---------------------------------------------------------------- the cases


def case_list(args):
    """(label, aero car flags) of the car and each design."""
    if args.car is not None:
        car = ["--car", args.car] + (["--nx", str(args.nx)] if args.nx else [])
        cases = [(args.car + (f"-nx{args.nx}" if args.nx else ""), car)]
    elif args.box is not None:
        label = "box-" + "x".join(map(str, args.box))
        png = args.out / f"{label}.png"
        write_box_png(png, *args.box)
        cases = [(label, ["--heightmap", str(png), "--voxel-size", str(args.voxel_size)])]
    else:
        cases = [(args.car_heightmap.stem, ["--heightmap", str(args.car_heightmap)])]
    for path in args.heightmap:
        cases.append((path.stem, ["--heightmap", str(path)]))
    labels = [c[0] for c in cases]
    if len(set(labels)) != len(labels):
        raise Failure(f"--heightmap: two cases share a file name ({', '.join(labels)})")
    return cases


def main(argv):
    args = parse_args(argv)
    env = foam_environment(args.foam_bashrc)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for label, car_flags in case_list(args):
        case_dir = args.out / label
        case_dir.mkdir(parents=True, exist_ok=True)
        print(f"{label}: aero evaluate {' '.join(car_flags + args.passed)}", flush=True)
        lat, aero_seconds = run_aero(args, car_flags, case_dir)
        nx, ny, nz = lat["cells"]
        print(
            f"  {label}: aero drag {lat['drag_force']:.4g} N on {nx} x {ny} x {nz} cells, "
            f"{lat['simulated_time']:.4g} s simulated, in {aero_seconds:.1f} s",
            flush=True,
        )
        row = {
            "case": label,
            "cells": f"{nx}x{ny}x{nz}",
            "reynolds": lat["reynolds_number"],
            "smagorinsky": lat["smagorinsky"],
            "simulated_time_s": lat["simulated_time"],
            "averaging_time_s": lat["averaging_time"],
            "aero_drag_N": lat["drag_force"],
            "aero_drag_stderr_N": lat["drag_force_stderr"],
            "aero_converged": lat["converged"],
            "aero_face_pressure_drag_N": lat["drag_breakdown"].get(
                "face_pressure_drag", float("nan")
            ),
            "aero_front_face_pressure_N": lat["drag_breakdown"].get(
                "front_face_pressure", float("nan")
            ),
            "aero_rear_face_pressure_N": lat["drag_breakdown"].get(
                "rear_face_pressure", float("nan")
            ),
            "aero_face_friction_N": lat["drag_breakdown"].get(
                "face_friction", float("nan")
            ),
            "aero_momentum_exchange_N": lat["drag_breakdown"].get(
                "momentum_exchange", float("nan")
            ),
            "aero_s": aero_seconds,
        }
        row.update(run_foam(args, env, lat, case_dir, label))
        row["ratio"] = row["foam_drag_N"] / row["aero_drag_N"]
        if rows:
            base = rows[0]
            row["aero_change_pct"] = 100 * (row["aero_drag_N"] / base["aero_drag_N"] - 1)
            row["foam_change_pct"] = 100 * (row["foam_drag_N"] / base["foam_drag_N"] - 1)
        print(
            f"  {label}: OpenFOAM drag {row['foam_drag_N']:.4g} N "
            f"(pressure {row['foam_drag_pressure_N']:.4g}, "
            f"viscous {row['foam_drag_viscous_N']:.4g}), "
            f"OpenFOAM / aero {row['ratio']:.3f}, {row['foam_steps']} steps in "
            f"{row['foam_solve_s']:.1f} s",
            flush=True,
        )
        rows.append(row)
    (args.out / "results.json").write_text(json.dumps(rows, indent=2) + "\n")
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(args.out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    table = markdown(rows)
    (args.out / "results.md").write_text(table)
    print(table, end="")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except Failure as e:
        print(f"foam_crosscheck: {e}", file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        sys.exit(130)
