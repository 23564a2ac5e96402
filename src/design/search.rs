//! The baselines: random search and CMA-ES over the control-cell offsets, scored by the same
//! potential as PPO under common random numbers, with the same tunnel-evaluation budget.
//!
//! A candidate is a point `x ∈ [-1, 1]^K`; cell `k` is offset by `x_k·max_add` voxels when
//! `x_k ≥ 0` and `x_k·max_cut` when negative (CMA-ES samples are clamped into the box).
//! Candidates are evaluated in batches that share one tunnel seed; the original is measured
//! once per batch under the same seed and counts against the budget.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use cmaes::{CMAESOptions, DVector, Mode};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::config::{DesignConfig, EnvConfig};
use super::env::BestDesign;
use super::grid::ControlGrid;
use super::measure::{design_domain_height, mix64, training_seed, Probe};
use super::objective::Ratios;
use super::rng::SplitMix;
use crate::model::VoxelModel;
use crate::tunnel::Metrics;
use crate::{Error, Result};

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

/// Scores candidates of one car.
struct Scorer {
    model: VoxelModel,
    config: DesignConfig,
    grid: ControlGrid,
    /// Every probe is shared from this one (one lattice reference run per search).
    template: Probe,
}

struct Scored {
    design: BestDesign,
    metrics: Metrics,
}

impl Scorer {
    fn new(model: &VoxelModel, config: &DesignConfig) -> Result<Scorer> {
        config.validate()?;
        let domain_height = design_domain_height(model, &config.env);
        Ok(Scorer {
            grid: ControlGrid::new(model, config.env.grid_x, config.env.grid_y)?,
            template: Probe::new(model, &config.tunnel, domain_height)?,
            model: model.clone(),
            config: config.clone(),
        })
    }

    fn probe(&self) -> Result<Probe> {
        Ok(self.template.share())
    }

    /// Evaluations the original costs in a batch of a run that has used `used` so far: one
    /// per batch in the particle tunnels (a new seed each), only the first in the lattice
    /// (deterministic, run once).
    fn original_cost(&self, used: u64) -> u64 {
        let lattice = self.config.tunnel.solver == crate::tunnel::Solver::Lattice;
        u64::from(!(lattice && used > 0))
    }

    fn original(&self, seed: u64) -> Result<Metrics> {
        self.probe()?.measure(self.model.heights(), seed)
    }

    fn score(&self, probe: &mut Probe, x: &[f64], seed: u64, original: &Metrics) -> Result<Scored> {
        let offsets = offsets_from_unit(x, &self.config.env);
        let mut heights = vec![0.0; self.model.heights().len()];
        self.grid.apply(
            self.model.heights(),
            &offsets,
            self.model.voxel_size(),
            &mut heights,
        );
        let metrics = probe.measure(&heights, seed)?;
        let ratios = Ratios::of(&metrics, original);
        let improvement = self
            .config
            .objective
            .design_improvement(&ratios, &heights, &self.model);
        if !improvement.is_finite() {
            return Err(Error::Numerical(format!(
                "design objective is {improvement} (metrics {metrics:?})"
            )));
        }
        Ok(Scored {
            design: BestDesign {
                improvement,
                offsets,
                heights,
                ratios,
                seed,
            },
            metrics,
        })
    }

    fn score_batch(
        &self,
        candidates: &[Vec<f64>],
        seed: u64,
        original: &Metrics,
    ) -> Result<Vec<Scored>> {
        candidates
            .par_iter()
            .map_init(
                || self.probe(),
                |probe, x| match probe {
                    Ok(p) => self.score(p, x, seed, original),
                    Err(e) => Err(Error::invalid(e.to_string())),
                },
            )
            .collect()
    }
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
    let scorer = Scorer::new(model, config)?;
    let cells = scorer.grid.cells();
    let mut result = resume_from(start);
    let mut batch_index = result.curve.len() as u64;
    while result.evaluations + scorer.original_cost(result.evaluations) < budget {
        let mut rng = SplitMix::new(mix64(seed ^ 0x5241_4E44_4F4D) ^ mix64(batch_index));
        let original_cost = scorer.original_cost(result.evaluations);
        let size = (RANDOM_BATCH as u64).min(budget - result.evaluations - original_cost) as usize;
        let candidates: Vec<Vec<f64>> = (0..size)
            .map(|_| (0..cells).map(|_| rng.uniform(-1.0, 1.0)).collect())
            .collect();
        let tunnel_seed = training_seed(seed ^ 0x5EA2C4, batch_index);
        batch_index += 1;
        let original = scorer.original(tunnel_seed)?;
        let scored = scorer.score_batch(&candidates, tunnel_seed, &original)?;
        result.evaluations += original_cost + size as u64;
        for s in &scored {
            result.consider(&s.design);
        }
        let refs: Vec<&Scored> = scored.iter().collect();
        let point = curve_point(result.evaluations, &refs, &result.best);
        result.curve.push(point);
        if !progress(&result) {
            result.completed = false;
            break;
        }
    }
    Ok(result)
}

