//! Ray-cast voxelisation: one vertical ray per column (or per sub-column) from above.

use std::collections::HashSet;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Instant;

use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;
use rayon::prelude::*;

use super::load::check_mesh;
use super::{Mesh, MeshOptions, MAX_COORDINATE, MAX_EXTENT};
use crate::model::{VoxelModel, MAX_COLUMNS, MAX_GRID_SIDE};
use crate::{Error, Result};

/// Summary of a voxelisation (the fields of `aero voxelize --json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VoxelizeReport {
    /// Columns along the car (x), including margins.
    pub nx: usize,
    /// Columns across the car (y), including margins.
    pub ny: usize,
    /// Column width, m.
    pub voxel_size: f32,
    /// Extent of the mesh along x (the flow), m.
    pub length: f32,
    /// Extent of the mesh along y, m.
    pub width: f32,
    /// Extent of the mesh along z (up), m.
    pub height: f32,
    /// Triangles in the input.
    pub triangles: usize,
    /// Triangles dropped as degenerate (repeated vertex or zero area).
    pub degenerate_triangles: usize,
    /// Triangles dropped as exact copies of an earlier one (the same three vertex positions,
    /// in any order or winding).
    pub duplicate_triangles: usize,
    /// Wall-clock time of the voxelisation, s.
    pub seconds: f64,
}

/// What a running voxelisation shares with other threads: a cancel flag any thread may set
/// (a signal handler, a host's progress poll), and how many columns have been cast so far.
///
/// The flag is checked before each stage and before every column's rays, so a cancelled
/// voxelisation returns [`Error::Cancelled`] within one column's rays on each worker thread
/// (or once the stage in progress, the mesh's parsing or its BVH build, is over).
#[derive(Debug, Default)]
pub struct VoxelizeControl {
    cancel: Arc<AtomicBool>,
    columns_done: AtomicUsize,
    columns_total: AtomicUsize,
}

impl VoxelizeControl {
    /// A control with its own cancel flag, not set.
    pub fn new() -> Self {
        Self::default()
    }

    /// A control that stops when `flag` is set (for example the command line's Ctrl-C flag).
    pub fn with_cancel_flag(flag: Arc<AtomicBool>) -> Self {
        VoxelizeControl {
            cancel: flag,
            ..Self::default()
        }
    }

    /// Asks the voxelisation to stop; safe from any thread.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::SeqCst);
    }

    /// Whether a stop was asked for.
    pub fn is_cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// Columns cast so far and columns in the grid (0 until the grid is known).
    pub fn progress(&self) -> (usize, usize) {
        (
            self.columns_done.load(Ordering::Relaxed),
            self.columns_total.load(Ordering::Relaxed),
        )
    }

    /// `Error::Cancelled` naming `stage` when a stop was asked for.
    pub fn check(&self, stage: &str) -> Result<()> {
        if self.is_cancelled() {
            let (done, total) = self.progress();
            return Err(Error::Cancelled(format!(
                "voxelising stopped {stage} ({done} of {total} columns cast)"
            )));
        }
        Ok(())
    }
}

/// Voxelises a loaded mesh (see the module documentation of [`crate::model::mesh`]) with
/// `options.orientation` (the mesh's own recorded orientation is not consulted here; callers
/// choose, as [`crate::model::VoxelModel::load`] and `aero voxelize` do).
pub fn voxelize(mesh: &Mesh, options: &MeshOptions) -> Result<(VoxelModel, VoxelizeReport)> {
    voxelize_controlled(mesh, options, &VoxelizeControl::new())
}

/// [`voxelize`] that stops with [`Error::Cancelled`] when `control` is cancelled.
pub fn voxelize_controlled(
    mesh: &Mesh,
    options: &MeshOptions,
    control: &VoxelizeControl,
) -> Result<(VoxelModel, VoxelizeReport)> {
    voxelize_triangles_controlled(&mesh.vertices, &mesh.indices, options, control)
}

