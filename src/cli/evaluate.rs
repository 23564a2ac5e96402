//! `aero evaluate`: measure a car in the wind tunnel.

use std::path::PathBuf;
use std::time::Instant;

use super::car::CarArgs;
use super::tunnel_args::TunnelArgs;
use super::{print_json, CliResult};
use crate::tunnel::{Metrics, Tunnel};

/// Arguments of `aero evaluate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub car: CarArgs,
    #[command(flatten)]
    pub tunnel: TunnelArgs,
    /// Write the collision heat map (collisions per column) as a colour PNG.
    #[arg(long)]
    pub heatmap: Option<PathBuf>,
    /// Print one JSON object (the Metrics fields plus particles_per_second).
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct Output {
    #[serde(flatten)]
    metrics: Metrics,
    particles_per_second: f64,
}

/// Runs `aero evaluate`.
pub fn run(args: Args) -> CliResult {
    let def = args.tunnel.to_def()?;
    if let Some(path) = &args.heatmap {
        let inputs: Vec<_> = [&args.car.heightmap, &args.car.mesh]
            .into_iter()
            .flatten()
            .collect();
        let inputs: Vec<&std::path::Path> = inputs.iter().map(|p| p.as_path()).collect();
        crate::safe_file::check_distinct(path, &inputs)?;
    }
    let model = args.car.load()?;
    let mut tunnel = Tunnel::new(&model, &def)?;
    let start = Instant::now();
    let metrics = *tunnel.run()?;
    let seconds = start.elapsed().as_secs_f64();
    if let Some(path) = &args.heatmap {
        crate::model::image::save_heatmap_png(path, model.nx(), model.ny(), tunnel.heatmap())?;
    }
    let particles_per_second = metrics.particles_emitted as f64 / seconds.max(1e-9);
    if args.json {
        return print_json(&Output {
            metrics,
            particles_per_second,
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
    println!(
        "air {:.1} mph, {} particles x {} bursts, seed {}",
        def.air_speed_mph, def.particles, def.bursts, def.seed
    );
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
    if let Some(path) = &args.heatmap {
        println!("heat map -> {}", path.display());
    }
    Ok(())
}
