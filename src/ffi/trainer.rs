//! `AeroTrainer`: PPO on design environments from C — train with a progress callback, take
//! the policy and the best design, checkpoint and resume.

use std::cell::UnsafeCell;
use std::ffi::{c_char, c_void};
use std::ptr;
use std::sync::atomic::{AtomicPtr, Ordering};

use crate::design::{trainer_preset, DesignConfig, DesignTrainer};
use crate::rl::{Activation, Schedule, TrainerConfig};

use super::in_use::InUse;
use super::model::with_model;
use super::{
    c_path, c_str, call, call_value, into_handle, required, write_buffer, AeroEnvDef, AeroMetrics,
    AeroModel, AeroPolicy, AeroStatus, Failure, AERO_ERROR_CANCELLED, AERO_ERROR_UNINITIALIZED,
};

const TRAINER_DEF_COOKIE: u32 = 0xAE50_7A1E;

/// Hidden-layer activation of the policy and value networks, one of the `AERO_ACTIVATION_*`
/// values.
pub type AeroActivation = u32;
/// `swish(x) = x · sigmoid(x)` (ML-Agents' default, the paper's).
pub const AERO_ACTIVATION_SWISH: AeroActivation = 0;
/// `tanh(x)`.
pub const AERO_ACTIVATION_TANH: AeroActivation = 1;

/// How a PPO hyperparameter changes over training, one of the `AERO_SCHEDULE_*` values.
pub type AeroSchedule = u32;
/// Linear decay to ML-Agents' floor at `max_steps`.
pub const AERO_SCHEDULE_LINEAR: AeroSchedule = 0;
/// Stays at its initial value.
pub const AERO_SCHEDULE_CONSTANT: AeroSchedule = 1;

fn activation_from_c(value: AeroActivation) -> Result<Activation, Failure> {
    match value {
        AERO_ACTIVATION_SWISH => Ok(Activation::Swish),
        AERO_ACTIVATION_TANH => Ok(Activation::Tanh),
        other => Err(Failure::invalid(format!(
            "activation {other} is not AERO_ACTIVATION_SWISH (0) or AERO_ACTIVATION_TANH (1)"
        ))),
    }
}

fn activation_to_c(value: Activation) -> AeroActivation {
    match value {
        Activation::Swish => AERO_ACTIVATION_SWISH,
        Activation::Tanh => AERO_ACTIVATION_TANH,
    }
}

fn schedule_from_c(value: AeroSchedule, field: &str) -> Result<Schedule, Failure> {
    match value {
        AERO_SCHEDULE_LINEAR => Ok(Schedule::Linear),
        AERO_SCHEDULE_CONSTANT => Ok(Schedule::Constant),
        other => Err(Failure::invalid(format!(
            "{field} {other} is not AERO_SCHEDULE_LINEAR (0) or AERO_SCHEDULE_CONSTANT (1)"
        ))),
    }
}

fn schedule_to_c(value: Schedule) -> AeroSchedule {
    match value {
        Schedule::Linear => AERO_SCHEDULE_LINEAR,
        Schedule::Constant => AERO_SCHEDULE_CONSTANT,
    }
}

