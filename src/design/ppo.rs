//! PPO on the design environment: trainer presets, parallel environments, curves from finished
//! episodes, best-design tracking and exact checkpoint resume.

use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::env::{BestDesign, DesignEnv};
use super::manifest;
use super::objective::Ratios;
use super::run::{finish, Method, Progress, RunOutcome, RunSpec, CHECKPOINT_PERIOD};
use super::search::{keep_top, CurvePoint, TOP_KEPT};
use crate::model::VoxelModel;
use crate::rl::{Trainer, TrainerConfig};
use crate::tunnel::Metrics;
use crate::{Error, Result};

/// Names accepted by [`trainer_preset`].
pub const PPO_PRESETS: [&str; 3] = ["paper", "tuned", "lattice"];

/// PPO settings of a design run (`[ppo]` in the TOML config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoSettings {
    /// Trainer preset: `paper` (Table I) or `tuned`. Default `tuned`.
    pub preset: String,
    /// Parallel environments (each step of each is one tunnel evaluation). Default 8.
    pub envs: usize,
    /// Full trainer configuration; replaces the preset when given (`[ppo.trainer]`).
    pub trainer: Option<TrainerConfig>,
}

impl Default for PpoSettings {
    fn default() -> Self {
        PpoSettings {
            preset: "tuned".to_string(),
            envs: 8,
            trainer: None,
        }
    }
}

impl PpoSettings {
    /// Checks the preset name, the environment count and an explicit trainer configuration.
    pub fn validate(&self) -> Result<()> {
        self.trainer_config(1, 64).map(|_| ())
    }

    /// The trainer configuration for a run of `steps` environment steps with episodes of
    /// `time_horizon` steps.
    pub fn trainer_config(&self, steps: u64, time_horizon: usize) -> Result<TrainerConfig> {
        if self.envs == 0 || self.envs > 256 {
            return Err(Error::invalid(format!(
                "ppo.envs must be within 1..256, got {}",
                self.envs
            )));
        }
        let config = match &self.trainer {
            Some(c) => c.clone(),
            None => trainer_preset(&self.preset, steps, time_horizon)?,
        };
        config.validate()?;
        Ok(config)
    }
}

/// A trainer preset for the design task. Both set the trajectory horizon to the episode
/// length and let the linear schedules span the whole run (`max_steps = steps`).
/// - `paper`: the paper's Table I (batch 1024, buffer 10240, lr 3e-4, beta 9e-3, epsilon 0.2,
///   λ 0.95, 5 epochs, 2 × 128 units, γ 0.99, memory 256 with sequences of 64 steps).
/// - `tuned`: greedy credit and many small updates (measured in BENCHMARKS.md): γ = 0 and
///   λ = 0, because an edit persists and its reward `Φ(s_t) − Φ(s_{t−1})` is already its whole
///   marginal effect, so discounted returns only add the noise of later edits; buffer 512,
///   batch 128, 8 epochs, lr 1e-3, constant ε = 0.5 (with 128 action dimensions the joint
///   probability ratio leaves ε = 0.2 on most samples and slows learning), beta 1e-3,
///   2 × 64 tanh units, initial log-std −0.5, rewards × 10, no memory.
/// - `lattice`: `tuned` for budgets of a few hundred evaluations: buffers of about 64 steps
///   (sized to divide the run), batches of half a buffer, so every ~64 evaluations make an
///   update.
pub fn trainer_preset(name: &str, steps: u64, time_horizon: usize) -> Result<TrainerConfig> {
    let paper = TrainerConfig {
        time_horizon,
        max_steps: steps.max(1),
        ..TrainerConfig::preset("paper")?
    };
    let key = name.trim().to_ascii_lowercase();
    if key == "lattice" {
        // Buffers of about 64 steps that divide the run evenly, so that the last update does
        // not overshoot the evaluation budget by most of a buffer.
        let steps = steps.max(1) as usize;
        let buffer = steps.div_ceil(steps.div_ceil(64));
        return Ok(TrainerConfig {
            batch_size: buffer.div_ceil(2),
            buffer_size: buffer,
            ..trainer_preset("tuned", steps as u64, time_horizon)?
        });
    }
    match key.as_str() {
        "paper" => Ok(paper),
        "tuned" => Ok(TrainerConfig {
            batch_size: 128,
            buffer_size: 512,
            learning_rate: 1e-3,
            epsilon: 0.5,
            epsilon_schedule: crate::rl::Schedule::Constant,
            gamma: 0.0,
            lambd: 0.0,
            beta: 1e-3,
            num_epoch: 8,
            hidden_units: 64,
            activation: crate::rl::Activation::Tanh,
            initial_log_std: -0.5,
            reward_scale: 10.0,
            memory_size: 0,
            sequence_length: 0,
            ..paper
        }),
        other => Err(Error::invalid(format!(
            "unknown PPO preset {other:?}; expected one of {}",
            PPO_PRESETS.join(", ")
        ))),
    }
}

/// Roles of the checkpoint's parts (see [`super::manifest`]).
const TRAINER_PART: &str = "trainer";
const STATE_PART: &str = "ppo";