/// Voxelises raw triangles: `vertices` in the mesh's axes and units, `indices` into them.
///
/// Errors (all [`Error::InvalidArgument`]) on no triangles, out-of-range indices, non-finite
/// or huge coordinates, a mesh flat in plan view or in height, only degenerate triangles, a
/// grid over [`MAX_GRID_SIDE`] columns per side or [`MAX_COLUMNS`] in all, or options out of
/// range. Deterministic for any thread count.
pub fn voxelize_triangles(
    vertices: &[[f32; 3]],
    indices: &[[u32; 3]],
    options: &MeshOptions,
) -> Result<(VoxelModel, VoxelizeReport)> {
    voxelize_triangles_controlled(vertices, indices, options, &VoxelizeControl::new())
}

/// [`voxelize_triangles`] that stops with [`Error::Cancelled`] when `control` is cancelled.
pub fn voxelize_triangles_controlled(
    vertices: &[[f32; 3]],
    indices: &[[u32; 3]],
    options: &MeshOptions,
    control: &VoxelizeControl,
) -> Result<(VoxelModel, VoxelizeReport)> {
    let start = Instant::now();
    control.check("before it started")?;
    check_options(options)?;
    check_mesh(vertices, indices).map_err(Error::invalid)?;

    // Into aero axes and metres.
    let factor = options.scale * options.unit.metres();
    let points: Vec<[f32; 3]> = vertices
        .iter()
        .map(|&p| {
            let q = options.orientation.to_aero(p);
            [q[0] * factor, q[1] * factor, q[2] * factor]
        })
        .collect();
    let used = used_vertices(&points, indices);
    let (lo, hi) = bounds(&points, &used);
    if let Some(c) = lo
        .iter()
        .chain(hi.iter())
        .find(|c| c.abs() > MAX_COORDINATE)
    {
        return Err(Error::invalid(format!(
            "mesh coordinate {c} m is beyond ±{MAX_COORDINATE} m after scaling; check --unit / --scale"
        )));
    }
    let extent = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    if extent.iter().any(|&e| !e.is_finite() || e > MAX_EXTENT) {
        return Err(Error::invalid(format!(
            "mesh is {:.1} x {:.1} x {:.1} m after scaling, over the {MAX_EXTENT} m limit; check --unit / --scale",
            extent[0], extent[1], extent[2]
        )));
    }
    if extent[0] <= 0.0 || extent[1] <= 0.0 {
        return Err(Error::invalid(format!(
            "mesh has no extent in plan view ({} m long, {} m wide)",
            extent[0], extent[1]
        )));
    }
    if extent[2] <= 0.0 {
        return Err(Error::invalid("mesh is flat: it has no height"));
    }

    // Drop degenerate triangles (repeated vertex, or zero area relative to the model size).
    let scale = extent[0].max(extent[1]).max(extent[2]) as f64;
    let area_floor = 1e-12 * scale * scale;
    let good: Vec<[u32; 3]> = indices
        .iter()
        .copied()
        .filter(|t| !is_degenerate(&points, t, area_floor))
        .collect();
    let degenerate = indices.len() - good.len();
    if good.is_empty() {
        return Err(Error::invalid(format!(
            "all {} triangles are degenerate",
            indices.len()
        )));
    }
    let kept = good.len();
    let good = distinct_triangles(&points, good);
    let duplicate = kept - good.len();

    // The grid: length over nx − 2·margin columns (or a given column width), centred in x and y.
    let margin = options.margin;
    let dx = match options.voxel_size {
        Some(v) => v,
        None => extent[0] / (options.nx - 2 * margin) as f32,
    };
    // Column counts in f64 first, so absurd ratios are reported rather than overflowing.
    let columns_x = match options.voxel_size {
        Some(_) => (extent[0] as f64 / dx as f64 - 1e-4).ceil().max(1.0),
        None => (options.nx - 2 * margin) as f64,
    };
    let columns_y = (extent[1] as f64 / dx as f64).round().max(1.0);
    let limit = (MAX_GRID_SIDE - 2 * margin) as f64;
    if columns_x > limit || columns_y > limit {
        return Err(Error::invalid(format!(
            "a {:.3} x {:.3} m mesh at {dx} m columns needs {} x {} columns plus margins, over the {MAX_GRID_SIDE} limit",
            extent[0], extent[1], columns_x, columns_y
        )));
    }
    let (inner_x, inner_y) = (columns_x as usize, columns_y as usize);
    let (nx, ny) = (inner_x + 2 * margin, inner_y + 2 * margin);
    // Checked before any ray is cast: the model would be refused afterwards anyway.
    if nx * ny > MAX_COLUMNS {
        return Err(Error::invalid(format!(
            "a {:.3} x {:.3} m mesh at {dx} m columns needs {nx} x {ny} = {} columns, over the {MAX_COLUMNS} limit",
            extent[0],
            extent[1],
            nx * ny
        )));
    }
    control.columns_total.store(nx * ny, Ordering::Relaxed);

    let x_mid = 0.5 * (lo[0] as f64 + hi[0] as f64);
    let y_mid = 0.5 * (lo[1] as f64 + hi[1] as f64);
    let z_floor = lo[2] as f64;
    let vertices: Vec<Vector> = points
        .iter()
        .map(|p| Vector::new(p[0], p[1], p[2]))
        .collect();
    control.check("before the BVH was built")?;
    let slabs = Slabs::build(vertices, &good, lo[1], extent[1])?;
    control.check("after the BVH was built")?;

    let k = options.supersample;
    let ray_z = hi[2] + extent[2].max(1.0);
    let max_toi = ray_z - lo[2] + extent[2].max(1.0);
    let dxd = dx as f64;
    let mut heights = vec![0.0f32; nx * ny];
    let cast_row = |(j, row): (usize, &mut [f32])| {
        for (i, cell) in row.iter_mut().enumerate() {
            // One relaxed load per column: a huge grid or mesh stops within a column's rays.
            if control.is_cancelled() {
                return;
            }
            let mut best = 0.0f64;
            let mut sum = 0.0f64;
            for a in 0..k {
                for b in 0..k {
                    let x =
                        x_mid + (i as f64 - nx as f64 / 2.0 + (a as f64 + 0.5) / k as f64) * dxd;
                    let y =
                        y_mid + (j as f64 - ny as f64 / 2.0 + (b as f64 + 0.5) / k as f64) * dxd;
                    let h = slabs
                        .mesh_at(y as f32)
                        .and_then(|mesh| cast_down(mesh, x, y, ray_z, max_toi))
                        .map(|z| (z - z_floor).max(0.0))
                        .unwrap_or(0.0);
                    best = best.max(h);
                    sum += h;
                }
            }
            *cell = match options.reduce {
                super::Reduce::Max => best as f32,
                super::Reduce::Mean => (sum / (k * k) as f64) as f32,
            };
        }
        control.columns_done.fetch_add(nx, Ordering::Relaxed);
    };
    // Every column is computed alone, so both paths give the same heights.
    if nx * ny * k * k < PARALLEL_RAYS {
        heights.chunks_mut(nx).enumerate().for_each(cast_row);
    } else {
        heights.par_chunks_mut(nx).enumerate().for_each(cast_row);
    }
    control.check("while casting rays")?;

    let model = VoxelModel::from_heights(nx, ny, dx, heights)?.with_name("mesh");
    let report = VoxelizeReport {
        nx,
        ny,
        voxel_size: dx,
        length: extent[0],
        width: extent[1],
        height: extent[2],
        triangles: indices.len(),
        degenerate_triangles: degenerate,
        duplicate_triangles: duplicate,
        seconds: start.elapsed().as_secs_f64(),
    };
    Ok((model, report))
}