/// PPO settings. Get one from `aero_trainer_def_default()` (the paper's Table I) or
/// `aero_trainer_def_preset()`, then change fields. Defaults below are Table I's.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct AeroTrainerDef {
    /// Samples per gradient step. Default 1024.
    pub batch_size: u32,
    /// Samples collected (all environments) per update. Default 10240.
    pub buffer_size: u32,
    /// Adam learning rate at the start. Default 3e-4.
    pub learning_rate: f64,
    /// Entropy bonus. Default 9e-3.
    pub beta: f64,
    /// PPO clip range of the probability ratio and the value change. Default 0.2.
    pub epsilon: f64,
    /// λ of generalised advantage estimation. Default 0.95.
    pub gae_lambda: f64,
    /// Discount. Default 0.99.
    pub gamma: f64,
    /// Passes over the buffer per update. Default 5.
    pub num_epoch: u32,
    /// Hidden layers. Default 2.
    pub num_layers: u32,
    /// Units per hidden layer. Default 128.
    pub hidden_units: u32,
    /// `AERO_ACTIVATION_SWISH` (default) or `AERO_ACTIVATION_TANH`.
    pub activation: AeroActivation,
    /// `AERO_SCHEDULE_LINEAR` (default; floor 1e-10) or `AERO_SCHEDULE_CONSTANT`.
    pub learning_rate_schedule: AeroSchedule,
    /// `AERO_SCHEDULE_CONSTANT` (default) or `AERO_SCHEDULE_LINEAR` (floor 1e-5).
    pub beta_schedule: AeroSchedule,
    /// `AERO_SCHEDULE_LINEAR` (default; floor 0.1) or `AERO_SCHEDULE_CONSTANT`.
    pub epsilon_schedule: AeroSchedule,
    /// Initial log standard deviation of the Gaussian actions. Default 0.
    pub initial_log_std: f64,
    /// Rewards are multiplied by this before learning (reported rewards are not). Default 1.
    pub reward_scale: f64,
    /// Steps after which a trajectory is cut and bootstrapped. Default 64.
    pub time_horizon: u32,
    /// Environment steps over which the linear schedules decay. Default 5000.
    pub max_steps: u64,
    /// Size of the LSTM memory `[h, c]` (an even number; hidden size is half of it), 0 = no
    /// memory. Default 0; the `paper` preset sets 256.
    pub memory_size: u32,
    /// Steps per training sequence of the recurrent policy (truncated backpropagation
    /// through time); used when `memory_size > 0`. Default 0; the `paper` preset sets 64.
    pub sequence_length: u32,
    /// Parallel design environments. Default 8.
    pub envs: u32,
    /// Seed of the policy initialisation and the sampling. Default 1.
    pub seed: u64,
    /// Set by `aero_trainer_def_default()`; checked by every function taking the def.
    pub internal_cookie: u32,
}

impl AeroTrainerDef {
    fn to_config(self) -> Result<(TrainerConfig, usize), Failure> {
        if self.internal_cookie != TRAINER_DEF_COOKIE {
            return Err(Failure::new(
                AERO_ERROR_UNINITIALIZED,
                "the AeroTrainerDef was not initialised by aero_trainer_def_default()",
            ));
        }
        let config = TrainerConfig {
            batch_size: self.batch_size as usize,
            buffer_size: self.buffer_size as usize,
            learning_rate: self.learning_rate,
            beta: self.beta,
            epsilon: self.epsilon,
            gae_lambda: self.gae_lambda,
            gamma: self.gamma,
            num_epoch: self.num_epoch as usize,
            num_layers: self.num_layers as usize,
            hidden_units: self.hidden_units as usize,
            time_horizon: self.time_horizon as usize,
            max_steps: self.max_steps,
            memory_size: self.memory_size as usize,
            sequence_length: self.sequence_length as usize,
            activation: activation_from_c(self.activation)?,
            learning_rate_schedule: schedule_from_c(
                self.learning_rate_schedule,
                "learning_rate_schedule",
            )?,
            beta_schedule: schedule_from_c(self.beta_schedule, "beta_schedule")?,
            epsilon_schedule: schedule_from_c(self.epsilon_schedule, "epsilon_schedule")?,
            initial_log_std: self.initial_log_std,
            reward_scale: self.reward_scale,
            ..TrainerConfig::default()
        };
        config.validate()?;
        Ok((config, self.envs as usize))
    }

    const EMPTY: AeroTrainerDef = AeroTrainerDef {
        batch_size: 0,
        buffer_size: 0,
        learning_rate: 0.0,
        beta: 0.0,
        epsilon: 0.0,
        gae_lambda: 0.0,
        gamma: 0.0,
        num_epoch: 0,
        num_layers: 0,
        hidden_units: 0,
        activation: 0,
        learning_rate_schedule: 0,
        beta_schedule: 0,
        epsilon_schedule: 0,
        initial_log_std: 0.0,
        reward_scale: 0.0,
        time_horizon: 0,
        max_steps: 0,
        memory_size: 0,
        sequence_length: 0,
        envs: 0,
        seed: 0,
        internal_cookie: 0,
    };

