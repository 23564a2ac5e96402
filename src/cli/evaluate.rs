//! `aero evaluate`: measure a car in the wind tunnel.

use std::path::PathBuf;
use std::time::Instant;

use super::car::CarArgs;
use super::tunnel_args::{tunnel_error, TunnelArgs};
use std::sync::atomic::{AtomicBool, Ordering};

use super::train::{interrupt_flag, progress_bar};
use super::{print_json, CliError, CliResult};
use aero::design::{plot_column_map, plot_flow_plane, ColumnField};
use aero::tunnel::{DragBreakdown, LatticeProgress, Metrics, Solver, Tunnel};

/// Arguments of `aero evaluate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub car: CarArgs,
    #[command(flatten)]
    pub tunnel: TunnelArgs,
    /// Write the heat map as a figure (PNG, seen from above, axes in metres, colour bar):
    /// collisions per column (particle solvers) or the time-averaged surface pressure
    /// coefficient per column (lattice solver).
    #[arg(long)]
    pub heatmap: Option<PathBuf>,
    /// Lattice solver: write the time-averaged speed on the centre plane as a figure (PNG,
    /// side view, axes in metres, car in grey, 0 to 1.5 times the air speed).
    #[arg(long)]
    pub flow_png: Option<PathBuf>,
    /// Lattice solver: after the run, write the lattice as JSON (cells, cell edge, solid
    /// cells, each face's rule, the air, the times and the forces; SI units) for running
    /// another solver on the same cells (scripts/foam_crosscheck.py).
    #[arg(long)]
    pub lattice_case: Option<PathBuf>,
    /// Print one JSON object (the Metrics fields plus particles_per_second and, for the
    /// lattice solver, cells_per_second and drag_breakdown: where the drag acts, N).
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct Output {
    #[serde(flatten)]
    metrics: Metrics,
    particles_per_second: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    cells_per_second: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    drag_breakdown: Option<DragBreakdown>,
}

/// Cells along the car from which the presets' lattice drag is within about 5 % of its
/// grid-extrapolated value (BENCHMARKS "Grid and domain": the F1 at 32 columns × 4 cells).
const CONVERGED_CELLS_ALONG: usize = 128;