/// Initial CMA-ES step size in the unit box.
pub const CMAES_SIGMA: f64 = 0.3;

/// Generations without a better design after which CMA-ES restarts (IPOP).
pub const CMAES_STALL: u64 = 25;

struct CmaObjective<'a> {
    scorer: &'a Scorer,
    seed: AtomicU64,
    original: Mutex<Metrics>,
    scored: Mutex<Vec<Scored>>,
    error: Mutex<Option<Error>>,
}

impl CmaObjective<'_> {
    fn evaluate(&self, x: &DVector<f64>) -> f64 {
        let seed = self.seed.load(Ordering::Relaxed);
        let original = *self.original.lock().unwrap_or_else(|p| p.into_inner());
        let outcome = self
            .scorer
            .probe()
            .and_then(|mut p| self.scorer.score(&mut p, x.as_slice(), seed, &original));
        match outcome {
            Ok(s) => {
                let value = s.design.improvement;
                self.scored
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .push(s);
                value
            }
            Err(e) => {
                let mut slot = self.error.lock().unwrap_or_else(|p| p.into_inner());
                slot.get_or_insert(e);
                f64::NAN
            }
        }
    }
}

/// CMA-ES (the `cmaes` crate, default population `4 + ⌊3 ln K⌋`, step size [`CMAES_SIGMA`])
/// with IPOP restarts until `budget` tunnel evaluations are used: when a run stalls (the
/// crate's stopping tests, or no better design for [`CMAES_STALL`] generations) the search
/// restarts from the best design with the initial step size and twice the population, which
/// trades speed for a more global search (Auger & Hansen 2005). Each generation shares one tunnel seed; `progress` is called
/// after each generation as in [`random_search`].
///
/// `start` continues an interrupted run: its best design, curve and evaluation count are kept
/// and the search restarts from the best design (the distribution itself is not saved, so a
/// resumed run is not identical to an uninterrupted one).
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
    let scorer = Scorer::new(model, config)?;
    let cells = scorer.grid.cells();
    let objective = CmaObjective {
        scorer: &scorer,
        seed: AtomicU64::new(0),
        original: Mutex::new(Metrics::default()),
        scored: Mutex::new(Vec::new()),
        error: Mutex::new(None),
    };
    let evaluate = |x: &DVector<f64>| objective.evaluate(x);
    let resumed = start.is_some();
    let mut result = resume_from(start);
    let mut mean = vec![0.0; cells];
    let mut population = 0usize;
    let mut generation = result.curve.len() as u64;
    let mut restart = 0u64;
    if resumed {
        restart = 1 + generation;
        if let Some(best) = &result.best {
            mean = unit_from_offsets(&best.offsets, &config.env);
        }
    }
    'restarts: loop {
        let mut options = CMAESOptions::new(mean.clone(), sigma).mode(Mode::Maximize);
        if population > 0 {
            options = options.population_size(population);
        }
        let mut state = options
            .seed(mix_restart(seed, restart))
            .tol_stagnation(1_000_000)
            .tol_fun_hist(0.0)
            .build(&evaluate)
            .map_err(|e| Error::invalid(format!("CMA-ES options: {e:?}")))?;
        let lambda = state.parameters().lambda() as u64;
        let (mut best_then, mut stalled) = (best_value(&result), 0u64);
        loop {
            let original_cost = scorer.original_cost(result.evaluations);
            if result.evaluations + lambda + original_cost > budget {
                break 'restarts;
            }
            let tunnel_seed = training_seed(seed ^ 0x000C_3AE5, generation);
            generation += 1;
            let original = scorer.original(tunnel_seed)?;
            objective.seed.store(tunnel_seed, Ordering::Relaxed);
            *objective.original.lock().unwrap_or_else(|p| p.into_inner()) = original;
            let stop = state.next_parallel();
            if let Some(e) = objective
                .error
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .take()
            {
                return Err(e);
            }
            let mut scored =
                std::mem::take(&mut *objective.scored.lock().unwrap_or_else(|p| p.into_inner()));
            // Evaluation order across threads is not fixed; sort so that the result is.
            scored.sort_by(|a, b| a.design.offsets.partial_cmp(&b.design.offsets).unwrap());
            result.evaluations += original_cost + scored.len() as u64;
            for s in &scored {
                result.consider(&s.design);
            }
            let refs: Vec<&Scored> = scored.iter().collect();
            let point = curve_point(result.evaluations, &refs, &result.best);
            result.curve.push(point);
            if !progress(&result) {
                result.completed = false;
                break 'restarts;
            }
            let best_now = best_value(&result);
            stalled = if best_now > best_then { 0 } else { stalled + 1 };
            best_then = best_then.max(best_now);
            if stop.is_some() || stalled >= CMAES_STALL {
                break;
            }
        }
        restart += 1;
        population = 2 * lambda as usize;
        if let Some(best) = &result.best {
            mean = unit_from_offsets(&best.offsets, &config.env);
        }
    }
    Ok(result)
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
