//! One design run end to end: optimise with the chosen method, re-measure the best design on
//! held-out seeds, and write the outputs (report, curves, figures, design files, policy).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::config::DesignConfig;
use super::env::BestDesign;
use super::field_figures::{plot_column_map, ColumnField};
use super::figures::{plot_curves, Series};
use super::lattice_check::{check_in_lattice, compare_finer_grid, compare_lattice};
use super::manifest;
use super::measure::{
    compare_heldout_until, design_domain_height, heldout_seed, Comparison, Probe,
};
use super::report::{curves_csv_rows, Report, CURVES_HEADER};
use super::search::{drive_search, CurvePoint, Search, SearchMethod, SearchResult, CMAES_SIGMA};
use super::select::select;
use crate::model::VoxelModel;
use crate::tunnel::Solver;
use crate::{Error, Result};

/// Optimisation method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// PPO on the design environment.
    Ppo,
    /// CMA-ES over the control-cell offsets.
    Cmaes,
    /// Uniform random search over the control-cell offsets.
    Random,
    /// CMA-ES in the particle tunnel, its best candidates re-ranked in the lattice tunnel,
    /// the winner refined there by a short CMA-ES ([`super::MultiFidelityConfig`]).
    #[serde(rename = "multifidelity")]
    MultiFidelity,
}

/// Names accepted by [`Method::from_name`].
pub const METHODS: [&str; 4] = ["ppo", "cmaes", "random", "multifidelity"];

impl Method {
    /// `ppo`, `cmaes` or `random`.
    pub fn from_name(name: &str) -> Result<Method> {
        match name.trim().to_ascii_lowercase().as_str() {
            "ppo" => Ok(Method::Ppo),
            "cmaes" | "cma-es" => Ok(Method::Cmaes),
            "random" => Ok(Method::Random),
            "multifidelity" | "multi-fidelity" => Ok(Method::MultiFidelity),
            _ => Err(Error::invalid(format!(
                "unknown method {name:?}; expected one of {}",
                METHODS.join(", ")
            ))),
        }
    }

    /// The method's name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Ppo => "ppo",
            Method::Cmaes => "cmaes",
            Method::Random => "random",
            Method::MultiFidelity => "multifidelity",
        }
    }
}

/// Tunnel evaluations a PPO run of `steps` environment steps uses with episodes of
/// `time_horizon` steps (one original per episode plus one per step); the baselines get the
/// same budget.
pub fn evaluation_budget(steps: u64, time_horizon: usize) -> u64 {
    steps + steps.div_ceil(time_horizon.max(1) as u64)
}

/// What to run.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// Method.
    pub method: Method,
    /// PPO environment steps; the baselines use [`evaluation_budget`] of it.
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
    /// Tunnel evaluations of the baselines, when given; otherwise [`evaluation_budget`] of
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

    /// Tunnel evaluations the baselines may use.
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

/// Saved state of an interrupted baseline run.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct BaselineCheckpoint {
    method: Method,
    steps: u64,
    seed: u64,
    /// Tunnel evaluations of the run (0 in checkpoints that predate the field).
    #[serde(default)]
    budget: u64,
    seconds: f64,
    result: SearchResult,
}

/// Role of the baseline's run part: the JSON above (see [`super::manifest`]).
const SEARCH_PART: &str = "search";

/// Role of the baseline's search state: the metrics told so far ([`Search::state_bytes`]),
/// which a resume replays so that it continues exactly where the run stood.
const TOLD_PART: &str = "told";

/// How often a running optimisation writes its checkpoint.
pub(super) const CHECKPOINT_PERIOD: Duration = Duration::from_secs(30);

/// Writes the search state as a checkpoint unit (manifest with checksums, renamed last); its
/// update counter is the evaluations used.
fn save_baseline(spec: &RunSpec, seconds: f64, search: &Search) -> Result<()> {
    if let Some(dir) = &spec.checkpoint_dir {
        let state = BaselineCheckpoint {
            method: spec.method,
            steps: spec.steps,
            seed: spec.seed,
            budget: spec.budget(),
            seconds,
            result: search.result().clone(),
        };
        let text = serde_json::to_string(&state).map_err(|e| Error::invalid(e.to_string()))?;
        let told = search.state_bytes()?;
        manifest::save(
            dir,
            search.result().evaluations,
            &[
                (SEARCH_PART, "json", text.as_bytes()),
                (TOLD_PART, "bin", &told),
            ],
        )?;
    }
    Ok(())
}

