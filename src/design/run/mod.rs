//! One design run end to end, by any method: [`run`] optimises with the method's driver
//! (PPO, an ask/tell search, or the multi-fidelity search), re-measures the best design on
//! held-out seeds, and the `write_*` functions write the outputs (report, curves, figures,
//! design files, policy).

use std::path::PathBuf;
use std::time::Duration;

use super::config::DesignConfig;
use super::env::BestDesign;
use super::measure::Comparison;
use super::method::Method;
use super::report::Report;
use super::search::CurvePoint;
use crate::model::VoxelModel;
use crate::Result;

mod baseline;
mod finish;
mod multifidelity;
mod ppo;

pub use finish::{write_design_files, write_policy_files, write_report_files};
pub use ppo::design_trainer;

/// Runs `spec` on `model` with its method's driver and re-measures the best design.
/// `observer` sees every curve point; returning false stops the run with a checkpoint (when
/// `spec.checkpoint_dir` is set) and `Err(Cancelled)`, and `spec.resume` continues it.
pub fn run(
    model: &VoxelModel,
    spec: &RunSpec,
    observer: &mut dyn FnMut(&Progress) -> bool,
) -> Result<RunOutcome> {
    match spec.method {
        Method::Ppo => ppo::run_ppo_design(model, spec, observer),
        Method::MultiFidelity => multifidelity::run_multifidelity_design(model, spec, observer),
        // The other methods are ask/tell searches (`Search` refuses any that is not).
        _ => baseline::run_search_design(model, spec, observer),
    }
}

/// Smallest budget (tunnel evaluations) in which a fresh run of `spec` measures any design
/// (a search: the original and its first batch; multi-fidelity: its particle CMA-ES), or
/// `None` when any budget does (PPO). A smaller budget would run nothing.
pub fn smallest_budget(model: &VoxelModel, spec: &RunSpec) -> Result<Option<u64>> {
    let search = match spec.method {
        Method::Ppo => return Ok(None),
        Method::MultiFidelity => Method::Cmaes,
        method => method,
    };
    let spec = RunSpec {
        method: search,
        ..spec.clone()
    };
    baseline::smallest_budget(model, &spec).map(Some)
}

/// How often a running optimisation writes its checkpoint.
const CHECKPOINT_PERIOD: Duration = Duration::from_secs(30);

/// Tunnel evaluations a PPO run of `steps` environment steps uses with episodes of
/// `time_horizon` steps (one original per episode plus one per step); the baselines get the
/// same budget.
pub fn evaluation_budget(steps: u64, time_horizon: usize) -> u64 {
    steps + steps.div_ceil(time_horizon.max(1) as u64)
}

/// The most PPO steps whose [`evaluation_budget`] fits in `evaluations`, up to rounding:
/// `⌊n·h / (h + 1)⌋` for `n` evaluations and episodes of `h` steps.
fn steps_for_evaluations(evaluations: u64, time_horizon: usize) -> u64 {
    let horizon = time_horizon as u64;
    evaluations * horizon / (horizon + 1)
}

/// What to run.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// Method.
    pub method: Method,
    /// PPO environment steps; the searches use [`evaluation_budget`] of it unless
    /// `evaluations` is set ([`RunSpec::for_evaluations`] sets both).
    pub steps: u64,
    /// Seed of everything random in the run.
    pub seed: u64,
    /// Environment, objective, tunnel and held-out settings.
    pub config: DesignConfig,
    /// Where checkpoints go (`None`: no checkpoints).
    pub checkpoint_dir: Option<PathBuf>,
    /// Continue from the checkpoint in `checkpoint_dir`.
    pub resume: bool,
    /// Set (from any thread, e.g. a signal handler) to stop the run: training stops as when
    /// the observer returns false, the held-out re-measurement with `Err(Cancelled)`.
    pub cancel: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// Tunnel evaluations of the searches, when given; otherwise [`evaluation_budget`] of
    /// `steps`.
    pub evaluations: Option<u64>,
    /// Particle runs: re-measure the original and the best design in the lattice tunnel too
    /// (`Report::lattice_check`).
    pub lattice_check: bool,
}

impl RunSpec {
    /// A run of `method` for `steps` PPO steps (the baselines: the same evaluations) with
    /// `seed` and `config`; no checkpoints, no lattice cross-check.
    pub fn new(method: Method, steps: u64, seed: u64, config: DesignConfig) -> RunSpec {
        RunSpec {
            method,
            steps,
            seed,
            config,
            checkpoint_dir: None,
            resume: false,
            cancel: None,
            evaluations: None,
            lattice_check: false,
        }
    }

    /// A run of `method` for `evaluations` tunnel evaluations (PPO: the steps that use about
    /// as many, one original per episode included) with `seed` and `config`; no checkpoints,
    /// no lattice cross-check.
    pub fn for_evaluations(
        method: Method,
        evaluations: u64,
        seed: u64,
        config: DesignConfig,
    ) -> RunSpec {
        let steps = steps_for_evaluations(evaluations, config.env.time_horizon);
        RunSpec {
            evaluations: Some(evaluations),
            ..RunSpec::new(method, steps, seed, config)
        }
    }

    /// Tunnel evaluations the searches may use.
    pub fn budget(&self) -> u64 {
        self.evaluations
            .unwrap_or_else(|| evaluation_budget(self.steps, self.config.env.time_horizon))
    }
}

/// Progress of a run, passed to the observer after each curve point.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Steps (PPO) or evaluations (baselines) done.
    pub done: u64,
    /// Steps or evaluations in the whole run.
    pub total: u64,
    /// The newest curve point.
    pub point: CurvePoint,
    /// Ratios to the original of the best design so far (training measurement).
    pub best: Option<super::objective::Ratios>,
}

/// Everything a finished run produced.
pub struct RunOutcome {
    /// The report (held-out metrics).
    pub report: Report,
    /// Learning curve.
    pub curve: Vec<CurvePoint>,
    /// The best design seen (the original when nothing was better).
    pub best: BestDesign,
    /// Held-out comparison of original and best design.
    pub comparison: Comparison,
    /// Heat maps of the original and the best design: collisions per column (first held-out
    /// seed) or, with the lattice, the surface pressure coefficient per column.
    pub heatmap_before: Vec<f32>,
    /// See `heatmap_before`.
    pub heatmap_after: Vec<f32>,
    /// The trained policy (PPO only).
    pub policy: Option<crate::rl::Policy>,
}
