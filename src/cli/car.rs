//! Where a command's car comes from: a preset, a generated car, a height-map PNG or a mesh.

use std::path::PathBuf;

use super::CliError;
use aero::model::family::{self, Family, Kind};
use aero::model::mesh::VoxelizeControl;
use aero::model::{heightmap, VoxelModel, BODIES, PRESETS};

/// The car of a command: exactly one of `--car`, `--heightmap`, `--mesh`.
#[derive(clap::Args, Debug, Clone)]
pub struct CarArgs {
    /// Built-in car: f1, duesen-bayern or corvette-c8; or a simple body: blunt-body, tapered-body,
    /// streamlined-body; or a generated car, KIND:SEED (e.g. hatchback:17) or generated:SEED
    /// for any kind (see 'aero car --list-kinds').
    #[arg(long, required_unless_present_any = ["heightmap", "mesh"], conflicts_with_all = ["heightmap", "mesh"])]
    pub car: Option<String>,
    /// Height-map PNG (8- or 16-bit grayscale; pixel x height scale = column height).
    #[arg(long, conflicts_with = "mesh")]
    pub heightmap: Option<PathBuf>,
    /// Triangle mesh (.obj or .stl), voxelised with aero's axes (Z up, front towards -X).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Column width for --heightmap / --mesh, m (default: the PNG's aero:voxel_size chunk; for
    /// a mesh, what makes the car --nx columns long).
    #[arg(long)]
    pub voxel_size: Option<f32>,
    /// Metres per pixel value for --heightmap (default: the aero:height_scale chunk, else the
    /// voxel size).
    #[arg(long)]
    pub height_scale: Option<f32>,
    /// Columns along the car for --car and --mesh (default 256; 64 with --solver lattice,
    /// the design loop's resolution).
    #[arg(long)]
    pub nx: Option<usize>,
}

/// Columns along a preset or mesh car when --nx is not given.
pub const DEFAULT_NX: usize = 256;

impl CarArgs {
    /// Builds or loads the model with `default_nx` columns when --nx is not given, naming the
    /// flag of any bad value.
    pub fn load_with_default_nx(&self, default_nx: usize) -> Result<VoxelModel, CliError> {
        let nx = self.nx.unwrap_or(default_nx);
        if let Some(v) = self.voxel_size {
            aero::model::check_voxel_size(v)
                .map_err(|e| CliError::usage(format!("--voxel-size: {e}")))?;
        }
        for (flag, value) in [
            ("--voxel-size", self.voxel_size),
            ("--height-scale", self.height_scale),
        ] {
            if let Some(v) = value {
                if !(v.is_finite() && v > 0.0) {
                    return Err(CliError::usage(format!(
                        "{flag}: must be a positive number of metres, got {v}"
                    )));
                }
            }
        }
        if let Some(name) = &self.car {
            if let Some((kind, seed)) = name.rsplit_once(':') {
                return generated(kind, seed, nx);
            }
            if !PRESETS.contains(&name.as_str()) && !BODIES.contains(&name.as_str()) {
                return Err(CliError::usage(format!(
                    "--car: unknown car '{name}'; choose one of {}, a body: {}, or a generated car KIND:SEED (kinds: generated, {})",
                    PRESETS.join(", "),
                    BODIES.join(", "),
                    family::kind_names().join(", ")
                )));
            }
            return VoxelModel::preset(name, nx).map_err(|e| flag_error("--nx", e));
        }
        if let Some(path) = &self.heightmap {
            return Ok(heightmap::load_png(
                path,
                self.voxel_size,
                self.height_scale,
            )?);
        }
        if let Some(path) = &self.mesh {
            // Ctrl-C and SIGTERM stop a long voxelisation (exit code 130).
            let control = VoxelizeControl::with_cancel_flag(super::train::interrupt_flag());
            let mesh = aero::model::mesh::load_mesh(path)?;
            control.check("after the mesh was read")?;
            let options = aero::model::mesh::MeshOptions {
                nx,
                voxel_size: self.voxel_size,
                orientation: mesh.orientation.unwrap_or_default(),
                ..aero::model::mesh::MeshOptions::default()
            };
            let (model, _) = aero::model::mesh::voxelize_controlled(&mesh, &options, &control)?;
            let name = path.file_stem().map(|s| s.to_string_lossy().into_owned());
            return Ok(model.with_name(name.unwrap_or_else(|| "mesh".into())));
        }
        Err(CliError::usage("give one of --car, --heightmap or --mesh"))
    }

    /// A short name for reports: the preset name or the file name.
    pub fn label(&self) -> String {
        if let Some(name) = &self.car {
            return name.clone();
        }
        self.heightmap
            .as_ref()
            .or(self.mesh.as_ref())
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    }
}

/// The generated car `kind:seed` (`generated` for any kind) with `nx` columns.
fn generated(kind: &str, seed: &str, nx: usize) -> Result<VoxelModel, CliError> {
    let seed: u64 = seed.parse().map_err(|_| {
        CliError::usage(format!(
            "--car: the seed of {kind}:{seed} must be a whole number from 0 to {}",
            u64::MAX
        ))
    })?;
    let family = if kind == "generated" {
        Family::all()
    } else {
        let kind = Kind::from_name(kind).map_err(|_| {
            CliError::usage(format!(
                "--car: unknown kind of car {kind:?} in {kind}:{seed}; kinds: generated (any), {}",
                family::kind_names().join(", ")
            ))
        })?;
        Family::of(&[kind]).map_err(|e| flag_error("--car", e))?
    };
    let params = family.sample(seed).map_err(|e| flag_error("--car", e))?;
    params.build(nx).map_err(|e| flag_error("--nx", e))
}

/// An invalid-argument error re-worded to name `flag`; other errors pass through.
pub fn flag_error(flag: &str, err: aero::Error) -> CliError {
    match err {
        aero::Error::InvalidArgument(m) => CliError::usage(format!("{flag}: {m}")),
        other => other.into(),
    }
}
