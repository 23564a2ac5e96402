//! The ask/tell face of the searches: the search proposes a batch of designs
//! ([`Search::ask`]), the host measures them wherever it likes (threads, processes, a cluster)
//! and tells the metrics back in the same order ([`Search::tell`]). The built-in loops
//! ([`super::random_search`], [`super::cmaes_search`]) drive this same type, so a host that
//! measures each design as they do gets their result bit for bit.
//!
//! [`Search`] does what every method shares (the original's measurements, scoring, the
//! budget, the curve and the best designs); a [`Proposer`] per method chooses the candidates
//! and learns from their scores.

use super::{
    curve_point, offsets_from_unit, proposer, resume_from, Scored, SearchResult, CMAES_SIGMA,
};
use crate::design::config::{DesignConfig, EnvConfig};
use crate::design::env::BestDesign;
use crate::design::grid::ControlGrid;
use crate::design::measure::{design_domain_height, training_seed};
use crate::design::method::Method;
use crate::design::objective::Ratios;
use crate::model::VoxelModel;
use crate::tunnel::{Metrics, Solver, TunnelDef};
use crate::{Error, Result};

/// The method's own part of an ask/tell search: which candidates to measure next, and what
/// to learn from their scores. Candidates are points of the unit box `[-1, 1]^cells`
/// ([`offsets_from_unit`]).
pub(super) trait Proposer: std::fmt::Debug + Send + Sync {
    /// Salt of the batches' tunnel seeds, so that each method measures under its own seeds.
    fn seed_salt(&self) -> u64;

    /// Candidates in the first batch of a fresh search.
    fn first_batch(&self, round: &Round) -> Result<u64>;

    /// The candidates of the next batch, or `None` when they do not fit in `room` tunnel
    /// evaluations (then it may be asked again, with the same answer).
    fn propose(&mut self, round: &Round, room: u64) -> Result<Option<Vec<Vec<f64>>>>;

    /// Learns from the scores of the batch it proposed, in the order proposed; it may reorder
    /// `scored`, which is the order the curve and the best designs then see them in.
    fn learn(&mut self, scored: &mut [Scored]);

    /// Called once the told batch is recorded in `result`.
    fn recorded(&mut self, _result: &SearchResult, _round: &Round) -> Result<()> {
        Ok(())
    }

    /// A copy, for `Search: Clone`.
    fn boxed_clone(&self) -> Box<dyn Proposer>;
}

impl Clone for Box<dyn Proposer> {
    fn clone(&self) -> Self {
        self.boxed_clone()
    }
}

/// What a proposer may know about the search when it proposes or learns.
pub(super) struct Round<'a> {
    /// The run seed.
    pub seed: u64,
    /// Number of the batch to propose (batches told so far).
    pub index: u64,
    /// Control cells, the dimension of a candidate.
    pub cells: usize,
    /// The edit range, for turning designs back into candidates.
    pub env: &'a EnvConfig,
}

impl<'a> Round<'a> {
    /// The round after the batches recorded in `result`.
    fn after(seed: u64, result: &SearchResult, cells: usize, env: &'a EnvConfig) -> Self {
        Round {
            seed,
            index: result.curve.len() as u64,
            cells,
            env,
        }
    }
}

/// Where a new proposer starts.
pub(super) struct Start<'a> {
    /// Control cells, the dimension of a candidate.
    pub cells: usize,
    /// True when the search continues an earlier result (`result`) rather than starting
    /// from the original.
    pub continued: bool,
    /// The result the search starts from (empty for a fresh search).
    pub result: &'a SearchResult,
    /// The edit range.
    pub env: &'a EnvConfig,
    /// CMA-ES initial step size, unit box.
    pub sigma: f64,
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

/// A search over one car's control cells (CMA-ES, random search), driven from outside: ask
/// for a batch, measure its designs, tell their metrics. Not thread-safe; one host drives it.
#[derive(Debug, Clone)]
pub struct Search {
    model: VoxelModel,
    config: DesignConfig,
    grid: ControlGrid,
    method: Method,
    budget: u64,
    seed: u64,
    sigma: f64,
    domain_height: f64,
    result: SearchResult,
    /// The original's metrics where they are measured once (the lattice).
    original: Option<Metrics>,
    proposer: Box<dyn Proposer>,
    pending: Option<Batch>,
    /// Metrics told for each batch, in order (what a checkpoint stores).
    told: Vec<Vec<Metrics>>,
    /// CRC-32 of the earlier result the search continues, as JSON (`None`: a fresh search).
    /// Only the run drivers checkpoint such a search; it is part of its identity.
    start_crc: Option<u32>,
    done: bool,
}

impl Search {
    /// A fresh search of `model` with `config` by `method` (an ask/tell method: CMA-ES or
    /// random search), spending at most `budget` tunnel evaluations (the original's
    /// measurements included), seeded by `seed`.
    pub fn new(
        model: &VoxelModel,
        config: &DesignConfig,
        method: Method,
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
        method: Method,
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
        let proposer = proposer(
            method,
            &Start {
                cells: grid.cells(),
                continued,
                result: &result,
                env: &config.env,
                sigma,
            },
        )?;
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
            proposer,
            pending: None,
            told: Vec::new(),
            start_crc,
            done: false,
        })
    }

    /// Smallest budget (tunnel evaluations) in which this search, fresh, measures any design:
    /// the original and one batch (CMA-ES: a whole generation; random search: one candidate).
    pub fn smallest_budget(&self) -> Result<u64> {
        let round = Round::after(self.seed, &self.result, self.grid.cells(), &self.config.env);
        Ok(1 + self.proposer.first_batch(&round)?)
    }

    /// The method.
    pub fn method(&self) -> Method {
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
        let original_cost = self.original_cost();
        let room = self
            .budget
            .saturating_sub(self.result.evaluations + original_cost);
        let round = Round::after(self.seed, &self.result, self.grid.cells(), &self.config.env);
        let Some(candidates) = self.proposer.propose(&round, room)? else {
            return Ok(None);
        };
        let seed = training_seed(self.seed ^ self.proposer.seed_salt(), round.index);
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
        self.proposer.learn(&mut scored);
        self.record(cost, &scored);
        let round = Round::after(self.seed, &self.result, self.grid.cells(), &self.config.env);
        self.proposer.recorded(&self.result, &round)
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
}
