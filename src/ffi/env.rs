//! `AeroEnv`: the design environment from C, for hosts that run their own
//! agent: reset, step with control-grid actions, read the heights.

use crate::design::{DesignConfig, DesignEnv, EnvConfig, Objective};
use crate::rl::Env;

use super::in_use::{handle_ref, Guarded};
use super::model::with_model;
use super::{
    call, call_value, input_slice, into_handle, required, write_buffer, AeroMetrics, AeroModel,
    AeroStatus, AeroTunnelDef, Failure, AERO_ERROR_UNINITIALIZED,
};

const ENV_DEF_COOKIE: u32 = 0xAE50_E1D5;

/// Configuration of a design environment. Get one from `aero_env_def_default()`, then change
/// fields. Heights are in voxels; weights are dimensionless.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct AeroEnvDef {
    /// Control cells along the car (x). Default 16.
    pub grid_x: u32,
    /// Control cells across the car (y). Default 8.
    pub grid_y: u32,
    /// Largest change of a cell per step, voxels. Default 1.
    pub max_step: f32,
    /// Deepest cut below the original height, voxels. Default 4.
    pub max_cut: f32,
    /// Highest addition above the original height, voxels. Default 4.
    pub max_add: f32,
    /// Steps per episode. Default 64.
    pub time_horizon: u32,
    /// Weight of the outgoing air's kinetic energy. Default 1.
    pub w_ke: f64,
    /// Weight of the drag force. Default 1.
    pub w_df: f64,
    /// Weight of the voxel collision count. Default 1.
    pub w_vcc: f64,
    /// Weight of the height-sum penalty |H_s/H_s0 - 1|. Default 2.
    pub w_h: f64,
    /// Tunnel of every evaluation (its seed is replaced per episode). Default: 16384
    /// particles, 2 bursts, otherwise `aero_tunnel_def_default()`.
    pub tunnel: AeroTunnelDef,
    /// Separates the tunnel seeds of different runs. Default 0.
    pub seed_salt: u64,
    /// Set by `aero_env_def_default()`; checked by every function taking the def.
    pub internal_cookie: u32,
}

impl AeroEnvDef {
    /// The library's design configuration, checked.
    pub(crate) fn to_design_config(self) -> Result<DesignConfig, Failure> {
        if self.internal_cookie != ENV_DEF_COOKIE {
            return Err(Failure::new(
                AERO_ERROR_UNINITIALIZED,
                "the AeroEnvDef was not initialised by aero_env_def_default()",
            ));
        }
        let config = DesignConfig {
            env: EnvConfig {
                grid_x: self.grid_x as usize,
                grid_y: self.grid_y as usize,
                max_step: self.max_step,
                max_cut: self.max_cut,
                max_add: self.max_add,
                time_horizon: self.time_horizon as usize,
            },
            objective: Objective {
                w_ke: self.w_ke,
                w_df: self.w_df,
                w_vcc: self.w_vcc,
                w_h: self.w_h,
                w_tv: 0.0,
            },
            tunnel: self.tunnel.to_tunnel_def()?,
            ..DesignConfig::default()
        };
        config.env.validate()?;
        config.objective.validate()?;
        Ok(config)
    }
}

/// The default design environment: 16 x 8 control grid, steps of 1 voxel within -4..+4
/// voxels, 64 steps per episode, objective ke+df+vcc with height weight 2, and a tunnel of
/// 16384 particles x 2 bursts.
///
/// @return the definition by value (the caller owns the copy); change fields, then pass it to
///         `aero_env_new` or `aero_trainer_new`.
///
/// Threads: safe from any thread.
#[no_mangle]
pub extern "C" fn aero_env_def_default() -> AeroEnvDef {
    call_value(
        AeroEnvDef {
            grid_x: 0,
            grid_y: 0,
            max_step: 0.0,
            max_cut: 0.0,
            max_add: 0.0,
            time_horizon: 0,
            w_ke: 0.0,
            w_df: 0.0,
            w_vcc: 0.0,
            w_h: 0.0,
            tunnel: super::def::aero_tunnel_def_default(),
            seed_salt: 0,
            internal_cookie: 0,
        },
        || {
            let c = DesignConfig::default();
            let mut tunnel = super::def::aero_tunnel_def_default();
            tunnel.particles = c.tunnel.particles;
            tunnel.bursts = c.tunnel.bursts;
            AeroEnvDef {
                grid_x: c.env.grid_x as u32,
                grid_y: c.env.grid_y as u32,
                max_step: c.env.max_step,
                max_cut: c.env.max_cut,
                max_add: c.env.max_add,
                time_horizon: c.env.time_horizon as u32,
                w_ke: c.objective.w_ke,
                w_df: c.objective.w_df,
                w_vcc: c.objective.w_vcc,
                w_h: c.objective.w_h,
                tunnel,
                seed_salt: 0,
                internal_cookie: ENV_DEF_COOKIE,
            }
        },
    )
}