/// Fewest rays handed to the worker threads: a smaller grid is cast on the calling thread,
/// where it finishes sooner than the workers could be woken and scheduled (on a loaded
/// machine that wait dominated small voxelisations).
const PARALLEL_RAYS: usize = 1 << 14;

/// Triangles per BVH slab; fixed so the split (and so every result) is the same for any
/// thread count.
const TRIANGLES_PER_SLAB: usize = 25_000;
/// Most slabs a mesh is split into.
const MAX_SLABS: usize = 16;

/// The mesh split into slabs across y, one parry3d `TriMesh` (with its BVH) each, built in
/// parallel. A triangle belongs to every slab its y-range touches, so the slab holding a
/// ray's y holds every triangle the vertical ray can meet.
struct Slabs {
    meshes: Vec<Option<TriMesh>>,
    count: usize,
    y_lo: f32,
    slab_width: f32,
}

impl Slabs {
    fn build(
        vertices: Vec<Vector>,
        triangles: &[[u32; 3]],
        y_lo: f32,
        width: f32,
    ) -> Result<Slabs> {
        let count = triangles
            .len()
            .div_ceil(TRIANGLES_PER_SLAB)
            .clamp(1, MAX_SLABS);
        let mut slabs = Slabs {
            meshes: Vec::new(),
            count,
            y_lo,
            slab_width: width / count as f32,
        };
        let mut members: Vec<Vec<[u32; 3]>> = vec![Vec::new(); count];
        for t in triangles {
            let ys = t.map(|k| vertices[k as usize].y);
            let first = slabs.index(ys[0].min(ys[1]).min(ys[2]));
            let last = slabs.index(ys[0].max(ys[1]).max(ys[2]));
            for slab in &mut members[first..=last] {
                slab.push(*t);
            }
        }
        let build = |m: Vec<[u32; 3]>| {
            if m.is_empty() {
                return Ok(None);
            }
            TriMesh::new(vertices.clone(), m)
                .map(Some)
                .map_err(|e| Error::invalid(format!("cannot build the triangle mesh: {e}")))
        };
        // One slab (up to TRIANGLES_PER_SLAB triangles) is built on the calling thread.
        slabs.meshes = if count == 1 {
            members.into_iter().map(build).collect::<Result<Vec<_>>>()?
        } else {
            members
                .into_par_iter()
                .map(build)
                .collect::<Result<Vec<_>>>()?
        };
        Ok(slabs)
    }