/// The search `fresh` (a new search, or one continuing `fresh`'s result) of `spec`.
fn new_search(
    model: &VoxelModel,
    spec: &RunSpec,
    fresh: Option<SearchResult>,
    sigma: f64,
) -> Result<Search> {
    let method = match spec.method {
        Method::Cmaes => SearchMethod::Cmaes,
        Method::Random => SearchMethod::Random,
        Method::Ppo | Method::MultiFidelity => {
            return Err(Error::invalid(format!(
                "{} is not a baseline method",
                spec.method.name()
            )))
        }
    };
    Search::continuing(
        model,
        &spec.config,
        method,
        spec.budget(),
        spec.seed,
        fresh,
        sigma,
    )
}

/// Smallest budget (tunnel evaluations) in which a fresh baseline run of `spec` (or the
/// particle stage of a multi-fidelity run) measures any design: the original and one
/// CMA-ES generation, or one random candidate. A smaller budget would run nothing.
pub fn smallest_baseline_budget(model: &VoxelModel, spec: &RunSpec) -> Result<u64> {
    let method = match spec.method {
        Method::MultiFidelity => Method::Cmaes,
        m => m,
    };
    new_search(
        model,
        &RunSpec {
            method,
            ..spec.clone()
        },
        None,
        CMAES_SIGMA,
    )?
    .smallest_budget()
}

/// The search of `spec` as its checkpoint left it, with the seconds it had run, or `None`
/// when the run does not resume. A checkpoint without the told metrics (written by earlier
/// versions) continues from its saved result, which is not exact for CMA-ES.
fn load_baseline(
    model: &VoxelModel,
    spec: &RunSpec,
    fresh: Option<SearchResult>,
    sigma: f64,
) -> Result<Option<(f64, Search)>> {
    if !spec.resume {
        return Ok(None);
    }
    let dir = spec
        .checkpoint_dir
        .as_ref()
        .ok_or_else(|| Error::invalid("--resume needs a checkpoint folder"))?;
    let loaded = manifest::load(dir)?;
    let (path, text) = loaded.part(dir, SEARCH_PART)?;
    let state: BaselineCheckpoint =
        serde_json::from_slice(text).map_err(|e| Error::format(path, e.to_string()))?;
    if state.result.evaluations != loaded.update {
        return Err(Error::format(
            path,
            format!(
                "search state at {} evaluations but the manifest says {}",
                state.result.evaluations, loaded.update
            ),
        ));
    }
    let budget_differs = state.budget != 0 && state.budget != spec.budget();
    if state.method != spec.method
        || state.steps != spec.steps
        || state.seed != spec.seed
        || budget_differs
    {
        return Err(Error::invalid(format!(
            "{}: checkpoint is of a {} run with {} steps ({} evaluations) and seed {}, not of \
             this {} run with {} steps ({} evaluations) and seed {}",
            path.display(),
            state.method.name(),
            state.steps,
            state.budget,
            state.seed,
            spec.method.name(),
            spec.steps,
            spec.budget(),
            spec.seed
        )));
    }
    let search = if loaded.parts.contains_key(TOLD_PART) {
        let (path, told) = loaded.part(dir, TOLD_PART)?;
        let search = new_search(model, spec, fresh, sigma)?.replay_state(told, path)?;
        let replayed = search.result().evaluations;
        if replayed != state.result.evaluations {
            return Err(Error::format(
                path,
                format!(
                    "the told metrics replay to {replayed} evaluations, the saved result has {}",
                    state.result.evaluations
                ),
            ));
        }
        search
    } else {
        new_search(model, spec, Some(state.result), sigma)?
    };
    Ok(Some((state.seconds, search)))
}