/// What the PPO driver keeps next to the trainer checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct PpoState {
    steps: u64,
    seed: u64,
    seconds: f64,
    curve: Vec<CurvePoint>,
    best: Option<BestDesign>,
    evaluations_before: u64,
    /// Environment steps of the trainer this state belongs to (checked on resume).
    #[serde(default)]
    env_steps: u64,
}

/// Writes the trainer checkpoint and the driver state as one unit (a manifest renamed into
/// place last).
fn save(spec: &RunSpec, trainer: &Trainer<DesignEnv>, state: &PpoState) -> Result<()> {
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
fn load(dir: &Path, trainer: &mut Trainer<DesignEnv>, spec: &RunSpec) -> Result<PpoState> {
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

fn evaluations(trainer: &Trainer<DesignEnv>) -> u64 {
    trainer.envs().iter().map(|e| e.evaluations()).sum()
}

fn best_of(trainer: &Trainer<DesignEnv>, best: &mut Option<BestDesign>) {
    for env in trainer.envs() {
        if let Some(b) = env.best() {
            BestDesign::keep_better(best, b);
        }
    }
}

/// Mean of the finished episodes' final designs since the last call.
fn curve_point(trainer: &mut Trainer<DesignEnv>, best: &Option<BestDesign>) -> Option<CurvePoint> {
    let step = trainer.env_steps();
    let done: Vec<_> = trainer
        .envs_mut()
        .iter_mut()
        .flat_map(|e| e.drain_completed())
        .collect();
    if done.is_empty() {
        return None;
    }
    let n = done.len() as f64;
    let mean = |f: &dyn Fn(&super::env::EpisodeSummary) -> f64| done.iter().map(f).sum::<f64>() / n;
    Some(CurvePoint {
        step,
        improvement: mean(&|e| e.improvement),
        best_improvement: best.as_ref().map_or(f64::NAN, |b| b.improvement),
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
) -> Result<Trainer<DesignEnv>> {
    let trainer_config = settings.trainer_config(spec.steps, spec.config.env.time_horizon)?;
    let first = DesignEnv::new(model, &spec.config, spec.seed)?;
    // One lattice reference run serves every environment.
    let mut envs = Vec::with_capacity(settings.envs);
    for _ in 1..settings.envs {
        envs.push(first.sharing(spec.seed));
    }
    envs.insert(0, first);
    Trainer::new(trainer_config, envs, spec.seed)
}

/// Trains PPO on `model` for `spec.steps` environment steps, re-measures the best design on
/// held-out seeds and returns the outcome with the policy. `observer` sees a curve point after
/// every update that finished an episode; returning false saves a checkpoint and returns
/// `Err(Cancelled)`; `spec.resume` continues from that checkpoint exactly.
pub fn run_ppo_design(
    model: &VoxelModel,
    spec: &RunSpec,
    observer: &mut dyn FnMut(&Progress) -> bool,
) -> Result<RunOutcome> {
    if spec.method != Method::Ppo {
        return Err(Error::invalid("run_ppo_design needs method ppo"));
    }
    spec.config.validate()?;
    let settings = &spec.config.ppo;
    let mut trainer = design_trainer(model, spec, settings)?;
    let mut state = PpoState {
        steps: spec.steps,
        seed: spec.seed,
        seconds: 0.0,
        curve: Vec::new(),
        best: None,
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
    let evaluations_at_start = evaluations(&trainer);
    let started = Instant::now();
    let seconds_before = state.seconds;
    let mut last_save = Instant::now();
    while trainer.env_steps() < spec.steps {
        trainer.update_once()?;
        best_of(&trainer, &mut state.best);
        let mut keep_going = true;
        if let Some(point) = curve_point(&mut trainer, &state.best) {
            state.curve.push(point);
            keep_going = observer(&Progress {
                done: trainer.env_steps().min(spec.steps),
                total: spec.steps,
                point,
                best: state.best.as_ref().map(|b| b.ratios),
            });
        }
        let evaluations_now =
            state.evaluations_before + evaluations(&trainer) - evaluations_at_start;
        if !keep_going || last_save.elapsed() >= CHECKPOINT_PERIOD {
            last_save = Instant::now();
            let snapshot = PpoState {
                seconds: seconds_before + started.elapsed().as_secs_f64(),
                evaluations_before: evaluations_now,
                ..state.clone()
            };
            save(spec, &trainer, &snapshot)?;
        }
        if !keep_going {
            return Err(Error::Cancelled(format!(
                "PPO stopped after {} of {} steps; checkpoint saved, continue with --resume",
                trainer.env_steps(),
                spec.steps
            )));
        }
    }
    let total_evaluations = state.evaluations_before + evaluations(&trainer) - evaluations_at_start;
    state.seconds = seconds_before + started.elapsed().as_secs_f64();
    state.evaluations_before = total_evaluations;
    save(spec, &trainer, &state)?;
    let policy = trainer.policy();
    // Every environment's best is a candidate (distinct, best first).
    let mut candidates = Vec::new();
    for b in trainer
        .envs()
        .iter()
        .filter_map(|e| e.best())
        .chain(&state.best)
    {
        keep_top(&mut candidates, b, TOP_KEPT);
    }
    let mut outcome = finish(
        model,
        spec,
        &candidates,
        state.curve,
        trainer.env_steps(),
        total_evaluations,
        state.seconds,
        true,
    )?;
    outcome.policy = Some(policy);
    Ok(outcome)
}
