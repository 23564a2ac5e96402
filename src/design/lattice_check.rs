//! Designs re-measured in the lattice tunnel from rest: on the training grid, on a finer grid
//! (the lattice's held-out test, since the solver is deterministic) and, for designs found in
//! the particle tunnel, as a cross-check.

use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

use super::measure::{Comparison, Improvement};
use crate::model::{round_to_voxels, VoxelModel};
use crate::tunnel::{Metrics, Solver, Tunnel, TunnelDef};
use crate::{Error, Result};

/// Columns of the finer grid over columns of the training grid.
pub const FINER_GRID: f64 = 1.5;

/// A design and the original measured in the lattice tunnel on one grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridCheck {
    /// Columns along and across the car on this grid.
    pub nx: usize,
    pub ny: usize,
    /// The original design.
    pub original: Metrics,
    /// The optimised design.
    pub optimised: Metrics,
    /// `100·(optimised/original − 1)` (negative = lower).
    pub improvement_pct: Improvement,
    /// Standard error of the drag change from the two runs' batch-mean errors (the other
    /// metrics have none: NaN).
    pub improvement_stderr_pct: Improvement,
}

impl GridCheck {
    fn of(model: &VoxelModel, comparison: &Comparison) -> GridCheck {
        GridCheck {
            nx: model.nx(),
            ny: model.ny(),
            original: comparison.original.mean,
            optimised: comparison.optimised.mean,
            improvement_pct: comparison.improvement_pct,
            improvement_stderr_pct: comparison.improvement_stderr_pct,
        }
    }
}

/// `def` with the lattice solver (its lattice settings kept).
pub fn lattice_def(def: &TunnelDef) -> TunnelDef {
    TunnelDef {
        solver: Solver::Lattice,
        ..def.clone()
    }
}

/// One lattice evaluation from rest of `heights` (m) of `model` in a domain sized for
/// `domain_height` m; `Err(Cancelled)` soon after `cancel` is set.
pub fn measure_cold(
    model: &VoxelModel,
    def: &TunnelDef,
    domain_height: f64,
    heights: &[f32],
    cancel: &AtomicBool,
) -> Result<(Metrics, Vec<f32>)> {
    let mut tunnel = Tunnel::with_domain_height(model, &lattice_def(def), domain_height)?;
    tunnel.set_heights(heights)?;
    let metrics = *tunnel.run_with_progress(&mut |_| !cancel.load(Ordering::SeqCst))?;
    Ok((metrics, tunnel.heatmap().to_vec()))
}

/// The original and `heights` of `model`, each run from rest in the lattice tunnel (both at
/// once). Returns the comparison and the two surface-pressure maps.
pub fn compare_lattice(
    model: &VoxelModel,
    def: &TunnelDef,
    domain_height: f64,
    heights: &[f32],
    cancel: &AtomicBool,
) -> Result<(Comparison, [Vec<f32>; 2])> {
    let (original, optimised) = rayon::join(
        || measure_cold(model, def, domain_height, model.heights(), cancel),
        || measure_cold(model, def, domain_height, heights, cancel),
    );
    let (original, before) = original?;
    let (optimised, after) = optimised?;
    Ok((Comparison::single(original, optimised), [before, after]))
}

/// [`compare_lattice`] on a grid [`FINER_GRID`] times finer: both designs resampled with
/// [`VoxelModel::resampled`] into the same domain height (m).
pub fn compare_finer_grid(
    model: &VoxelModel,
    def: &TunnelDef,
    domain_height: f64,
    heights: &[f32],
    cancel: &AtomicBool,
) -> Result<GridCheck> {
    let nx = (model.nx() as f64 * FINER_GRID).round() as usize;
    // Whole voxels of the training grid first, as the training lattice saw them: sub-voxel
    // offsets that it rounded away must not reappear on the finer grid.
    let whole = |h: &[f32]| -> Vec<f32> {
        h.iter()
            .map(|&v| round_to_voxels(v, model.voxel_size()))
            .collect()
    };
    let (vs, mx, my) = (model.voxel_size(), model.nx(), model.ny());
    let fine = VoxelModel::from_heights(mx, my, vs, whole(model.heights()))?
        .with_name(model.name())
        .with_editable(model.editable().to_vec())?
        .resampled(nx)?;
    let design = VoxelModel::from_heights(mx, my, vs, whole(heights))?.resampled(nx)?;
    let (comparison, _) = compare_lattice(&fine, def, domain_height, design.heights(), cancel)
        .map_err(|e| match e {
            Error::InvalidArgument(m) => {
                Error::invalid(format!("finer-grid check ({nx} columns): {m}"))
                    .with_fields(&m.fields)
            }
            other => other,
        })?;
    Ok(GridCheck::of(&fine, &comparison))
}

/// The lattice cross-check of a design found in another tunnel: original and design from
/// rest on the training grid.
pub fn check_in_lattice(
    model: &VoxelModel,
    def: &TunnelDef,
    domain_height: f64,
    heights: &[f32],
    cancel: &AtomicBool,
) -> Result<GridCheck> {
    let (comparison, _) = compare_lattice(model, def, domain_height, heights, cancel)?;
    Ok(GridCheck::of(model, &comparison))
}