/// Runs a baseline (CMA-ES or random search). A stop request from the observer saves a
/// checkpoint and returns `Err(Cancelled)`. A fresh run checkpoints once right after setup,
/// so a run killed at any point can resume.
/// `fresh` is where a run that has no checkpoint starts (`None`: from the original), and
/// `sigma` the CMA-ES step size.
pub(super) fn run_baseline(
    model: &VoxelModel,
    spec: &RunSpec,
    fresh: Option<SearchResult>,
    sigma: f64,
    observer: &mut dyn FnMut(&Progress) -> bool,
) -> Result<(SearchResult, f64)> {
    let budget = spec.budget();
    if fresh.is_none() {
        let smallest = new_search(model, spec, None, sigma)?.smallest_budget()?;
        if budget < smallest {
            return Err(Error::invalid(format!(
                "a budget of {budget} tunnel evaluations runs no {} batch: the smallest that \
                 runs is {smallest} (the original and {} designs)",
                spec.method.name(),
                smallest - 1
            )));
        }
    }
    let (previous_seconds, mut search) = match load_baseline(model, spec, fresh.clone(), sigma)? {
        Some(loaded) => loaded,
        None => {
            let search = new_search(model, spec, fresh, sigma)?;
            save_baseline(spec, 0.0, &search)?;
            (0.0, search)
        }
    };
    let started = Instant::now();
    let mut last_save = Instant::now();
    let mut save_error = None;
    // A partial result is saved every CHECKPOINT_PERIOD so that a killed run loses little.
    let mut on_batch = |s: &Search| {
        if last_save.elapsed() >= CHECKPOINT_PERIOD {
            last_save = Instant::now();
            let seconds = previous_seconds + started.elapsed().as_secs_f64();
            if let Err(e) = save_baseline(spec, seconds, s) {
                save_error = Some(e);
                return false;
            }
        }
        let r = s.result();
        let point = *r.curve.last().expect("a curve point per batch");
        observer(&Progress {
            done: point.step,
            total: budget,
            point,
            best: r.best.as_ref().map(|b| b.ratios),
        })
    };
    let completed = drive_search(&mut search, &mut on_batch)?;
    if let Some(e) = save_error {
        return Err(e);
    }
    let seconds = previous_seconds + started.elapsed().as_secs_f64();
    save_baseline(spec, seconds, &search)?;
    let mut result = search.into_result();
    result.completed = completed;
    if !completed {
        return Err(Error::Cancelled(format!(
            "{} stopped after {} of {budget} evaluations; checkpoint saved, continue with --resume",
            spec.method.name(),
            result.evaluations
        )));
    }
    Ok((result, seconds))
}

/// Held-out comparison, heat maps and report of a finished optimisation.
#[allow(clippy::too_many_arguments)]
pub(super) fn finish(
    model: &VoxelModel,
    spec: &RunSpec,
    candidates: &[BestDesign],
    curve: Vec<CurvePoint>,
    env_steps: u64,
    evaluations: u64,
    optimisation_seconds: f64,
    completed: bool,
) -> Result<RunOutcome> {
    let started = Instant::now();
    // The original competes too: a run that found nothing better reports the original
    // rather than the least bad of its designs.
    let mut candidates = candidates.to_vec();
    if let Some(first) = candidates.first() {
        let original = BestDesign {
            improvement: 0.0,
            offsets: vec![0.0; first.offsets.len()],
            heights: model.heights().to_vec(),
            ratios: super::objective::Ratios::ONE,
            seed: 0,
        };
        super::search::keep_top(&mut candidates, &original, super::search::TOP_KEPT);
    }
    let selected = select(model, &spec.config, spec.seed, &candidates)?;
    let selection = selected.as_ref().map(|(_, s)| s.clone());
    let best = selected.map(|(b, _)| b).unwrap_or_else(|| BestDesign {
        improvement: 0.0,
        offsets: Vec::new(),
        heights: model.heights().to_vec(),
        ratios: super::objective::Ratios::ONE,
        seed: 0,
    });
    let domain = design_domain_height(model, &spec.config.env);
    let never = std::sync::atomic::AtomicBool::new(false);
    let cancel = spec.cancel.as_deref().unwrap_or(&never);
    let tunnel = &spec.config.tunnel;
    let lattice = tunnel.solver == Solver::Lattice;
    let (comparison, [heatmap_before, heatmap_after]) = if lattice {
        compare_lattice(model, tunnel, domain, &best.heights, cancel)?
    } else {
        let comparison = compare_heldout_until(
            model,
            tunnel,
            domain,
            &spec.config.heldout,
            &best.heights,
            cancel,
        )?;
        let mut probe = Probe::new(model, tunnel, domain)?;
        let (_, before) = probe.measure_with_heatmap(model.heights(), heldout_seed(0))?;
        let (_, after) = probe.measure_with_heatmap(&best.heights, heldout_seed(0))?;
        (comparison, [before, after])
    };
    // Lattice runs are checked on a finer grid, particle runs in the lattice.
    let check: Option<LatticeCheck> = if lattice {
        Some(compare_finer_grid)
    } else if spec.lattice_check {
        Some(check_in_lattice)
    } else {
        None
    };
    let check = check
        .map(|f| f(model, tunnel, domain, &best.heights, cancel))
        .transpose()?;
    let seconds = optimisation_seconds + started.elapsed().as_secs_f64();
    let mut report = Report::new(
        model.name(),
        &spec.config.objective,
        spec.method.name(),
        env_steps,
        evaluations,
        seconds,
        spec.seed,
        completed,
        best.improvement,
        &comparison,
    );
    report.solver = tunnel.solver.name().to_string();
    report.heldout_improvement -= spec
        .config
        .objective
        .smoothness_penalty(&best.heights, model);
    match check {
        Some(c) if lattice => report.set_finer_grid(c),
        Some(c) => report.set_lattice_check(c),
        None => {}
    }
    report.selection = selection;
    Ok(RunOutcome {
        report,
        curve,
        best,
        comparison,
        heatmap_before,
        heatmap_after,
        policy: None,
    })
}