    /// The C form of `c`, with 8 environments and seed 1.
    fn from_config(c: &TrainerConfig) -> AeroTrainerDef {
        AeroTrainerDef {
            batch_size: c.batch_size as u32,
            buffer_size: c.buffer_size as u32,
            learning_rate: c.learning_rate,
            beta: c.beta,
            epsilon: c.epsilon,
            gae_lambda: c.gae_lambda,
            gamma: c.gamma,
            num_epoch: c.num_epoch as u32,
            num_layers: c.num_layers as u32,
            hidden_units: c.hidden_units as u32,
            activation: activation_to_c(c.activation),
            learning_rate_schedule: schedule_to_c(c.learning_rate_schedule),
            beta_schedule: schedule_to_c(c.beta_schedule),
            epsilon_schedule: schedule_to_c(c.epsilon_schedule),
            initial_log_std: c.initial_log_std,
            reward_scale: c.reward_scale,
            time_horizon: c.time_horizon as u32,
            max_steps: c.max_steps,
            memory_size: c.memory_size as u32,
            sequence_length: c.sequence_length as u32,
            envs: 8,
            seed: 1,
            internal_cookie: TRAINER_DEF_COOKIE,
        }
    }
}

/// The paper's Table I (batch 1024, buffer 10240, lr 3e-4, beta 9e-3, epsilon 0.2, lambda
/// 0.95, gamma 0.99, 5 epochs, 2 x 128 swish units, time horizon 64, max steps 5000), 8
/// environments, seed 1.
#[no_mangle]
pub extern "C" fn aero_trainer_def_default() -> AeroTrainerDef {
    call_value(AeroTrainerDef::EMPTY, || {
        AeroTrainerDef::from_config(&TrainerConfig::default())
    })
}

