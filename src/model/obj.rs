//! Export of a voxel model as a Wavefront OBJ mesh.
//!
//! Every non-empty column becomes one closed box (six quads, outward normals, heights rounded
//! to whole voxels as the `voxel` surface sees them), so the whole mesh is closed: each edge is
//! shared by exactly two faces and the enclosed volume is the sum of the column volumes.
//! Coordinates are metres.
//!
//! Axes: the default [`ObjUp::Y`] writes the usual Y-up OBJ convention, `(X, Y, Z) =
//! (x, z, −y)` in aero coordinates (x along the flow, y across, z up). Blender's OBJ importer
//! with its default settings (forward −Z, up Y) turns that back into `(x, y, z)`, so the car
//! opens upright with aero's axes. [`ObjUp::Z`] writes aero coordinates unchanged.

use std::io::Write;
use std::path::Path;

use super::VoxelModel;
use crate::Result;

/// Which OBJ axis is up in the written file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ObjUp {
    /// Y up: `(X, Y, Z) = (x, z, −y)`; opens upright with Blender's default import.
    #[default]
    Y,
    /// Z up: aero coordinates as they are.
    Z,
}

/// Writes `model` as a closed OBJ mesh, Y-up (see the module documentation).
pub fn save_obj(model: &VoxelModel, path: &Path) -> Result<()> {
    save_obj_with(model, path, ObjUp::Y)
}

/// Writes `model` as a closed OBJ mesh with the chosen up axis.
pub fn save_obj_with(model: &VoxelModel, path: &Path, up: ObjUp) -> Result<()> {
    crate::safe_file::write_with(path, |out| write_obj(model, up, out))
}

fn write_obj(model: &VoxelModel, up: ObjUp, out: &mut dyn Write) -> std::io::Result<()> {
    let dx = model.voxel_size();
    writeln!(out, "# aero voxel model {:?}", model.name())?;
    writeln!(
        out,
        "# {} x {} columns of {dx} m; units: metres; one closed box per column",
        model.nx(),
        model.ny()
    )?;
    let preset = match up {
        ObjUp::Y => "aero-obj",
        ObjUp::Z => "aero",
    };
    writeln!(out, "{} {preset}", super::mesh::ORIENTATION_COMMENT)?;
    match up {
        ObjUp::Y => writeln!(
            out,
            "# axes: Y-up OBJ, (X, Y, Z) = (x, z, -y) with aero x = flow direction, z = up; \
             Blender's default OBJ import (forward -Z, up Y) opens it upright"
        )?,
        ObjUp::Z => writeln!(
            out,
            "# axes: aero coordinates, x = flow direction, y = across, z = up \
             (import into Blender with forward Y, up Z)"
        )?,
    }
    writeln!(out, "o {}", sanitize(model.name()))?;
    let heights = model.voxel_heights();
    let mut boxes = 0u64;
    for j in 0..model.ny() {
        for i in 0..model.nx() {
            let h = heights[j * model.nx() + i];
            if h <= 0.0 {
                continue;
            }
            let (x0, x1) = (i as f32 * dx, (i + 1) as f32 * dx);
            let (y0, y1) = (j as f32 * dx, (j + 1) as f32 * dx);
            for &(x, y, z) in &[
                (x0, y0, 0.0),
                (x1, y0, 0.0),
                (x1, y1, 0.0),
                (x0, y1, 0.0),
                (x0, y0, h),
                (x1, y0, h),
                (x1, y1, h),
                (x0, y1, h),
            ] {
                match up {
                    ObjUp::Y => writeln!(out, "v {x} {z} {}", -y)?,
                    ObjUp::Z => writeln!(out, "v {x} {y} {z}")?,
                }
            }
            let b = boxes * 8;
            // Counter-clockwise seen from outside (aero axes; the Y-up map is a rotation).
            for face in &[
                [1, 4, 3, 2], // bottom (−z)
                [5, 6, 7, 8], // top (+z)
                [1, 2, 6, 5], // −y side
                [3, 4, 8, 7], // +y side
                [4, 1, 5, 8], // −x side (front)
                [2, 3, 7, 6], // +x side (rear)
            ] {
                writeln!(
                    out,
                    "f {} {} {} {}",
                    b + face[0],
                    b + face[1],
                    b + face[2],
                    b + face[3]
                )?;
            }
            boxes += 1;
        }
    }
    Ok(())
}

/// An object name without whitespace (OBJ names end at the first space).
fn sanitize(name: &str) -> String {
    let cleaned: String = name
        .chars()
        .map(|c| if c.is_whitespace() { '_' } else { c })
        .collect();
    if cleaned.is_empty() {
        "aero_model".to_string()
    } else {
        cleaned
    }
}