/// Runs a baseline method on `model` and re-measures its best design. `observer` sees every
/// curve point; returning false stops the run (checkpoint saved, `Err(Cancelled)`).
pub fn run_baseline_design(
    model: &VoxelModel,
    spec: &RunSpec,
    observer: &mut dyn FnMut(&Progress) -> bool,
) -> Result<RunOutcome> {
    spec.config.validate()?;
    let (result, seconds) = run_baseline(model, spec, None, CMAES_SIGMA, observer)?;
    finish(
        model,
        spec,
        &candidates_of(&result),
        result.curve,
        result.evaluations,
        result.evaluations,
        seconds,
        result.completed,
    )
}

/// [`compare_finer_grid`] or [`check_in_lattice`].
type LatticeCheck = fn(
    &VoxelModel,
    &crate::tunnel::TunnelDef,
    f64,
    &[f32],
    &std::sync::atomic::AtomicBool,
) -> Result<super::lattice_check::GridCheck>;

/// A search's candidates for [`select`], best first (its best alone for results saved before
/// the top designs were kept).
pub(super) fn candidates_of(result: &SearchResult) -> Vec<BestDesign> {
    if result.top.is_empty() {
        result.best.iter().cloned().collect()
    } else {
        result.top.clone()
    }
}

/// Writes `report.json`, `report.md`, `curves.csv` and `curves.png` of `outcome` to `dir`.
pub fn write_report_files(dir: &Path, outcome: &RunOutcome) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let r = &outcome.report;
    crate::safe_file::write(&dir.join("report.json"), r.to_json().as_bytes())?;
    crate::safe_file::write(&dir.join("report.md"), r.to_markdown().as_bytes())?;
    let mut csv = String::from(CURVES_HEADER);
    csv.push('\n');
    curves_csv_rows(&r.method, &outcome.curve, &mut csv);
    crate::safe_file::write(&dir.join("curves.csv"), csv.as_bytes())?;
    plot_curves(
        &dir.join("curves.png"),
        &format!("{} / {} / {}", r.car, r.objective, r.method),
        &[Series {
            label: &r.method,
            points: &outcome.curve,
        }],
    )?;
    Ok(())
}

/// Writes the design files of `outcome` to `dir`: `best_heights.png` (16-bit height map),
/// `best_model.obj`, `heatmap_before.png` / `heatmap_after.png` (collisions or, in the
/// lattice, the surface pressure coefficient per column, on one colour scale),
/// `heights_before.png` / `heights_after.png` and `side_view.png` (silhouettes of both).
pub fn write_design_files(dir: &Path, model: &VoxelModel, outcome: &RunOutcome) -> Result<()> {
    use crate::model::{heightmap, image, obj};
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let best = VoxelModel::from_heights(
        model.nx(),
        model.ny(),
        model.voxel_size(),
        outcome.best.heights.clone(),
    )?
    .with_name(format!("{}-optimised", model.name()))
    .with_editable(model.editable().to_vec())?;
    heightmap::save_png(&best, &dir.join("best_heights.png"))?;
    obj::save_obj(&best, &dir.join("best_model.obj"))?;
    let field = if outcome.report.solver == Solver::Lattice.name() {
        ColumnField::PressureCoefficient
    } else {
        ColumnField::Collisions
    };
    // One colour scale for both, so the two can be compared.
    let scale = field.scale(&[&outcome.heatmap_before, &outcome.heatmap_after]);
    for (name, which, heights, values) in [
        (
            "heatmap_before.png",
            "original",
            model.heights(),
            &outcome.heatmap_before,
        ),
        (
            "heatmap_after.png",
            "optimised",
            best.heights(),
            &outcome.heatmap_after,
        ),
    ] {
        plot_column_map(
            &dir.join(name),
            &format!("{} ({which}): {}", model.name(), field.label()),
            model,
            heights,
            field,
            values,
            scale,
        )?;
    }
    image::save_heights_png(model, &dir.join("heights_before.png"))?;
    image::save_heights_png(&best, &dir.join("heights_after.png"))?;
    super::figures::plot_side_view(
        &dir.join("side_view.png"),
        &format!("{}: side view, original and optimised", model.name()),
        model,
        &outcome.best.heights,
    )?;
    Ok(())
}

/// Writes `policy.safetensors` and `policy.onnx` (ML-Agents interface) to `dir`.
pub fn write_policy_files(dir: &Path, policy: &crate::rl::Policy) -> Result<()> {
    policy.save(&dir.join("policy.safetensors"))?;
    crate::onnx::write_policy_onnx(policy, &dir.join("policy.onnx"))
}
