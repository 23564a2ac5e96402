//! The particle wind tunnel (DESIGN.md §5).
//!
//! A [`Tunnel`] owns the per-simulation state for one car: its own copy of the column heights
//! (so a design loop can edit them), the last [`Metrics`], the collision heat map and, for
//! frame-by-frame hosts, the live particles of the stepped simulation. One tunnel is used by
//! one thread at a time; the [`VoxelModel`] it was built from may be shared by many.

mod def;
mod metrics;

pub use def::{Solver, Surface, TunnelDef, AIR_SPEED_RANGE_MPH, MPH};
pub use metrics::Metrics;

use crate::model::VoxelModel;
use crate::{Error, Result};

/// A wind tunnel around one car.
pub struct Tunnel {
    def: TunnelDef,
    nx: usize,
    ny: usize,
    voxel_size: f32,
    heights: Vec<f32>,
    metrics: Metrics,
    heatmap: Vec<f32>,
    particles: Vec<[f32; 3]>,
}

impl Tunnel {
    /// A tunnel around `model` configured by `def` (validated here).
    pub fn new(model: &VoxelModel, def: &TunnelDef) -> Result<Self> {
        def.validate()?;
        Ok(Tunnel {
            def: def.clone(),
            nx: model.nx(),
            ny: model.ny(),
            voxel_size: model.voxel_size(),
            heights: model.heights().to_vec(),
            metrics: Metrics::default(),
            heatmap: vec![0.0; model.nx() * model.ny()],
            particles: Vec::new(),
        })
    }

    /// The configuration.
    pub fn def(&self) -> &TunnelDef {
        &self.def
    }
    /// Columns along x.
    pub fn nx(&self) -> usize {
        self.nx
    }
    /// Columns along y.
    pub fn ny(&self) -> usize {
        self.ny
    }
    /// Column width, m.
    pub fn voxel_size(&self) -> f32 {
        self.voxel_size
    }
    /// Current column heights, m, `[ny][nx]`.
    pub fn heights(&self) -> &[f32] {
        &self.heights
    }

    /// Replace the column heights (m, `[ny][nx]`); resets the stepped simulation.
    pub fn set_heights(&mut self, heights: &[f32]) -> Result<()> {
        if heights.len() != self.heights.len() {
            return Err(Error::invalid(format!(
                "heights has {} values, expected nx*ny = {}",
                heights.len(),
                self.heights.len()
            )));
        }
        crate::model::check_heights(heights, self.nx)?;
        self.heights.copy_from_slice(heights);
        self.reset();
        Ok(())
    }

    /// One full evaluation (`bursts` bursts) by the fastest path; returns its metrics.
    pub fn run(&mut self) -> Result<&Metrics> {
        Err(Error::Unsupported("tunnel solver not built yet".into()))
    }

    /// Advance the time-stepped simulation by `steps · dt`.
    pub fn step(&mut self, _steps: u32) -> Result<()> {
        Err(Error::Unsupported("tunnel solver not built yet".into()))
    }

    /// Clear the stepped simulation, the metrics and the heat map.
    pub fn reset(&mut self) {
        self.metrics = Metrics::default();
        self.heatmap.iter_mut().for_each(|c| *c = 0.0);
        self.particles.clear();
    }

    /// Metrics of the last `run`, or of the stepped simulation so far.
    pub fn metrics(&self) -> &Metrics {
        &self.metrics
    }

    /// Positions (m) of the live particles of the stepped simulation.
    pub fn particles(&self) -> &[[f32; 3]] {
        &self.particles
    }

    /// Collisions per column, `[ny][nx]`, of the last run or the stepped simulation so far.
    pub fn heatmap(&self) -> &[f32] {
        &self.heatmap
    }
}