/// A design environment around one car. One call at a time per environment: a call made
/// while another runs on the same environment (on another thread) returns `AERO_ERROR_BUSY`;
/// different environments may be used on different threads. Release it with `aero_env_free`.
pub struct AeroEnv {
    env: Guarded<DesignEnv>,
}

/// Creates a design environment.
///
/// @param m   the car (its editable mask decides which columns may change); borrowed for the
///            call and only read (the environment keeps its own copy).
/// @param def from `aero_env_def_default()`; borrowed for the call and copied.
/// @param out receives the environment on success (untouched on failure). The caller owns it
///            and releases it with `aero_env_free`.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_UNINITIALIZED`,
///         `AERO_ERROR_INVALID_ARGUMENT` (a value out of range, no editable column).
///
/// Threads: safe from any thread; one model may serve environments on several threads.
#[no_mangle]
pub extern "C" fn aero_env_new(
    m: *const AeroModel,
    def: Option<&AeroEnvDef>,
    out: Option<&mut *mut AeroEnv>,
) -> AeroStatus {
    call("aero_env_new", || {
        let def = *required(def, "def")?;
        let out = required(out, "out")?;
        let env = with_model(m, "m", |model| {
            let config = def.to_design_config()?;
            Ok(DesignEnv::new(model, &config, def.seed_salt)?)
        })?;
        into_handle(
            out,
            AeroEnv {
                env: Guarded::new("env", env),
            },
        );
        Ok(())
    })
}

/// Observation and action lengths: `obs = grid_x * grid_y + 5` (cell offsets, drag, KE,
/// VCC and H_s ratios, elapsed fraction), `act = grid_x * grid_y` (values in [-1, 1]).
///
/// @param e   the environment; borrowed, only read.
/// @param obs receives the observation length.
/// @param act receives the action length.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER` or `AERO_ERROR_BUSY` (nothing written).
///
/// Threads: `AERO_ERROR_BUSY` while another call runs on `e`.
#[no_mangle]
pub extern "C" fn aero_env_sizes(
    e: Option<&AeroEnv>,
    obs: Option<&mut u32>,
    act: Option<&mut u32>,
) -> AeroStatus {
    call("aero_env_sizes", || {
        let env = &required(e, "e")?.env;
        let (obs, act) = (required(obs, "obs")?, required(act, "act")?);
        (*obs, *act) = env.read(|env| {
            (
                env.observation_size() as u32,
                env.action_space().len() as u32,
            )
        })?;
        Ok(())
    })
}

/// Starts an episode from the original design; measures the original under the episode's
/// tunnel seed (derived from `seed`) and writes the first observation.
///
/// @param e       the environment; borrowed (its episode restarts).
/// @param seed    episode seed; the same seed gives the same episode.
/// @param obs     receives the observation; caller-owned.
/// @param obs_len floats at `obs`, at least the observation length from `aero_env_sizes`.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_BUFFER_TOO_SMALL` (the episode
///         has not restarted), `AERO_ERROR_NUMERICAL`, `AERO_ERROR_BUSY` (nothing changed);
///         on failure nothing is written.
///
/// Threads: one call at a time per environment; a call on `e` while another runs on it
/// returns `AERO_ERROR_BUSY` and changes nothing. Different environments run in parallel.
/// @pre `e` is NULL or a live environment; `obs` is NULL or points to `obs_len` writable
///      floats.
#[no_mangle]
pub unsafe extern "C" fn aero_env_reset(
    e: *mut AeroEnv,
    seed: u64,
    obs: *mut f32,
    obs_len: usize,
) -> AeroStatus {
    call("aero_env_reset", || {
        // SAFETY: NULL or live (header contract).
        let handle = unsafe { handle_ref(e, "e") }?;
        handle.env.change(|env| {
            let mut buffer = vec![0.0; env.observation_size()];
            // The buffer is checked before the episode restarts, so a bad one changes nothing.
            // SAFETY: writing nothing reads no caller memory.
            unsafe { write_buffer(obs, obs_len, "obs", &[]) }?;
            if obs_len < buffer.len() {
                return Err(Failure::buffer_too_small("obs", obs_len, buffer.len()));
            }
            env.reset(seed, &mut buffer)?;
            // SAFETY: `obs` is valid for `obs_len` floats (header contract).
            unsafe { write_buffer(obs, obs_len, "obs", &buffer) }
        })?
    })
}