/// The design-task preset `name` for a run of `steps` environment steps (the linear schedules
/// end there), as `aero train` uses it: `"paper"` (Table I, with its LSTM memory of 256 and
/// sequences of 64 steps), `"tuned"` (the default of `aero train`: greedy credit, small
/// buffers, wide clip range; see BENCHMARKS.md) or `"lattice"` (`tuned` with buffers sized for
/// a few hundred lattice evaluations). Time horizon 64, 8 environments, seed 1.
///
/// @param name  NUL-terminated preset name (borrowed for the call).
/// @param steps environment steps of the planned run, >= 1.
/// @param out  receives the definition on success (untouched on failure).
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_INVALID_ARGUMENT` (unknown name,
///         `steps` 0).
///
/// @pre `name` must be NULL or a NUL-terminated UTF-8 string.
#[no_mangle]
pub unsafe extern "C" fn aero_trainer_def_preset(
    name: *const c_char,
    steps: u64,
    out: Option<&mut AeroTrainerDef>,
) -> AeroStatus {
    call("aero_trainer_def_preset", || {
        let out = required(out, "out")?;
        // SAFETY: NUL-terminated (header contract).
        let name = unsafe { c_str(name, "name") }?;
        if steps == 0 {
            return Err(Failure::invalid("steps must be at least 1"));
        }
        let horizon = crate::design::EnvConfig::default().time_horizon;
        let config = trainer_preset(name, steps, horizon)?;
        *out = AeroTrainerDef::from_config(&config);
        Ok(())
    })
}

/// Called after every PPO update: total environment steps so far, the mean reward per step of
/// the update, and the metrics of environment 0's current design. Return non-zero to stop.
pub type AeroProgressFn = Option<
    unsafe extern "C" fn(
        step: u64,
        mean_reward: f64,
        metrics: *const AeroMetrics,
        user: *mut c_void,
    ) -> i32,
>;

/// PPO over parallel design environments of one car. Use one trainer from one thread at a
/// time (it runs its environments on the library's worker threads). A call that finds the
/// trainer in use (from its own progress callback, or from another thread) returns
/// `AERO_ERROR_BUSY`; inside the callback the reading calls (`aero_trainer_policy`,
/// `aero_trainer_best_heights`, `aero_trainer_save_checkpoint`) work. Release it with
/// `aero_trainer_free`.
pub struct AeroTrainer {
    in_use: InUse,
    /// Reached only through `in_use`: exclusively while changing, shared while reading.
    state: UnsafeCell<DesignTrainer>,
    /// While `aero_trainer_train` runs the progress callback: the trainer as lent to it by
    /// the training loop (a shared borrow), which reads go through; NULL otherwise.
    lent: AtomicPtr<DesignTrainer>,
}

impl AeroTrainer {
    /// Runs `body` with the trainer for reading (`AERO_ERROR_BUSY` while a change runs).
    fn read<R>(&self, body: impl FnOnce(&DesignTrainer) -> R) -> Result<R, Failure> {
        let _reading = self.in_use.read("trainer")?;
        let lent = self.lent.load(Ordering::Acquire);
        // The read hold excludes every changing access until it is dropped. Inside a progress
        // callback the training loop holds the trainer, and `lent` is the shared borrow it
        // passed to the callback, valid until the callback returns.
        let trainer = if lent.is_null() {
            // SAFETY: no callback is running, so the read hold alone guards the trainer.
            unsafe { &*self.state.get() }
        } else {
            // SAFETY: `lent` is the training loop's live shared borrow (above).
            unsafe { &*lent }
        };
        Ok(body(trainer))
    }

    /// Runs `body` with the trainer for changing (`AERO_ERROR_BUSY` while any call is inside).
    fn change<R>(&self, body: impl FnOnce(&mut DesignTrainer) -> R) -> Result<R, Failure> {
        let changing = self.in_use.change("trainer")?;
        // SAFETY: the change hold excludes every other access until it is released.
        let result = body(unsafe { &mut *self.state.get() });
        changing.finish();
        Ok(result)
    }
}

/// A trainer handle from C, or `AERO_ERROR_NULL_POINTER`.
///
/// @pre `t` must be NULL or a live handle from `aero_trainer_new`.
unsafe fn trainer_ref<'a>(t: *const AeroTrainer) -> Result<&'a AeroTrainer, Failure> {
    // SAFETY: forwarded contract.
    unsafe { t.as_ref() }.ok_or_else(|| Failure::null("t"))
}

/// Creates a trainer: `def->envs` design environments of the car, a fresh policy.
///
/// @param m       the car (borrowed: the trainer copies what it needs; `m` may be freed after).
/// @param env_def the design environment of every trainer environment, from
///                `aero_env_def_default()`; `env_def->seed_salt` salts their tunnel seeds.
/// @param def     PPO settings from `aero_trainer_def_default()` or `aero_trainer_def_preset()`.
/// @param out     receives the new trainer (owned by the caller: release it with
///                `aero_trainer_free`); untouched on failure.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_UNINITIALIZED`,
///         `AERO_ERROR_INVALID_ARGUMENT`, `AERO_ERROR_NUMERICAL` (the first evaluation).
#[no_mangle]
pub extern "C" fn aero_trainer_new(
    m: *const AeroModel,
    env_def: Option<&AeroEnvDef>,
    def: Option<&AeroTrainerDef>,
    out: Option<&mut *mut AeroTrainer>,
) -> AeroStatus {
    call("aero_trainer_new", || {
        let env_def = *required(env_def, "env_def")?;
        let def = *required(def, "def")?;
        let out = required(out, "out")?;
        let trainer = with_model(m, "m", |model| {
            let design: DesignConfig = env_def.to_design_config()?;
            let (config, envs) = def.to_config()?;
            Ok(DesignTrainer::new(
                model,
                &design,
                config,
                envs,
                env_def.seed_salt,
                def.seed,
            )?)
        })?;
        into_handle(
            out,
            AeroTrainer {
                in_use: InUse::default(),
                state: UnsafeCell::new(trainer),
                lent: AtomicPtr::new(ptr::null_mut()),
            },
        );
        Ok(())
    })
}

