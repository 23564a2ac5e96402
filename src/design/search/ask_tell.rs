//! The ask/tell face of random search and CMA-ES: the search proposes a batch of designs
//! ([`Search::ask`]), the host measures them wherever it likes (threads, processes, a cluster)
//! and tells the metrics back in the same order ([`Search::tell`]). The built-in loops
//! ([`super::random_search`], [`super::cmaes_search`]) drive this same type, so a host that
//! measures each design as they do gets their result bit for bit.
//!
//! The `cmaes` crate only runs generations against an objective function it calls itself, so
//! the distribution is rebuilt by replay: the crate is deterministic for a seed, and feeding
//! it the objective values already told reproduces its state exactly. Each generation costs
//! one replay of the generations before it in the current restart (cheap next to a tunnel
//! evaluation), and a checkpoint is just the told metrics.

use cmaes::{CMAESOptions, DVector, Mode, ObjectiveFunction};
use serde::{Deserialize, Serialize};

use super::{
    best_value, curve_point, mix_restart, offsets_from_unit, resume_from, unit_from_offsets,
    Scored, SearchResult, CMAES_SIGMA, CMAES_STALL, RANDOM_BATCH,
};
use crate::design::config::DesignConfig;
use crate::design::env::BestDesign;
use crate::design::grid::ControlGrid;
use crate::design::measure::{design_domain_height, mix64, training_seed};
use crate::design::objective::Ratios;
use crate::design::rng::SplitMix;
use crate::model::VoxelModel;
use crate::tunnel::{Metrics, Solver, TunnelDef};
use crate::{Error, Result};

/// The searches with an ask/tell face.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SearchMethod {
    /// CMA-ES with IPOP restarts ([`super::cmaes_search`]).
    Cmaes,
    /// Uniform random search in batches of [`RANDOM_BATCH`] ([`super::random_search`]).
    Random,
}

impl SearchMethod {
    /// `"cmaes"` or `"random"`.
    pub fn from_name(name: &str) -> Result<SearchMethod> {
        match name.trim().to_ascii_lowercase().as_str() {
            "cmaes" | "cma-es" => Ok(SearchMethod::Cmaes),
            "random" => Ok(SearchMethod::Random),
            _ => Err(Error::invalid(format!(
                "unknown search method {name:?}; expected cmaes or random"
            ))),
        }
    }

    /// The method's name, as [`Self::from_name`] reads it.
    pub fn name(self) -> &'static str {
        match self {
            SearchMethod::Cmaes => "cmaes",
            SearchMethod::Random => "random",
        }
    }
}

/// One batch of designs the search wants measured, all under one tunnel seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// Tunnel seed of every measurement of the batch (common random numbers).
    pub seed: u64,
    /// True when `designs[0]` is the original car, measured for the ratios the candidates
    /// are scored by (every batch in the particle tunnels, the first in the lattice).
    pub original: bool,
    /// Column heights of each design, m, `[ny][nx]`.
    pub designs: Vec<Vec<f32>>,
    /// Evaluations the batch costs besides its candidates (the original's, when counted).
    original_cost: u64,
    /// Their cell offsets, voxels.
    offsets: Vec<Vec<f32>>,
}

/// CMA-ES state of the current restart, as the inputs that rebuild it.
#[derive(Debug, Clone)]
struct Restart {
    /// Restart number (seeds the crate's sampler).
    index: u64,
    /// Population size; 0 = the crate's default.
    population: usize,
    /// Initial mean, unit box.
    mean: Vec<f64>,
    /// Objective values told for each generation of this restart, in sample order.
    told: Vec<Vec<f64>>,
    /// Best value when the restart began or last improved.
    best_then: f64,
    /// Generations without a better design.
    stalled: u64,
    /// Candidates of the next generation, when the last replay sampled them.
    next: Option<(usize, Vec<Vec<f64>>)>,
}

/// What a replay of a restart gives.
struct Replayed {
    /// Population size.
    lambda: usize,
    /// True when the crate's stopping tests fired on the last told generation.
    stopped: bool,
    /// The next generation's candidates.
    next: Vec<Vec<f64>>,
}

/// The crate's objective during a replay: the told values in order, then it records the
/// points of the next generation.
struct Tape {
    values: std::vec::IntoIter<f64>,
    sampled: Vec<Vec<f64>>,
}

impl ObjectiveFunction for Tape {
    fn evaluate(&mut self, x: &DVector<f64>) -> f64 {
        match self.values.next() {
            Some(v) => v,
            None => {
                self.sampled.push(x.as_slice().to_vec());
                0.0
            }
        }
    }
}

