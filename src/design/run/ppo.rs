//! PPO design runs: the checkpointed driver around [`DesignTrainer`] that `aero train` uses,
//! with curves from finished episodes and exact resume.

use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::finish::finish;
use super::{Progress, RunOutcome, RunSpec, CHECKPOINT_PERIOD};
use crate::design::env::EpisodeSummary;
use crate::design::manifest;
use crate::design::objective::Ratios;
use crate::design::preset::PpoSettings;
use crate::design::search::CurvePoint;
use crate::design::training::DesignTrainer;
use crate::model::VoxelModel;
use crate::tunnel::Metrics;
use crate::{Error, Result};

/// Roles of the checkpoint's parts (see [`manifest`]).
const TRAINER_PART: &str = "trainer";
const STATE_PART: &str = "ppo";

/// What the PPO driver keeps next to the trainer checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct PpoState {
    steps: u64,
    seed: u64,
    seconds: f64,
    curve: Vec<CurvePoint>,
    evaluations_before: u64,
    /// Environment steps of the trainer this state belongs to (checked on resume).
    #[serde(default)]
    env_steps: u64,
}

/// Writes the trainer checkpoint and the driver state as one unit (a manifest renamed into
/// place last).
fn save(spec: &RunSpec, trainer: &DesignTrainer, state: &PpoState) -> Result<()> {
    if let Some(dir) = &spec.checkpoint_dir {
        let state = PpoState {
            env_steps: trainer.env_steps(),
            ..state.clone()
        };
        let text = serde_json::to_string(&state).map_err(|e| Error::invalid(e.to_string()))?;
        let ckpt = trainer.checkpoint_bytes()?;
        manifest::save(
            dir,
            trainer.updates(),
            &[
                (TRAINER_PART, "ckpt", &ckpt),
                (STATE_PART, "json", text.as_bytes()),
            ],
        )?;
    }
    Ok(())
}

/// Restores `trainer` and returns the driver state from the checkpoint in `dir`.
fn load(dir: &Path, trainer: &mut DesignTrainer, spec: &RunSpec) -> Result<PpoState> {
    let loaded = manifest::load(dir)?;
    let (json, text) = loaded.part(dir, STATE_PART)?;
    let saved: PpoState =
        serde_json::from_slice(text).map_err(|e| Error::format(json, e.to_string()))?;
    if saved.steps != spec.steps || saved.seed != spec.seed {
        return Err(Error::invalid(format!(
            "{}: checkpoint is of a run with {} steps and seed {}, not {} steps and seed {}",
            json.display(),
            saved.steps,
            saved.seed,
            spec.steps,
            spec.seed
        )));
    }
    let (ckpt, bytes) = loaded.part(dir, TRAINER_PART)?;
    trainer.load_checkpoint_bytes(ckpt, bytes.clone())?;
    if trainer.updates() != loaded.update || trainer.env_steps() != saved.env_steps {
        return Err(Error::format(
            ckpt,
            format!(
                "trainer at update {} ({} steps) but the manifest and driver state say update {} ({} steps)",
                trainer.updates(),
                trainer.env_steps(),
                loaded.update,
                saved.env_steps
            ),
        ));
    }
    Ok(saved)
}

/// Mean of the episodes that finished in the last update (None when none did).
fn curve_point(trainer: &DesignTrainer) -> Option<CurvePoint> {
    let done = trainer.finished_episodes();
    if done.is_empty() {
        return None;
    }
    let n = done.len() as f64;
    let mean = |f: &dyn Fn(&EpisodeSummary) -> f64| done.iter().map(f).sum::<f64>() / n;
    Some(CurvePoint {
        step: trainer.env_steps(),
        improvement: mean(&|e| e.improvement),
        best_improvement: trainer.best().map_or(f64::NAN, |b| b.improvement),
        ratios: Ratios {
            drag: mean(&|e| e.ratios.drag),
            kinetic_energy: mean(&|e| e.ratios.kinetic_energy),
            collision_count: mean(&|e| e.ratios.collision_count),
            heightmap_sum: mean(&|e| e.ratios.heightmap_sum),
        },
        metrics: Metrics {
            drag_force: mean(&|e| e.metrics.drag_force),
            kinetic_energy: mean(&|e| e.metrics.kinetic_energy),
            collision_count: mean(&|e| e.metrics.collision_count),
            heightmap_sum: mean(&|e| e.metrics.heightmap_sum),
            ..Metrics::default()
        },
    })
}

