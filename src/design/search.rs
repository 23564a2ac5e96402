//! The baselines: random search and CMA-ES over the control-cell offsets, scored by the same
//! potential as PPO under common random numbers, with the same tunnel-evaluation budget.
//!
//! A candidate is a point `x ∈ [-1, 1]^K`; cell `k` is offset by `x_k·max_add` voxels when
//! `x_k ≥ 0` and `x_k·max_cut` when negative (CMA-ES samples are clamped into the box).
//! Candidates are evaluated in batches that share one tunnel seed; the original is measured
//! once per batch under the same seed and counts against the budget.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::config::{DesignConfig, EnvConfig};
use super::env::BestDesign;
use super::measure::{mix64, Probe};
use super::method::Method;
use super::objective::Ratios;
use crate::model::VoxelModel;
use crate::tunnel::Metrics;
use crate::{Error, Result};

mod ask_tell;
mod checkpoint;
mod cmaes;
mod random;

pub use ask_tell::{Batch, Search};

/// The proposer of `method`'s ask/tell search: each search method is one arm here (and its
/// module above); the other methods have none.
fn proposer(method: Method, start: &ask_tell::Start) -> Result<Box<dyn ask_tell::Proposer>> {
    match method {
        Method::Cmaes => Ok(Box::new(cmaes::Cmaes::new(start))),
        Method::Random => Ok(Box::new(random::Random)),
        other => Err(Error::invalid(format!(
            "{} is not an ask/tell search method",
            other.name()
        ))),
    }
}

/// One point of a learning curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// Tunnel evaluations (PPO: environment steps) used so far.
    pub step: u64,
    /// Mean `Φ − Φ₀` of the designs measured since the previous point (PPO: final designs of
    /// the episodes finished; CMA-ES: the generation; random search: the batch).
    pub improvement: f64,
    /// Best `Φ − Φ₀` seen so far.
    pub best_improvement: f64,
    /// Mean ratios of those designs to the original.
    pub ratios: Ratios,
    /// Mean metrics of those designs (training seeds; N, J, voxel units).
    pub metrics: Metrics,
}

/// What an optimiser returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchResult {
    /// The best design seen.
    pub best: Option<BestDesign>,
    /// The best distinct designs seen, best first (at most [`TOP_KEPT`]), for re-ranking.
    #[serde(default)]
    pub top: Vec<BestDesign>,
    /// Learning curve.
    pub curve: Vec<CurvePoint>,
    /// Tunnel evaluations used (originals included).
    pub evaluations: u64,
    /// False when the progress callback stopped the run early.
    pub completed: bool,
}

/// Most designs a search keeps in [`SearchResult::top`].
pub const TOP_KEPT: usize = 64;

impl SearchResult {
    /// Keeps `design` as the best and among the top designs when it earns it.
    pub fn consider(&mut self, design: &BestDesign) {
        BestDesign::keep_better(&mut self.best, design);
        keep_top(&mut self.top, design, TOP_KEPT);
    }
}

/// Inserts `design` into `top` (best first, distinct offsets, at most `limit`) when it is
/// better than the last one kept or there is room; a design already kept keeps its
/// better measurement.
pub fn keep_top(top: &mut Vec<BestDesign>, design: &BestDesign, limit: usize) {
    if let Some(k) = top.iter().position(|d| d.offsets == design.offsets) {
        if top[k].improvement >= design.improvement {
            return;
        }
        top.remove(k);
    }
    let at = top
        .iter()
        .position(|d| design.improvement > d.improvement)
        .unwrap_or(top.len());
    if at < limit {
        top.insert(at, design.clone());
        top.truncate(limit);
    }
}

/// Cell offsets (voxels) of a candidate `x` (clamped into `[-1, 1]`).
pub fn offsets_from_unit(x: &[f64], env: &EnvConfig) -> Vec<f32> {
    x.iter()
        .map(|&v| {
            let v = v.clamp(-1.0, 1.0) as f32;
            if v >= 0.0 {
                v * env.max_add
            } else {
                v * env.max_cut
            }
        })
        .collect()
}

/// A candidate measured and scored.
#[derive(Clone)]
struct Scored {
    design: BestDesign,
    metrics: Metrics,
}

/// Measures a batch as the built-in loops do: every design under the batch's seed, in
/// parallel, each thread with a probe shared from `template` (one lattice reference run).
fn measure_batch(template: &Probe, batch: &Batch) -> Result<Vec<Metrics>> {
    batch
        .designs
        .par_iter()
        .map_init(
            || template.share(),
            |probe, heights| probe.measure(heights, batch.seed),
        )
        .collect()
}

/// Runs `search` to the end with the built-in measurement, calling `progress` after each
/// batch (false stops early).
fn drive(
    mut search: Search,
    progress: &mut dyn FnMut(&SearchResult) -> bool,
) -> Result<SearchResult> {
    let completed = drive_search(&mut search, &mut |s| progress(s.result()))?;
    let mut result = search.into_result();
    result.completed = completed;
    Ok(result)
}