/// Applies an action (one value in [-1, 1] per control cell; values outside are clipped), runs
/// one tunnel evaluation and writes the next observation, the reward (change of the
/// objective's potential) and whether the episode ended (1 at the time horizon, else 0).
///
/// @param e          the environment; borrowed (its design changes).
/// @param action     `action_len` floats; borrowed for the call.
/// @param action_len exactly the action length from `aero_env_sizes`.
/// @param obs        receives the next observation; caller-owned.
/// @param obs_len    floats at `obs`, at least the observation length.
/// @param reward     receives the reward.
/// @param done       receives 1 when the episode ended, else 0.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_INVALID_ARGUMENT` (wrong
///         length, NaN, step before reset), `AERO_ERROR_BUFFER_TOO_SMALL`, `AERO_ERROR_BUSY`;
///         on failure nothing is written.
///
/// Threads: one call at a time per environment, as `aero_env_reset`.
/// @pre `e` is NULL or a live environment; `action` is NULL or points to `action_len`
///      readable floats; `obs` is NULL or points to `obs_len` writable floats, not
///      overlapping `action`.
#[no_mangle]
pub unsafe extern "C" fn aero_env_step(
    e: *mut AeroEnv,
    action: *const f32,
    action_len: usize,
    obs: *mut f32,
    obs_len: usize,
    reward: Option<&mut f32>,
    done: Option<&mut u32>,
) -> AeroStatus {
    call("aero_env_step", || {
        // SAFETY: NULL or live (header contract).
        let env = &unsafe { handle_ref(e, "e") }?.env;
        // SAFETY: `action_len` readable floats (header contract).
        let action = unsafe { input_slice(action, action_len, "action") }?;
        let (reward, done) = (required(reward, "reward")?, required(done, "done")?);
        if obs.is_null() {
            return Err(Failure::null("obs"));
        }
        env.change(|env| {
            if obs_len < env.observation_size() {
                return Err(Failure::buffer_too_small(
                    "obs",
                    obs_len,
                    env.observation_size(),
                ));
            }
            let mut buffer = vec![0.0; env.observation_size()];
            let t = env.step(action, &mut buffer)?;
            // SAFETY: `obs` is valid for `obs_len` floats (header contract).
            unsafe { write_buffer(obs, obs_len, "obs", &buffer) }?;
            *reward = t.reward;
            *done = u32::from(t.terminated || t.truncated);
            Ok(())
        })?
    })
}

/// Copies the current design's column heights (m, row-major `[ny][nx]`).
///
/// @param e   the environment; borrowed, only read.
/// @param out receives the heights; caller-owned.
/// @param len floats at `out`, at least `nx * ny`.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_BUFFER_TOO_SMALL`,
///         `AERO_ERROR_BUSY` (nothing written).
///
/// Threads: `AERO_ERROR_BUSY` while another call runs on `e`.
/// @pre `out` is NULL or points to `len` writable floats.
#[no_mangle]
pub unsafe extern "C" fn aero_env_heights(
    e: Option<&AeroEnv>,
    out: *mut f32,
    len: usize,
) -> AeroStatus {
    call("aero_env_heights", || {
        required(e, "e")?.env.read(|env| {
            // SAFETY: `out` is valid for `len` floats (header contract).
            unsafe { write_buffer(out, len, "out", env.heights()) }
        })?
    })
}

/// Metrics of the current design (measured by the last step; the original's after a reset)
/// and of the original design, both in the env's tunnel.
///
/// @param e        the environment; borrowed, only read.
/// @param current  receives the current design's metrics.
/// @param original receives the original design's metrics.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER` or `AERO_ERROR_BUSY` (nothing written).
///
/// Threads: `AERO_ERROR_BUSY` while another call runs on `e`.
#[no_mangle]
pub extern "C" fn aero_env_metrics(
    e: Option<&AeroEnv>,
    current: Option<&mut AeroMetrics>,
    original: Option<&mut AeroMetrics>,
) -> AeroStatus {
    call("aero_env_metrics", || {
        let env = &required(e, "e")?.env;
        let (current, original) = (
            required(current, "current")?,
            required(original, "original")?,
        );
        (*current, *original) = env.read(|env| {
            (
                AeroMetrics::from(env.metrics()),
                AeroMetrics::from(env.original_metrics()),
            )
        })?;
        Ok(())
    })
}

/// Releases an environment. NULL is a no-op. A call running on the environment on another
/// thread is waited for.
///
/// @param e the environment from `aero_env_new`, or NULL; ownership returns to the library,
///          and `e` must not be used afterwards.
/// @pre `e` is NULL or a live environment, not freed before.
#[no_mangle]
pub unsafe extern "C" fn aero_env_free(e: *mut AeroEnv) {
    // SAFETY: NULL or live, given up by the caller (header contract).
    call_value((), || unsafe { Guarded::free(e, |h| &h.env) });
}