/// Runs `aero evaluate`.
pub fn run(args: Args) -> CliResult {
    let def = args.tunnel.to_def()?;
    // The files are written after the run, which can take minutes: a missing folder is
    // better found now.
    for path in [&args.heatmap, &args.flow_png, &args.lattice_case]
        .into_iter()
        .flatten()
    {
        aero::safe_file::check_folder(path)?;
    }
    if let Some(path) = &args.heatmap {
        let inputs: Vec<_> = [&args.car.heightmap, &args.car.mesh]
            .into_iter()
            .flatten()
            .collect();
        let inputs: Vec<&std::path::Path> = inputs.iter().map(|p| p.as_path()).collect();
        aero::safe_file::check_distinct(path, &inputs)?;
    }
    if args.flow_png.is_some() && def.solver != Solver::Lattice {
        return Err(CliError::usage(
            "--flow-png: the flow picture needs --solver lattice",
        ));
    }
    if let Some(path) = &args.lattice_case {
        if def.solver != Solver::Lattice {
            return Err(CliError::usage(
                "--lattice-case: the lattice case needs --solver lattice",
            ));
        }
        let inputs: Vec<&std::path::Path> = [&args.car.heightmap, &args.car.mesh]
            .into_iter()
            .flatten()
            .map(|p| p.as_path())
            .collect();
        aero::safe_file::check_distinct(path, &inputs)?;
    }
    // A lattice of a 256-column car has tens of millions of cells; 64 columns evaluate in
    // seconds (the lattice design loop uses 32).
    let model = args
        .car
        .load_with_default_nx(if def.solver == Solver::Lattice {
            64
        } else {
            super::car::DEFAULT_NX
        })?;
    let mut tunnel = Tunnel::new(&model, &def).map_err(tunnel_error)?;
    let start = Instant::now();
    let lattice = def.solver == Solver::Lattice;
    let bar = progress_bar(def.lattice_max_steps as u64, "lattice");
    let stop = interrupt_flag();
    let mut progress = |p: &LatticeProgress| {
        bar.set_position(p.steps);
        bar.set_message(format!(
            "drag {:.4} (lattice units), change {:.2e}",
            p.drag, p.change
        ));
        !stop.load(Ordering::SeqCst)
    };
    // Ctrl-C reaches the run through the tunnel's cancel flag, which a lattice looks at
    // before every step (the progress callback comes only every 64 steps).
    let (cancel, done) = (tunnel.cancel_flag(), AtomicBool::new(false));
    let metrics = std::thread::scope(|s| {
        s.spawn(|| {
            while !done.load(Ordering::SeqCst) {
                if stop.load(Ordering::SeqCst) {
                    cancel.store(true, Ordering::SeqCst);
                    break;
                }
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
        });
        let metrics = tunnel
            .run_with_progress(&mut progress)
            .copied()
            .map_err(tunnel_error);
        done.store(true, Ordering::SeqCst);
        metrics
    })?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    if let Some(path) = &args.heatmap {
        let field = ColumnField::of_solver(def.solver);
        let what = match field {
            ColumnField::PressureCoefficient => "time-averaged surface Cₚ per column",
            ColumnField::Collisions => "collisions per column",
        };
        plot_column_map(
            path,
            &figure_title(&args.car.label(), what, &metrics, lattice),
            &model,
            model.heights(),
            field,
            tunnel.heatmap(),
            field.scale(&[tunnel.heatmap()]),
        )?;
    }
    if let (Some(path), Some(plane)) = (&args.flow_png, tunnel.flow_plane()) {
        let what = "time-averaged speed on the centre plane";
        plot_flow_plane(
            path,
            &figure_title(&args.car.label(), what, &metrics, lattice),
            plane,
        )?;
    }
    if let Some(path) = &args.lattice_case {
        let layout = tunnel.lattice_layout()?;
        let text = serde_json::to_vec_pretty(&layout).expect("a lattice layout serialises");
        aero::safe_file::write(path, &text)?;
    }
    let particles_per_second = metrics.particles_emitted as f64 / seconds.max(1e-9);
    let cells_per_second = lattice.then(|| tunnel.cell_updates() as f64 / seconds.max(1e-9));
    if args.json {
        return print_json(&Output {
            metrics,
            particles_per_second,
            cells_per_second,
            drag_breakdown: tunnel.drag_breakdown().copied(),
        });
    }
    println!(
        "{}: {} x {} columns of {:.4} m ({:.2} m x {:.2} m x {:.2} m), {:?} surface, {:?} solver",
        args.car.label(),
        model.nx(),
        model.ny(),
        model.voxel_size(),
        model.length(),
        model.width(),
        model.max_height(),
        def.surface,
        def.solver
    );
    if lattice {
        println!(
            "air {:.1} mph; lattice at Re {:.3e} (car length), {:.3} cells/step (Mach {:.2}), {} cell(s) per voxel, {:?}, {} wall",
            def.air_speed_mph,
            metrics.reynolds_number,
            def.lattice_speed,
            def.lattice_speed * 3f32.sqrt(),
            def.lattice_cells_per_voxel,
            def.lattice_velocity_set,
            def.lattice_wall_model.name()
        );
        println!(
            "  {} steps, {} ({:.3e} cell updates/s, {:.1} s)",
            metrics.lattice_steps,
            if metrics.converged {
                "converged"
            } else {
                "NOT converged (raise --lattice-max-steps)"
            },
            cells_per_second.unwrap_or(0.0),
            seconds
        );
        let cells_along = model.nx() * def.lattice_cells_per_voxel as usize;
        println!(
            "  car {cells_along} cells long, blockage {:.1} %{}",
            100.0 * metrics.blockage_ratio,
            if cells_along < CONVERGED_CELLS_ALONG {
                format!(
                    ": the drag is not grid-converged below about {CONVERGED_CELLS_ALONG} cells \
                     (raise --lattice-cells-per-voxel; BENCHMARKS \"Grid and domain\")"
                )
            } else {
                String::new()
            }
        );
    } else {
        println!(
            "air {:.1} mph, {} particles x {} bursts, seed {}",
            def.air_speed_mph, def.particles, def.bursts, def.seed
        );
    }
    let m = &metrics;
    let rows: [(&str, String); 16] = [
        (
            "drag_force",
            format!("{:.3} ± {:.3} N", m.drag_force, m.drag_force_stderr),
        ),
        ("lift_force", format!("{:.3} N", m.lift_force)),
        ("side_force", format!("{:.3} N", m.side_force)),
        ("drag_coefficient", format!("{:.4}", m.drag_coefficient)),
        ("frontal_area", format!("{:.4} m²", m.frontal_area)),
        ("kinetic_energy", format!("{:.3} J", m.kinetic_energy)),
        (
            "kinetic_energy_ratio",
            format!("{:.5}", m.kinetic_energy_ratio),
        ),
        ("collision_count", format!("{:.1}", m.collision_count)),
        ("collisions", m.collisions.to_string()),
        ("particles_emitted", m.particles_emitted.to_string()),
        ("particles_hit", m.particles_hit.to_string()),
        ("particles_exited", m.particles_exited.to_string()),
        ("particles_absorbed", m.particles_absorbed.to_string()),
        ("heightmap_sum", format!("{:.0} voxels", m.heightmap_sum)),
        ("simulated_time", format!("{:.4} s", m.simulated_time)),
        (
            "particles_per_second",
            format!("{:.3e} ({:.3} s)", particles_per_second, seconds),
        ),
    ];
    for (name, value) in rows {
        println!("  {name:<22} {value}");
    }
    if let Some(b) = tunnel.drag_breakdown() {
        print_drag_breakdown(b);
    }
    if let Some(path) = &args.heatmap {
        println!("heat map -> {}", path.display());
    }
    if let Some(path) = &args.flow_png {
        println!("flow picture -> {}", path.display());
    }
    if let Some(path) = &args.lattice_case {
        println!("lattice case -> {}", path.display());
    }
    Ok(())
}

/// Where the drag acts: the momentum exchange by the kind of cell that takes it, with shares
/// of the whole, and the drag on the faces beside it.
fn print_drag_breakdown(b: &DragBreakdown) {
    let total = b.momentum_exchange;
    let share = |value: f64| {
        if total != 0.0 {
            format!("{:5.1} %", 100.0 * value / total)
        } else {
            String::new()
        }
    };
    println!("where the drag acts (by where the air cell that gives it touches the car):");
    for (name, value) in b.rows() {
        println!("  {name:<22} {value:10.3} N {}", share(value));
    }
    println!(
        "drag on the faces (each face with the pressure and the wall stress of the cell before it, as a cell-centred solver takes them):"
    );
    println!("  {:<22} {:10.3} N", "pressure", b.face_pressure_drag);
    println!("  {:<22} {:10.3} N", "friction", b.face_friction);
    println!(
        "  {:<22} {:10.3} N {}",
        "face drag",
        b.face_drag,
        share(b.face_drag)
    );
}

/// A figure's title: the car, what is drawn, and the drag (with the lattice's Reynolds number).
fn figure_title(car: &str, what: &str, m: &Metrics, lattice: bool) -> String {
    let drag = format!("drag {:.1} ± {:.1} N", m.drag_force, m.drag_force_stderr);
    if lattice {
        format!(
            "{car}: {what}; Re {}, {drag}",
            scientific(m.reynolds_number)
        )
    } else {
        format!("{car}: {what}; {drag}")
    }
}

/// `x` as "1.23 × 10⁷".
fn scientific(x: f64) -> String {
    if !x.is_finite() || x == 0.0 {
        return format!("{x}");
    }
    let mut exponent = x.abs().log10().floor() as i32;
    let mut mantissa = x / 10f64.powi(exponent);
    // 9.996 would print as 10.00.
    if (mantissa.abs() * 100.0).round() >= 1000.0 {
        exponent += 1;
        mantissa /= 10.0;
    }
    const SUPERSCRIPT: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut power: String = exponent
        .unsigned_abs()
        .to_string()
        .chars()
        .map(|d| SUPERSCRIPT[d.to_digit(10).unwrap_or(0) as usize])
        .collect();
    if exponent < 0 {
        power.insert(0, '⁻');
    }
    format!("{mantissa:.2} × 10{power}")
}