impl Restart {
    fn new(index: u64, population: usize, mean: Vec<f64>, best_then: f64) -> Restart {
        Restart {
            index,
            population,
            mean,
            told: Vec::new(),
            best_then,
            stalled: 0,
            next: None,
        }
    }

    /// Rebuilds the crate's state from the told generations and samples the next one.
    fn replay(&self, seed: u64, sigma: f64) -> Result<Replayed> {
        let mut options = CMAESOptions::new(self.mean.clone(), sigma).mode(Mode::Maximize);
        if self.population > 0 {
            options = options.population_size(self.population);
        }
        let tape = Tape {
            values: self.told.concat().into_iter(),
            sampled: Vec::new(),
        };
        let mut state = options
            .seed(mix_restart(seed, self.index))
            .tol_stagnation(1_000_000)
            .tol_fun_hist(0.0)
            .build(tape)
            .map_err(|e| Error::invalid(format!("CMA-ES options: {e:?}")))?;
        let lambda = state.parameters().lambda();
        let mut stopped = false;
        for _ in &self.told {
            stopped = state.next().is_some();
        }
        let _ = state.next();
        let next = state.into_objective_function().sampled;
        debug_assert_eq!(next.len(), lambda);
        Ok(Replayed {
            lambda,
            stopped,
            next,
        })
    }
}

#[derive(Debug, Clone)]
enum State {
    Random,
    Cmaes(Restart),
}

/// A random or CMA-ES search over one car's control cells, driven from outside: ask for a
/// batch, measure its designs, tell their metrics. Not thread-safe; one host drives it.
#[derive(Debug, Clone)]
pub struct Search {
    model: VoxelModel,
    config: DesignConfig,
    grid: ControlGrid,
    method: SearchMethod,
    budget: u64,
    seed: u64,
    sigma: f64,
    domain_height: f64,
    result: SearchResult,
    /// The original's metrics where they are measured once (the lattice).
    original: Option<Metrics>,
    state: State,
    pending: Option<Batch>,
    /// Metrics told for each batch, in order (what a checkpoint stores).
    told: Vec<Vec<Metrics>>,
    /// CRC-32 of the earlier result the search continues, as JSON (`None`: a fresh search).
    /// Only the run drivers checkpoint such a search; it is part of its identity.
    start_crc: Option<u32>,
    done: bool,
}

impl Search {
    /// A fresh search of `model` with `config`, spending at most `budget` tunnel evaluations
    /// (the original's measurements included), seeded by `seed`.
    pub fn new(
        model: &VoxelModel,
        config: &DesignConfig,
        method: SearchMethod,
        budget: u64,
        seed: u64,
    ) -> Result<Search> {
        Search::continuing(model, config, method, budget, seed, None, CMAES_SIGMA)
    }