    fn index(&self, y: f32) -> usize {
        let s = ((y - self.y_lo) / self.slab_width).floor();
        if s.is_nan() || s < 0.0 {
            0
        } else {
            (s as usize).min(self.count - 1)
        }
    }

    fn mesh_at(&self, y: f32) -> Option<&TriMesh> {
        self.meshes.get(self.index(y)).and_then(|m| m.as_ref())
    }
}

fn check_options(options: &MeshOptions) -> Result<()> {
    options.orientation.check()?;
    if !(options.scale.is_finite() && options.scale > 0.0) {
        return Err(Error::invalid(format!(
            "scale must be a positive number, got {}",
            options.scale
        )));
    }
    if !(1..=8).contains(&options.supersample) {
        return Err(Error::invalid(format!(
            "supersample must be 1..=8 rays per column side, got {}",
            options.supersample
        )));
    }
    if options.margin > 64 {
        return Err(Error::invalid(format!(
            "margin must be 0..=64 columns, got {}",
            options.margin
        )));
    }
    match options.voxel_size {
        Some(v) if !(v.is_finite() && v > 0.0) => Err(Error::invalid(format!(
            "voxel size must be a positive number of metres, got {v}"
        ))),
        Some(_) => Ok(()),
        None => {
            let min = 2 * options.margin + 1;
            if options.nx < min.max(4) || options.nx > MAX_GRID_SIDE {
                Err(Error::invalid(format!(
                    "nx = {} must be {}..={MAX_GRID_SIDE}",
                    options.nx,
                    min.max(4)
                )))
            } else {
                Ok(())
            }
        }
    }
}

/// Which vertices some triangle uses (stray vertices must not stretch the bounds).
fn used_vertices(points: &[[f32; 3]], indices: &[[u32; 3]]) -> Vec<bool> {
    let mut used = vec![false; points.len()];
    for t in indices {
        for &k in t {
            used[k as usize] = true;
        }
    }
    used
}

fn bounds(points: &[[f32; 3]], used: &[bool]) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for (p, _) in points.iter().zip(used).filter(|(_, &u)| u) {
        for c in 0..3 {
            lo[c] = lo[c].min(p[c]);
            hi[c] = hi[c].max(p[c]);
        }
    }
    (lo, hi)
}

