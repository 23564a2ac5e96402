"""What `foam_crosscheck.py` reads back from an OpenFOAM case: the `forces` function
object's pressure and viscous drag, averaged over aero's window, and the time-mean pressure on
the car's faces across the stream, face by face (each face with the pressure of the cell
before it, zero-gradient at the wall), as aero's `drag_breakdown` takes them on the same
cells; and the markdown table of both solvers' results.
"""

import re


class ResultError(ValueError):
    """A field file that does not hold what the case wrote."""


def patch_values(path, patch):
    """The face values of `patch` in an ascii field file: floats or (x, y, z) tuples."""
    text = path.read_text(errors="replace")
    block = re.search(r"\b" + re.escape(patch) + r"\s*\{(.*?)\n    \}", text, re.S)
    if block is None:
        raise ResultError(f"{path}: no patch {patch}")
    m = re.search(r"value\s+nonuniform\s+List<(scalar|vector)>\s*(\d+)\s*\(", block.group(1))
    if m is None:
        raise ResultError(f"{path}: patch {patch} has no list of values")
    body = block.group(1)[m.end():]
    count = int(m.group(2))
    if m.group(1) == "scalar":
        values = [float(v) for v in body.split(")")[0].split()]
    else:
        values = [tuple(map(float, t.split())) for t in re.findall(r"\(([^()]*)\)", body)]
    if len(values) < count:
        raise ResultError(f"{path}: patch {patch} lists {len(values)} of {count} values")
    return values[:count]


def face_pressures(case, lat):
    """Σ p A over the car's faces towards −x and towards +x (N), p the time-mean pressure
    on each face (zero-gradient: the pressure of the cell before it), as aero's
    `drag_breakdown` takes them."""
    latest = max(
        (d for d in case.iterdir() if d.is_dir() and re.fullmatch(r"[0-9.eE+-]+", d.name)),
        key=lambda d: float(d.name),
    )
    pressure = patch_values(latest / "pMean", "car")
    centres = patch_values(latest / "C", "car")
    if len(pressure) != len(centres):
        raise ResultError(f"{latest}: {len(pressure)} pressures against {len(centres)} faces")
    dx, rows = lat["dx"], lat["solid_height"]
    nx = lat["cells"][0]
    area = dx * dx * lat["air_density"]  # kinematic pressure → N
    front = rear = 0.0
    for p, (x, y, z) in zip(pressure, centres):
        i = x / dx
        if abs(i - round(i)) > 1e-3:
            continue  # a face across y or z
        i, j, k = round(i), int(y / dx), int(z / dx)
        solid = lambda col: 0 <= col < nx and k < rows[j][col]
        if solid(i):
            front += p * area  # air at i − 1, car at i: the face looks upstream
        elif solid(i - 1):
            rear += p * area
    return front, rear


def read_forces(case):
    """(time, pressure force, viscous force) rows of the forces function object, N."""
    files = sorted((case / "postProcessing" / "forces").glob("*/force*.dat"))
    if not files:
        raise ResultError(f"no forces output under {case}/postProcessing/forces")
    rows = []
    for path in files:
        for line in path.read_text().splitlines():
            if line.startswith("#") or not line.strip():
                continue
            v = [float(x) for x in line.replace("(", " ").replace(")", " ").split()]
            # Time, total (3), pressure (3), viscous (3).
            rows.append((v[0], v[4:7], v[7:10]))
    return sorted(rows, key=lambda r: r[0])


def window_mean(rows, start):
    """Time-weighted means of the pressure and viscous drag (x) over t > start."""
    p = v = w = 0.0
    prev = None
    for t, fp, fv in rows:
        if prev is not None and t > start:
            dt = t - max(prev, start)
            p += fp[0] * dt
            v += fv[0] * dt
            w += dt
        prev = t
    if w <= 0:
        raise ResultError("OpenFOAM wrote no forces within the averaging window")
    return p / w, v / w


def markdown(rows):
    head = (
        "| case | cells (fluid) | Re | C_s | aero drag (N) "
        "| aero face drag (N): pressure + friction | OpenFOAM drag (N): pressure + viscous "
        "| OpenFOAM / aero | Δ drag aero / OpenFOAM | wall aero / OpenFOAM (s) |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        change = (
            f"{r['aero_change_pct']:+.1f} % / {r['foam_change_pct']:+.1f} %"
            if "aero_change_pct" in r
            else "—"
        )
        lines.append(
            f"| {r['case']} | {r['cells']} ({r['foam_cells']}) | {r['reynolds']:.4g} "
            f"| {r['smagorinsky']:.3g} | {r['aero_drag_N']:.4g} ± {r['aero_drag_stderr_N']:.2g} "
            f"| {r['aero_face_pressure_drag_N'] + r['aero_face_friction_N']:.4g} = "
            f"{r['aero_face_pressure_drag_N']:.4g} + {r['aero_face_friction_N']:.3g} "
            f"| {r['foam_drag_N']:.4g} = {r['foam_drag_pressure_N']:.4g} + "
            f"{r['foam_drag_viscous_N']:.4g} | {r['ratio']:.3f} | {change} "
            f"| {r['aero_s']:.1f} / {r['foam_mesh_s'] + r['foam_solve_s']:.1f} |"
        )
    faces = (
        "\nPressure on the faces across the stream (each face with the time-mean pressure of "
        "the cell before it), N:\n\n"
        "| case | aero front | OpenFOAM front | aero rear | OpenFOAM rear |\n"
        "|---|---|---|---|---|\n"
    )
    faces += "".join(
        f"| {r['case']} | {r['aero_front_face_pressure_N']:.4g} "
        f"| {r['foam_front_face_pressure_N']:.4g} | {r['aero_rear_face_pressure_N']:.4g} "
        f"| {r['foam_rear_face_pressure_N']:.4g} |\n"
        for r in rows
    )
    return head + "\n".join(lines) + "\n" + faces
