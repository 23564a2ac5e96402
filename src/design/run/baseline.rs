//! The ask/tell searches (CMA-ES, random search) as design runs: the built-in measurement,
//! checkpoints of the metrics told (right after setup, then every
//! [`CHECKPOINT_PERIOD`]) and an exact resume by replaying them.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::finish::finish;
use super::{Method, Progress, RunOutcome, RunSpec, CHECKPOINT_PERIOD};
use crate::design::env::BestDesign;
use crate::design::manifest;
use crate::design::search::{drive_search, Search, SearchResult, CMAES_SIGMA};
use crate::model::VoxelModel;
use crate::{Error, Result};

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

/// Role of the baseline's run part: the JSON above (see [`manifest`]).
const SEARCH_PART: &str = "search";

/// Role of the baseline's search state: the metrics told so far ([`Search::state_bytes`]),
/// which a resume replays so that it continues exactly where the run stood.
const TOLD_PART: &str = "told";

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

/// The search of `spec`: a new one, or one continuing `fresh`'s result, with the CMA-ES step
/// size `sigma`.
fn new_search(
    model: &VoxelModel,
    spec: &RunSpec,
    fresh: Option<SearchResult>,
    sigma: f64,
) -> Result<Search> {
    Search::continuing(
        model,
        &spec.config,
        spec.method,
        spec.budget(),
        spec.seed,
        fresh,
        sigma,
    )
}

/// Smallest budget (tunnel evaluations) in which a fresh search of `spec` measures any
/// design: the original and one batch.
pub(super) fn smallest_budget(model: &VoxelModel, spec: &RunSpec) -> Result<u64> {
    new_search(model, spec, None, CMAES_SIGMA)?.smallest_budget()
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
pub(super) fn run_search(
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

/// Runs the ask/tell search of `spec.method` on `model` with checkpoints and re-measures its
/// best design. `observer` sees every curve point; returning false stops the run (checkpoint
/// saved, `Err(Cancelled)`).
pub(super) fn run_search_design(
    model: &VoxelModel,
    spec: &RunSpec,
    observer: &mut dyn FnMut(&Progress) -> bool,
) -> Result<RunOutcome> {
    spec.config.validate()?;
    let (result, seconds) = run_search(model, spec, None, CMAES_SIGMA, observer)?;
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

/// A search's candidates for [`crate::design::select`], best first (its best alone for results saved before
/// the top designs were kept).
pub(super) fn candidates_of(result: &SearchResult) -> Vec<BestDesign> {
    if result.top.is_empty() {
        result.best.iter().cloned().collect()
    } else {
        result.top.clone()
    }
}