/// A trainer over `settings.envs` design environments of `model`.
pub fn design_trainer(
    model: &VoxelModel,
    spec: &RunSpec,
    settings: &PpoSettings,
) -> Result<DesignTrainer> {
    let trainer_config = settings.trainer_config(spec.steps, spec.config.env.time_horizon)?;
    DesignTrainer::new(
        model,
        &spec.config,
        trainer_config,
        settings.envs,
        spec.seed,
        spec.seed,
    )
}

/// Trains PPO on `model` for `spec.steps` environment steps, re-measures the best design on
/// held-out seeds and returns the outcome with the policy. `observer` sees a curve point after
/// every update that finished an episode; returning false saves a checkpoint and returns
/// `Err(Cancelled)`; `spec.resume` continues from that checkpoint exactly.
pub(super) fn run_ppo_design(
    model: &VoxelModel,
    spec: &RunSpec,
    observer: &mut dyn FnMut(&Progress) -> bool,
) -> Result<RunOutcome> {
    spec.config.validate()?;
    let mut trainer = design_trainer(model, spec, &spec.config.ppo)?;
    let mut state = PpoState {
        steps: spec.steps,
        seed: spec.seed,
        seconds: 0.0,
        curve: Vec::new(),
        evaluations_before: 0,
        env_steps: 0,
    };
    if spec.resume {
        let dir = spec
            .checkpoint_dir
            .as_ref()
            .ok_or_else(|| Error::invalid("--resume needs a checkpoint folder"))?;
        state = load(dir, &mut trainer, spec)?;
    } else {
        // The first checkpoint right after setup: a run killed before its first periodic
        // checkpoint still resumes.
        save(spec, &trainer, &state)?;
    }
    // Environments restored from a checkpoint count their evaluations afresh.
    let evaluations_at_start = trainer.evaluations();
    let started = Instant::now();
    let seconds_before = state.seconds;
    let mut last_save = Instant::now();
    let mut failure = None;
    let remaining = spec.steps.saturating_sub(trainer.env_steps());
    let completed = trainer.train(remaining, &mut |trainer, _stats| {
        let mut keep_going = true;
        if let Some(point) = curve_point(trainer) {
            state.curve.push(point);
            keep_going = observer(&Progress {
                done: trainer.env_steps().min(spec.steps),
                total: spec.steps,
                point,
                best: trainer.best().map(|b| b.ratios),
            });
        }
        if !keep_going || last_save.elapsed() >= CHECKPOINT_PERIOD {
            last_save = Instant::now();
            let snapshot = PpoState {
                seconds: seconds_before + started.elapsed().as_secs_f64(),
                evaluations_before: state.evaluations_before + trainer.evaluations()
                    - evaluations_at_start,
                ..state.clone()
            };
            if let Err(e) = save(spec, trainer, &snapshot) {
                failure = Some(e);
                return false;
            }
        }
        keep_going
    })?;
    if let Some(e) = failure {
        return Err(e);
    }
    if !completed {
        return Err(Error::Cancelled(format!(
            "PPO stopped after {} of {} steps; checkpoint saved, continue with --resume",
            trainer.env_steps(),
            spec.steps
        )));
    }
    let total_evaluations = state.evaluations_before + trainer.evaluations() - evaluations_at_start;
    state.seconds = seconds_before + started.elapsed().as_secs_f64();
    state.evaluations_before = total_evaluations;
    save(spec, &trainer, &state)?;
    let mut outcome = finish(
        model,
        spec,
        &trainer.candidates(),
        state.curve,
        trainer.env_steps(),
        total_evaluations,
        state.seconds,
        true,
    )?;
    outcome.policy = Some(trainer.policy());
    Ok(outcome)
}