/// Trains for `steps` more environment steps (the last update may overshoot by less than one
/// buffer), calling `progress` (may be NULL) after every update.
///
/// @param t        the trainer.
/// @param steps    environment steps to add (all environments together).
/// @param progress called on this thread after every update; non-zero stops training.
/// @param user     passed to `progress` unchanged.
///
/// Inside `progress` the trainer may be read (`aero_trainer_policy`,
/// `aero_trainer_best_heights`, `aero_trainer_save_checkpoint`); a call that would change it
/// (`aero_trainer_train`, `aero_trainer_load_checkpoint`) returns `AERO_ERROR_BUSY`, and
/// `aero_trainer_free` is carried out when this call returns (which is then
/// `AERO_ERROR_CANCELLED`; do not use the handle again).
///
/// @return `AERO_OK`; `AERO_ERROR_CANCELLED` when the callback returned non-zero (training
///         stopped cleanly after that update: the trainer stays usable and can be saved) or
///         freed the trainer; `AERO_ERROR_BUSY` (the trainer is in use by another call);
///         `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_NUMERICAL`.
///
/// @pre `t` must be NULL or a live trainer; `progress`, when not NULL, must be safe to call with
///      `user` on this thread.
#[no_mangle]
pub unsafe extern "C" fn aero_trainer_train(
    t: *mut AeroTrainer,
    steps: u64,
    progress: AeroProgressFn,
    user: *mut c_void,
) -> AeroStatus {
    call("aero_trainer_train", || {
        // SAFETY: NULL or live (header contract).
        let handle = unsafe { trainer_ref(t) }?;
        let mut changing = handle.in_use.change("trainer")?;
        // SAFETY: the change hold excludes every other access; reads from the callback go
        // through the shared borrow the loop lends it (`lent`), never through `state`.
        let trainer = unsafe { &mut *handle.state.get() };
        let mut stopped_at = None;
        let result = trainer.train(steps, &mut |trainer, stats| {
            let Some(callback) = progress else {
                return true;
            };
            let metrics = AeroMetrics::from(trainer.metrics());
            handle
                .lent
                .store(ptr::from_ref(trainer).cast_mut(), Ordering::Release);
            // SAFETY: the caller vouches for the callback and its user pointer.
            let stop = changing.during_callback(|| unsafe {
                callback(stats.env_steps, stats.mean_reward, &metrics, user)
            });
            handle.lent.store(ptr::null_mut(), Ordering::Release);
            let go_on = stop == 0 && !changing.free_requested();
            if !go_on {
                stopped_at = Some(stats.env_steps);
            }
            go_on
        });
        let result = match (result, stopped_at) {
            (Err(e), _) => Err(Failure::from(e)),
            (Ok(_), None) => Ok(()),
            (Ok(_), Some(_)) if changing.free_requested() => Err(Failure::new(
                AERO_ERROR_CANCELLED,
                "the trainer was freed by the progress callback; training stopped",
            )),
            (Ok(_), Some(step)) => Err(Failure::new(
                AERO_ERROR_CANCELLED,
                format!("training stopped by the progress callback after {step} steps"),
            )),
        };
        if changing.finish() {
            // SAFETY: a free was requested while this call held the trainer; nothing refers
            // to it any more, and `t` came from Box::into_raw in aero_trainer_new.
            drop(unsafe { Box::from_raw(t) });
        }
        result
    })
}

/// A snapshot of the current policy as a new `AeroPolicy` (deterministic inference, save,
/// ONNX export); free it with `aero_policy_free`. Allowed inside the progress callback.
///
/// @param t   the trainer.
/// @param out receives the new policy (owned by the caller); untouched on failure.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`.
#[no_mangle]
pub extern "C" fn aero_trainer_policy(
    t: Option<&AeroTrainer>,
    out: Option<&mut *mut AeroPolicy>,
) -> AeroStatus {
    call("aero_trainer_policy", || {
        let handle = required(t, "t")?;
        let out = required(out, "out")?;
        let policy = handle.read(|s| AeroPolicy::from_policy(s.policy()))??;
        into_handle(out, policy);
        Ok(())
    })
}