fn is_degenerate(points: &[[f32; 3]], t: &[u32; 3], area_floor: f64) -> bool {
    if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
        return true;
    }
    let p = |k: u32| points[k as usize].map(|c| c as f64);
    let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let n = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() <= area_floor
}

/// `triangles` without exact copies (the same three vertex positions in any order), the
/// first of each kept. A copy changes no ray's first hit, but a million copies share one BVH
/// box that every ray through it visits one by one, and fill every slab they touch.
fn distinct_triangles(points: &[[f32; 3]], triangles: Vec<[u32; 3]>) -> Vec<[u32; 3]> {
    let mut seen = HashSet::new();
    triangles
        .into_iter()
        .filter(|t| {
            // `+ 0.0` makes −0 and +0 one position.
            let mut key = t.map(|k| points[k as usize].map(|c| (c + 0.0).to_bits()));
            key.sort_unstable();
            seen.insert(key)
        })
        .collect()
}

/// Height of the first surface below `(x, y)` seen from `z = ray_z`, m, or `None` on a miss.
///
/// The hit height is recomputed in f64 on the plane of the triangle that was hit, so flat
/// tops come out exactly at their vertices' height.
fn cast_down(mesh: &TriMesh, x: f64, y: f64, ray_z: f32, max_toi: f32) -> Option<f64> {
    let ray = Ray::new(
        Vector::new(x as f32, y as f32, ray_z),
        Vector::new(0.0, 0.0, -1.0),
    );
    let hit = mesh.cast_local_ray_and_get_normal(&ray, max_toi, false)?;
    let by_toi = ray_z as f64 - hit.time_of_impact as f64;
    let tri = mesh.indices().get(hit.subshape as usize)?;
    let v = mesh.vertices();
    let p = |k: u32| {
        let q = v[k as usize];
        [q.x as f64, q.y as f64, q.z as f64]
    };
    let (a, b, c) = (p(tri[0]), p(tri[1]), p(tri[2]));
    // Barycentric coordinates of (x, y) in the triangle's plan-view projection.
    let det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
    let z_lo = a[2].min(b[2]).min(c[2]);
    let z_hi = a[2].max(b[2]).max(c[2]);
    let span =
        ((b[0] - a[0]).abs() + (c[0] - a[0]).abs() + (b[1] - a[1]).abs() + (c[1] - a[1]).abs())
            .max(1e-30);
    if det.abs() <= 1e-9 * span * span {
        return Some(by_toi.clamp(z_lo, z_hi));
    }
    let wb = ((x - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (y - a[1])) / det;
    let wc = ((b[0] - a[0]) * (y - a[1]) - (x - a[0]) * (b[1] - a[1])) / det;
    let z = a[2] + wb * (b[2] - a[2]) + wc * (c[2] - a[2]);
    Some(z.clamp(z_lo, z_hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_triangle_under_a_ray_is_in_its_slab() {
        // A strip of thin triangles across y, some spanning several slabs.
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        for k in 0..60_000u32 {
            let y0 = (k % 997) as f32 * 0.01;
            let span = if k % 7 == 0 { 3.0 } else { 0.02 };
            let base = vertices.len() as u32;
            vertices.push(Vector::new(k as f32, y0, 0.0));
            vertices.push(Vector::new(k as f32 + 0.5, y0 + span, 0.0));
            vertices.push(Vector::new(k as f32, y0 + span, 1.0));
            triangles.push([base, base + 1, base + 2]);
        }
        let width = 9.96 + 3.0;
        let slabs = Slabs::build(vertices.clone(), &triangles, 0.0, width).unwrap();
        assert!(slabs.count > 1);
        for probe in 0..100 {
            let y = probe as f32 * width / 100.0;
            let mesh = slabs.mesh_at(y).unwrap();
            let held: std::collections::HashSet<[u32; 3]> =
                mesh.indices().iter().copied().collect();
            for t in &triangles {
                let ys = t.map(|k| vertices[k as usize].y);
                if ys.iter().copied().fold(f32::MAX, f32::min) <= y
                    && ys.iter().copied().fold(f32::MIN, f32::max) >= y
                {
                    assert!(held.contains(t), "triangle {t:?} missing at y = {y}");
                }
            }
        }
    }
}