    /// Like [`Self::new`], continuing `start` (an interrupted run's result, or for CMA-ES a
    /// best design with no curve to refine around) with the CMA-ES step size `sigma` (unit
    /// box), as the built-in loops' `start` arguments describe.
    pub fn continuing(
        model: &VoxelModel,
        config: &DesignConfig,
        method: SearchMethod,
        budget: u64,
        seed: u64,
        start: Option<SearchResult>,
        sigma: f64,
    ) -> Result<Search> {
        config.validate()?;
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(Error::invalid(format!(
                "CMA-ES step size must be finite and > 0, got {sigma}"
            )));
        }
        let grid = ControlGrid::new(model, config.env.grid_x, config.env.grid_y)?;
        let continued = start.is_some();
        let start_crc = match &start {
            Some(r) => Some(crc32fast::hash(
                &serde_json::to_vec(r).map_err(|e| Error::invalid(format!("search start: {e}")))?,
            )),
            None => None,
        };
        let result = resume_from(start);
        let state = match method {
            SearchMethod::Random => State::Random,
            SearchMethod::Cmaes => {
                let mut restart = Restart::new(0, 0, vec![0.0; grid.cells()], 0.0);
                if continued {
                    restart.index = 1 + result.curve.len() as u64;
                    if let Some(best) = &result.best {
                        restart.mean = unit_from_offsets(&best.offsets, &config.env);
                    }
                }
                restart.best_then = best_value(&result);
                State::Cmaes(restart)
            }
        };
        Ok(Search {
            domain_height: design_domain_height(model, &config.env),
            model: model.clone(),
            config: config.clone(),
            grid,
            method,
            budget,
            seed,
            sigma,
            result,
            original: None,
            state,
            pending: None,
            told: Vec::new(),
            start_crc,
            done: false,
        })
    }

    /// Smallest budget (tunnel evaluations) in which this search, fresh, measures any design:
    /// the original and one batch (CMA-ES: a whole generation; random search: one candidate).
    pub fn smallest_budget(&self) -> Result<u64> {
        let batch = match &self.state {
            State::Random => 1,
            State::Cmaes(restart) => restart.replay(self.seed, self.sigma)?.lambda as u64,
        };
        Ok(1 + batch)
    }

    /// The method.
    pub fn method(&self) -> SearchMethod {
        self.method
    }

    /// Tunnel evaluations the search may use.
    pub fn budget(&self) -> u64 {
        self.budget
    }

    /// The run seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The car.
    pub fn model(&self) -> &VoxelModel {
        &self.model
    }

    /// The design settings.
    pub fn config(&self) -> &DesignConfig {
        &self.config
    }

    /// Tunnel settings of a batch's measurements: the search's tunnel with the batch's seed.
    /// Measure every design in a tunnel of these settings whose domain is sized for
    /// [`Self::domain_height`] (`Tunnel::with_domain_height`, or `reserve_height`).
    pub fn tunnel_def(&self, batch: &Batch) -> TunnelDef {
        TunnelDef {
            seed: batch.seed,
            ..self.config.tunnel.clone()
        }
    }

    /// Car height (m) every tunnel of the search is sized for (the tallest design it can make).
    pub fn domain_height(&self) -> f64 {
        self.domain_height
    }

    /// The result so far: best design, top designs, learning curve, evaluations used.
    pub fn result(&self) -> &SearchResult {
        &self.result
    }

    /// The result, consuming the search.
    pub fn into_result(self) -> SearchResult {
        self.result
    }

    /// Batches told so far.
    pub fn batches(&self) -> u64 {
        self.told.len() as u64
    }

    /// True once the budget has no room for another batch (then [`Self::ask`] gives `None`).
    pub fn is_done(&mut self) -> Result<bool> {
        Ok(self.ask()?.is_none())
    }

    /// Metrics told for each batch so far.
    pub(super) fn told(&self) -> &[Vec<Metrics>] {
        &self.told
    }

    /// CMA-ES initial step size, unit box.
    pub(super) fn sigma(&self) -> f64 {
        self.sigma
    }

    /// CRC-32 of the earlier result the search continues (`None`: a fresh search).
    pub(super) fn start_crc(&self) -> Option<u32> {
        self.start_crc
    }

    /// Evaluations the original costs in the next batch: one per batch in the particle
    /// tunnels (a new seed each), only the first in the lattice (deterministic, run once).
    fn original_cost(&self) -> u64 {
        let lattice = self.config.tunnel.solver == Solver::Lattice;
        u64::from(!(lattice && self.result.evaluations > 0))
    }

    /// The batch to measure next, or `None` when the budget is spent. Asking again before
    /// telling gives the same batch.
    pub fn ask(&mut self) -> Result<Option<&Batch>> {
        if self.pending.is_none() && !self.done {
            self.pending = self.next_batch()?;
            self.done = self.pending.is_none();
        }
        Ok(self.pending.as_ref())
    }

    fn next_batch(&mut self) -> Result<Option<Batch>> {
        let used = self.result.evaluations;
        let original_cost = self.original_cost();
        let index = self.result.curve.len() as u64;
        let (candidates, seed) = match &mut self.state {
            State::Random => {
                if used + original_cost >= self.budget {
                    return Ok(None);
                }
                let size = (RANDOM_BATCH as u64).min(self.budget - used - original_cost) as usize;
                let mut rng = SplitMix::new(mix64(self.seed ^ 0x5241_4E44_4F4D) ^ mix64(index));
                let cells = self.grid.cells();
                let candidates: Vec<Vec<f64>> = (0..size)
                    .map(|_| (0..cells).map(|_| rng.uniform(-1.0, 1.0)).collect())
                    .collect();
                (candidates, training_seed(self.seed ^ 0x5EA2C4, index))
            }
            State::Cmaes(restart) => {
                let (lambda, next) = match restart.next.take() {
                    Some(cached) => cached,
                    None => {
                        let r = restart.replay(self.seed, self.sigma)?;
                        (r.lambda, r.next)
                    }
                };
                if used + lambda as u64 + original_cost > self.budget {
                    restart.next = Some((lambda, next));
                    return Ok(None);
                }
                (next, training_seed(self.seed ^ 0x000C_3AE5, index))
            }
        };
        let lattice = self.config.tunnel.solver == Solver::Lattice;
        // A continued lattice search measures its original once more, uncounted.
        let original = !lattice || self.original.is_none();
        let mut designs = Vec::with_capacity(candidates.len() + usize::from(original));
        if original {
            designs.push(self.model.heights().to_vec());
        }
        let mut offsets = Vec::with_capacity(candidates.len());
        for x in &candidates {
            let o = offsets_from_unit(x, &self.config.env);
            let mut heights = vec![0.0; self.model.heights().len()];
            self.grid.apply(
                self.model.heights(),
                &o,
                self.model.voxel_size(),
                &mut heights,
            );
            designs.push(heights);
            offsets.push(o);
        }
        Ok(Some(Batch {
            seed,
            original,
            designs,
            original_cost,
            offsets,
        }))
    }

    /// Tells the metrics of the asked batch's designs, in the batch's order. On an error
    /// (wrong count, a non-finite score) the search is unchanged and the batch still pending.
    pub fn tell(&mut self, metrics: &[Metrics]) -> Result<()> {
        let Some(batch) = self.pending.as_ref() else {
            return Err(Error::invalid(if self.done {
                "the search is finished: its budget has no room for another batch".to_string()
            } else {
                "no batch to tell: ask for one first".to_string()
            }));
        };
        if metrics.len() != batch.designs.len() {
            return Err(Error::invalid(format!(
                "the batch has {} designs, got {} metrics",
                batch.designs.len(),
                metrics.len()
            )));
        }
        let (original, measured) = if batch.original {
            (metrics[0], &metrics[1..])
        } else {
            let stored = self
                .original
                .ok_or_else(|| Error::invalid("the original was never measured"))?;
            (stored, metrics)
        };
        let mut scored = Vec::with_capacity(measured.len());
        for (k, m) in measured.iter().enumerate() {
            let heights = &batch.designs[k + usize::from(batch.original)];
            let ratios = Ratios::of(m, &original);
            let improvement =
                self.config
                    .objective
                    .design_improvement(&ratios, heights, &self.model);
            if !improvement.is_finite() {
                return Err(Error::Numerical(format!(
                    "design objective is {improvement} (metrics {m:?})"
                )));
            }
            scored.push(Scored {
                design: BestDesign {
                    improvement,
                    offsets: batch.offsets[k].clone(),
                    heights: heights.clone(),
                    ratios,
                    seed: batch.seed,
                },
                metrics: *m,
            });
        }
        let batch = self.pending.take().expect("checked above");
        if batch.original && self.config.tunnel.solver == Solver::Lattice {
            self.original = Some(original);
        }
        let cost = batch.original_cost + scored.len() as u64;
        self.told.push(metrics.to_vec());
        match &mut self.state {
            State::Random => self.record(cost, &scored),
            State::Cmaes(restart) => {
                restart
                    .told
                    .push(scored.iter().map(|s| s.design.improvement).collect());
                // The curve and the top list see a generation in a fixed order.
                let mut sorted: Vec<&Scored> = scored.iter().collect();
                sorted.sort_by(|a, b| a.design.offsets.partial_cmp(&b.design.offsets).unwrap());
                let sorted: Vec<Scored> = sorted.into_iter().cloned().collect();
                self.record(cost, &sorted);
                self.after_generation()?;
            }
        }
        Ok(())
    }

    fn record(&mut self, cost: u64, scored: &[Scored]) {
        self.result.evaluations += cost;
        for s in scored {
            self.result.consider(&s.design);
        }
        let refs: Vec<&Scored> = scored.iter().collect();
        let point = curve_point(self.result.evaluations, &refs, &self.result.best);
        self.result.curve.push(point);
    }

    /// CMA-ES bookkeeping after a told generation: stall count, stopping tests, IPOP restart.
    fn after_generation(&mut self) -> Result<()> {
        let best_now = best_value(&self.result);
        let State::Cmaes(restart) = &mut self.state else {
            return Ok(());
        };
        let replayed = restart.replay(self.seed, self.sigma)?;
        restart.stalled = if best_now > restart.best_then {
            0
        } else {
            restart.stalled + 1
        };
        restart.best_then = restart.best_then.max(best_now);
        if replayed.stopped || restart.stalled >= CMAES_STALL {
            let mean = match &self.result.best {
                Some(best) => unit_from_offsets(&best.offsets, &self.config.env),
                None => restart.mean.clone(),
            };
            *restart = Restart::new(restart.index + 1, 2 * replayed.lambda, mean, best_now);
        } else {
            restart.next = Some((replayed.lambda, replayed.next));
        }
        Ok(())
    }
}