/// Copies the best design seen so far (by the objective, under common random numbers) as
/// column heights (m, `[ny][nx]`); the original heights before any step.
///
/// Allowed inside the progress callback.
///
/// @param t   the trainer.
/// @param out `len` floats, at least `nx * ny`.
/// @param len length of `out` in floats.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_BUFFER_TOO_SMALL`.
///
/// @pre `out` must be NULL or valid for writing `len` floats.
#[no_mangle]
pub unsafe extern "C" fn aero_trainer_best_heights(
    t: Option<&AeroTrainer>,
    out: *mut f32,
    len: usize,
) -> AeroStatus {
    call("aero_trainer_best_heights", || {
        let handle = required(t, "t")?;
        handle.read(|s| {
            // SAFETY: `out` is valid for `len` floats (header contract).
            unsafe { write_buffer(out, len, "out", s.best_heights()) }
        })?
    })
}

/// Writes a checkpoint (weights, optimiser, normaliser, random state, environments) to
/// `path` atomically; loading it continues training exactly. Allowed inside the progress
/// callback.
///
/// @param t    the trainer.
/// @param path NUL-terminated UTF-8 file path (borrowed); an existing regular file is replaced,
///             anything else at the path is refused.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_IO`.
///
/// @pre `path` must be NULL or a NUL-terminated UTF-8 string.
#[no_mangle]
pub unsafe extern "C" fn aero_trainer_save_checkpoint(
    t: Option<&AeroTrainer>,
    path: *const c_char,
) -> AeroStatus {
    call("aero_trainer_save_checkpoint", || {
        let handle = required(t, "t")?;
        // SAFETY: NUL-terminated (header contract).
        let path = unsafe { c_path(path, "path") }?;
        Ok(handle.read(|s| s.save_checkpoint(&path))??)
    })
}

/// Restores a checkpoint written by `aero_trainer_save_checkpoint` for the same car and
/// settings: policy, optimiser, normaliser, random streams and every environment (its best
/// design included), so training continues exactly as the saved trainer would have.
///
/// @param t    the trainer.
/// @param path NUL-terminated UTF-8 file path (borrowed).
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_IO`, `AERO_ERROR_FORMAT`,
///         `AERO_ERROR_INVALID_ARGUMENT` (a checkpoint of different sizes), `AERO_ERROR_BUSY`
///         (called from the progress callback or while another thread uses the trainer).
///
/// @pre `path` must be NULL or a NUL-terminated UTF-8 string.
#[no_mangle]
pub unsafe extern "C" fn aero_trainer_load_checkpoint(
    t: Option<&AeroTrainer>,
    path: *const c_char,
) -> AeroStatus {
    call("aero_trainer_load_checkpoint", || {
        let handle = required(t, "t")?;
        // SAFETY: NUL-terminated (header contract).
        let path = unsafe { c_path(path, "path") }?;
        Ok(handle.change(|s| s.load_checkpoint(&path))??)
    })
}

/// Releases a trainer; NULL is a no-op. Called while a call on the trainer is running (from
/// its progress callback), the release happens when that call returns.
///
/// @param t the trainer (NULL or from `aero_trainer_new`); invalid afterwards.
///
/// @pre `t` must be NULL or a live trainer, not used again after this call.
#[no_mangle]
pub unsafe extern "C" fn aero_trainer_free(t: *mut AeroTrainer) {
    call_value((), || {
        // SAFETY: NULL or live (header contract).
        let Some(handle) = (unsafe { t.as_ref() }) else {
            return;
        };
        if handle.in_use.request_free() {
            // SAFETY: no call holds the trainer; `t` came from Box::into_raw.
            drop(unsafe { Box::from_raw(t) });
        }
    });
}
