//! `aero voxelize`: an OBJ/STL mesh → a height-map PNG (and optionally an OBJ of the voxels).

use std::path::PathBuf;
use std::str::FromStr;

use super::{print_json, CliError, CliResult};
use aero::model::mesh::{self, Axis, MeshOptions, Orientation, Reduce, Unit, VoxelizeControl};
use aero::model::{heightmap, obj, MAX_GRID_SIDE};

/// Arguments of `aero voxelize`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Mesh file (.obj or .stl, binary or ASCII).
    pub mesh: PathBuf,
    /// Columns along the car, including one empty column at each end.
    #[arg(long, default_value_t = 256)]
    pub nx: usize,
    /// Mesh axis the car's front points along: +x, -x, +y, -y, +z, -z (needs --up).
    #[arg(
        long,
        allow_hyphen_values = true,
        requires = "up",
        conflicts_with = "from",
        value_parser = parse::<Axis>
    )]
    pub forward: Option<Axis>,
    /// Mesh axis pointing up (needs --forward).
    #[arg(
        long,
        allow_hyphen_values = true,
        requires = "forward",
        conflicts_with = "from",
        value_parser = parse::<Axis>
    )]
    pub up: Option<Axis>,
    /// Axis convention of the tool the mesh comes from: blender (Z up, front -Y), unity (Y up,
    /// front +Z), aero (Z up, front -X) or aero-obj (files from --obj). Default: the axes the
    /// file records (aero's OBJ export does), else aero.
    #[arg(long, value_parser = Orientation::preset)]
    pub from: Option<Orientation>,
    /// Uniform scale applied after the unit conversion.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub scale: f32,
    /// Unit of the mesh coordinates: m, cm or mm.
    #[arg(long, default_value = "m", value_parser = parse::<Unit>)]
    pub unit: Unit,
    /// Rays per column side (k x k rays per column), 1..=8.
    #[arg(long, default_value_t = 1)]
    pub supersample: usize,
    /// How supersampled rays combine: max or mean.
    #[arg(long, default_value = "max", value_parser = parse::<Reduce>)]
    pub reduce: Reduce,
    /// Output height map (16-bit PNG with the aero:voxel_size and aero:height_scale chunks).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the voxel model as an OBJ mesh (Y up, opens upright in Blender).
    #[arg(long)]
    pub obj: Option<PathBuf>,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
}

/// A value parser for clap from a `FromStr` with the library's error (clap names the flag).
fn parse<T: FromStr<Err = aero::Error>>(text: &str) -> Result<T, String> {
    text.parse::<T>().map_err(|e| match e {
        aero::Error::InvalidArgument(m) => m.message,
        other => other.to_string(),
    })
}

/// Turns the arguments into voxeliser options, naming the flag of any bad value.
pub fn options(args: &Args) -> Result<MeshOptions, CliError> {
    if !(4..=MAX_GRID_SIDE).contains(&args.nx) {
        return Err(CliError::usage(format!(
            "--nx: {} is outside 4..={MAX_GRID_SIDE}",
            args.nx
        )));
    }
    let orientation = match (args.from, args.forward, args.up) {
        (Some(preset), _, _) => preset,
        (None, Some(forward), Some(up)) => Orientation::new(forward, up).map_err(|e| {
            CliError::usage(format!(
                "--up: {}",
                e.to_string().trim_start_matches("invalid argument: ")
            ))
        })?,
        _ => Orientation::AERO,
    };
    if !(args.scale.is_finite() && args.scale > 0.0) {
        return Err(CliError::usage(format!(
            "--scale: must be a positive number, got {}",
            args.scale
        )));
    }
    if !(1..=8).contains(&args.supersample) {
        return Err(CliError::usage(format!(
            "--supersample: {} is outside 1..=8",
            args.supersample
        )));
    }
    Ok(MeshOptions {
        nx: args.nx,
        orientation,
        scale: args.scale,
        unit: args.unit,
        supersample: args.supersample,
        reduce: args.reduce,
        ..MeshOptions::default()
    })
}

/// Runs `aero voxelize`.
pub fn run(args: Args) -> CliResult {
    let mut options = options(&args)?;
    aero::safe_file::check_distinct(&args.out, &[&args.mesh])?;
    if let Some(path) = &args.obj {
        aero::safe_file::check_distinct(path, &[&args.mesh, &args.out])?;
    }
    // Ctrl-C and SIGTERM stop a long voxelisation: nothing is written, exit code 130.
    let control = VoxelizeControl::with_cancel_flag(super::train::interrupt_flag());
    let loaded = mesh::load_mesh(&args.mesh)?;
    control.check("after the mesh was read")?;
    // Files that record their axes (aero's own OBJ export) need no orientation flags.
    if args.from.is_none() && args.forward.is_none() {
        if let Some(recorded) = loaded.orientation {
            options.orientation = recorded;
        }
    }
    let (model, report) = mesh::voxelize_controlled(&loaded, &options, &control)?;
    let model = model.with_name(aero::model::file_stem(&args.mesh));
    heightmap::save_png(&model, &args.out)?;
    if let Some(path) = &args.obj {
        obj::save_obj(&model, path)?;
    }
    if args.json {
        print_json(&report)
    } else {
        println!(
            "{}: {} x {} columns of {:.4} m; car {:.3} m long, {:.3} m wide, {:.3} m high",
            args.mesh.display(),
            report.nx,
            report.ny,
            report.voxel_size,
            report.length,
            report.width,
            report.height
        );
        println!(
            "{} triangles ({} degenerate and {} duplicates, skipped) in {:.3} s -> {}",
            report.triangles,
            report.degenerate_triangles,
            report.duplicate_triangles,
            report.seconds,
            args.out.display()
        );
        Ok(())
    }
}