/// Measures and tells `search`'s batches with the built-in measurement until its budget is
/// spent (true) or `progress`, called after each batch, returns false (false).
pub(crate) fn drive_search(
    search: &mut Search,
    progress: &mut dyn FnMut(&Search) -> bool,
) -> Result<bool> {
    let template = Probe::new(
        search.model(),
        &search.config().tunnel,
        search.domain_height(),
    )?;
    while let Some(batch) = search.ask()? {
        let metrics = measure_batch(&template, batch)?;
        search.tell(&metrics)?;
        if !progress(search) {
            return Ok(false);
        }
    }
    Ok(true)
}

fn curve_point(step: u64, scored: &[&Scored], best: &Option<BestDesign>) -> CurvePoint {
    let n = scored.len().max(1) as f64;
    let sum = |f: &dyn Fn(&Scored) -> f64| scored.iter().map(|s| f(s)).sum::<f64>() / n;
    CurvePoint {
        step,
        improvement: sum(&|s| s.design.improvement),
        best_improvement: best.as_ref().map_or(f64::NAN, |b| b.improvement),
        ratios: Ratios {
            drag: sum(&|s| s.design.ratios.drag),
            kinetic_energy: sum(&|s| s.design.ratios.kinetic_energy),
            collision_count: sum(&|s| s.design.ratios.collision_count),
            heightmap_sum: sum(&|s| s.design.ratios.heightmap_sum),
        },
        metrics: Metrics {
            drag_force: sum(&|s| s.metrics.drag_force),
            kinetic_energy: sum(&|s| s.metrics.kinetic_energy),
            collision_count: sum(&|s| s.metrics.collision_count),
            heightmap_sum: sum(&|s| s.metrics.heightmap_sum),
            ..Metrics::default()
        },
    }
}

/// Candidates per random-search batch (one shared tunnel seed and one original each).
pub const RANDOM_BATCH: usize = 16;

/// Random search: `x` uniform in `[-1, 1]^K`, batches of [`RANDOM_BATCH`], until
/// `budget` tunnel evaluations are used. `progress` sees the result so far (its newest curve
/// point last) after each batch; returning false stops early.
///
/// `start` continues an earlier, interrupted run with the same arguments exactly (each batch
/// draws from its own stream).
pub fn random_search(
    model: &VoxelModel,
    config: &DesignConfig,
    budget: u64,
    seed: u64,
    start: Option<SearchResult>,
    progress: &mut dyn FnMut(&SearchResult) -> bool,
) -> Result<SearchResult> {
    let search = Search::continuing(
        model,
        config,
        Method::Random,
        budget,
        seed,
        start,
        CMAES_SIGMA,
    )?;
    drive(search, progress)
}

/// Initial CMA-ES step size in the unit box.
pub const CMAES_SIGMA: f64 = 0.3;

/// Generations without a better design after which CMA-ES restarts (IPOP).
pub const CMAES_STALL: u64 = 25;

/// CMA-ES (the `cmaes` crate, default population `4 + ⌊3 ln K⌋`, step size [`CMAES_SIGMA`])
/// with IPOP restarts until `budget` tunnel evaluations are used: when a run stalls (the
/// crate's stopping tests, or no better design for [`CMAES_STALL`] generations) the search
/// restarts from the best design with the initial step size and twice the population, which
/// trades speed for a more global search (Auger & Hansen 2005). Each generation shares one tunnel seed; `progress` is called
/// after each generation as in [`random_search`].
///
/// `start` continues from an earlier result: its best design, curve and evaluation count are
/// kept and the search restarts from the best design (a result does not hold the
/// distribution; an exact resume replays a [`Search`] checkpoint instead).
pub fn cmaes_search(
    model: &VoxelModel,
    config: &DesignConfig,
    budget: u64,
    seed: u64,
    start: Option<SearchResult>,
    progress: &mut dyn FnMut(&SearchResult) -> bool,
) -> Result<SearchResult> {
    cmaes_search_from(model, config, budget, seed, start, CMAES_SIGMA, progress)
}

/// [`cmaes_search`] with the initial step size `sigma` (unit box). A `start` with a best
/// design and no curve begins a fresh search around that design (a refinement).
pub fn cmaes_search_from(
    model: &VoxelModel,
    config: &DesignConfig,
    budget: u64,
    seed: u64,
    start: Option<SearchResult>,
    sigma: f64,
    progress: &mut dyn FnMut(&SearchResult) -> bool,
) -> Result<SearchResult> {
    let search = Search::continuing(model, config, Method::Cmaes, budget, seed, start, sigma)?;
    drive(search, progress)
}

fn best_value(result: &SearchResult) -> f64 {
    result
        .best
        .as_ref()
        .map_or(f64::NEG_INFINITY, |b| b.improvement)
}

/// Inverse of [`offsets_from_unit`].
fn unit_from_offsets(offsets: &[f32], env: &EnvConfig) -> Vec<f64> {
    offsets
        .iter()
        .map(|&o| {
            let bound = if o >= 0.0 { env.max_add } else { env.max_cut };
            if bound > 0.0 {
                (o / bound) as f64
            } else {
                0.0
            }
        })
        .collect()
}

fn resume_from(start: Option<SearchResult>) -> SearchResult {
    let mut result = start.unwrap_or(SearchResult {
        best: None,
        top: Vec::new(),
        curve: Vec::new(),
        evaluations: 0,
        completed: true,
    });
    result.completed = true;
    result
}

fn mix_restart(seed: u64, restart: u64) -> u64 {
    mix64(seed ^ restart.wrapping_mul(0xA24B_AED4_963E_E407))
}
