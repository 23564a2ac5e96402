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
    /// Learning curve.
    pub curve: Vec<CurvePoint>,
    /// Tunnel evaluations used (originals included).
    pub evaluations: u64,
    /// False when the progress callback stopped the run early.
    pub completed: bool,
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
    /// Car height the tunnels are sized for, m ([`design_domain_height`]).
    domain_height: f64,
}

struct Scored {
    design: BestDesign,
    metrics: Metrics,
}

impl Scorer {
    fn new(model: &VoxelModel, config: &DesignConfig) -> Result<Scorer> {
        config.validate()?;
        Ok(Scorer {
            grid: ControlGrid::new(model, config.env.grid_x, config.env.grid_y)?,
            domain_height: design_domain_height(model, &config.env),
            model: model.clone(),
            config: config.clone(),
        })
    }

    fn probe(&self) -> Result<Probe> {
        Probe::new(&self.model, &self.config.tunnel, self.domain_height)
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
        let improvement = self.config.objective.improvement(&ratios);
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
    while result.evaluations + 2 <= budget {
        let mut rng = SplitMix::new(mix64(seed ^ 0x5241_4E44_4F4D) ^ mix64(batch_index));
        let size = (RANDOM_BATCH as u64).min(budget - result.evaluations - 1) as usize;
        let candidates: Vec<Vec<f64>> = (0..size)
            .map(|_| (0..cells).map(|_| rng.uniform(-1.0, 1.0)).collect())
            .collect();
        let tunnel_seed = training_seed(seed ^ 0x5EA2C4, batch_index);
        batch_index += 1;
        let original = scorer.original(tunnel_seed)?;
        let scored = scorer.score_batch(&candidates, tunnel_seed, &original)?;
        result.evaluations += 1 + size as u64;
        for s in &scored {
            BestDesign::keep_better(&mut result.best, &s.design);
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

/// CMA-ES (the `cmaes` crate, default population `4 + ⌊3 ln K⌋`, step size [`CMAES_SIGMA`],
/// restarted from the best design with half the step size if it stops early) until `budget`
/// tunnel evaluations are used. Each generation shares one tunnel seed; `progress` is called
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
    let mut sigma = CMAES_SIGMA;
    let mut generation = result.curve.len() as u64;
    let mut restart = 0u64;
    if resumed {
        restart = 1 + generation;
        if let Some(best) = &result.best {
            mean = unit_from_offsets(&best.offsets, &config.env);
        }
    }
    'restarts: loop {
        let mut state = CMAESOptions::new(mean.clone(), sigma)
            .mode(Mode::Maximize)
            .seed(mix_restart(seed, restart))
            .tol_stagnation(1_000_000)
            .tol_fun_hist(0.0)
            .build(&evaluate)
            .map_err(|e| Error::invalid(format!("CMA-ES options: {e:?}")))?;
        let lambda = state.parameters().lambda() as u64;
        loop {
            if result.evaluations + lambda + 1 > budget {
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
            result.evaluations += 1 + scored.len() as u64;
            for s in &scored {
                BestDesign::keep_better(&mut result.best, &s.design);
            }
            let refs: Vec<&Scored> = scored.iter().collect();
            let point = curve_point(result.evaluations, &refs, &result.best);
            result.curve.push(point);
            if !progress(&result) {
                result.completed = false;
                break 'restarts;
            }
            if stop.is_some() {
                break;
            }
        }
        restart += 1;
        sigma *= 0.5;
        if let Some(best) = &result.best {
            mean = unit_from_offsets(&best.offsets, &config.env);
        }
    }
    Ok(result)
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
