//! `aero_improve`: a trained flow-reading policy proposes designs for a car, the lattice
//! verifies them, and the best verified design is re-measured from rest.

use std::os::raw::{c_char, c_void};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::design::general::GeneralConfig;
use crate::design::improve::{
    improve, ImprovePolicy, ImproveProgress, ImproveSpec, DEFAULT_IMPROVE_EVALUATIONS,
};

use super::model::with_model;
use super::{
    c_path, call, call_value, required, write_buffer, AeroModel, AeroStatus, AeroTunnelDef,
    Failure, AERO_ERROR_CANCELLED, AERO_ERROR_UNINITIALIZED,
};

const IMPROVE_DEF_COOKIE: u32 = 0xAE50_1A9E;

/// Settings of `aero_improve`. Get one from `aero_improve_def_default()`, then change fields.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct AeroImproveDef {
    /// Proposals K, each a lattice run, 1..=4096. Default 32. The original's two runs and
    /// the four re-measurements from rest come on top.
    pub evaluations: u64,
    /// Seed of the proposals' exploration noise; the same seed gives the same result for any
    /// thread count. Default 0.
    pub seed: u64,
    /// Deepest cut below the original height, voxels (the policy's action -1). Default 2, as
    /// in the policy's training.
    pub max_cut: f32,
    /// Highest addition above the original height, voxels (action +1). Default 2.
    pub max_add: f32,
    /// The lattice tunnel of every run (`solver` must be `AERO_SOLVER_LATTICE`). Default:
    /// the policy's training tunnel (lattice, tolerance 0.02, at most 4000 steps).
    pub tunnel: AeroTunnelDef,
    /// Set by `aero_improve_def_default()`; do not change.
    pub internal_cookie: u32,
}

/// What `aero_improve` found. Drags are lattice runs from rest on the car's own grid.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct AeroImproveResult {
    /// Drag of the original, N.
    pub drag_before: f64,
    /// Drag of the returned design, N (equal to `drag_before` when `kept_original` is 1).
    pub drag_after: f64,
    /// `100 (drag_after / drag_before - 1)`: negative is less drag.
    pub improvement_pct: f64,
    /// The same change on a grid 1.5 times finer, %.
    pub improvement_pct_finer_grid: f64,
    /// `H_s / H_s0 - 1` of the returned design (fraction; |..| <= 0.05).
    pub heightmap_sum_change: f64,
    /// Proposals made (K).
    pub proposals: u64,
    /// Proposals that beat the best design before them (warm runs).
    pub improvements: u64,
    /// Lattice runs in all.
    pub lattice_runs: u64,
    /// 1 when the original is returned (no proposal beat it), else 0.
    pub kept_original: u32,
}

/// Called after every lattice run of `aero_improve`: runs done, runs in all (an upper bound:
/// a proposal that repeats the best design is skipped) and the best design's drag so far, N
/// (NaN before the reference run). Return non-zero to stop.
pub type AeroImproveProgressFn = Option<
    unsafe extern "C" fn(runs_done: u64, runs_total: u64, best_drag: f64, user: *mut c_void) -> i32,
>;

impl AeroImproveDef {
    fn to_config(self) -> Result<(GeneralConfig, u64, u64), Failure> {
        if self.internal_cookie != IMPROVE_DEF_COOKIE {
            return Err(Failure::new(
                AERO_ERROR_UNINITIALIZED,
                "the AeroImproveDef was not initialised by aero_improve_def_default()",
            ));
        }
        let config = GeneralConfig {
            max_cut: self.max_cut,
            max_add: self.max_add,
            tunnel: self.tunnel.to_tunnel_def()?,
            ..GeneralConfig::default()
        };
        config.validate()?;
        Ok((config, self.evaluations, self.seed))
    }
}

/// The default settings: K = 32 proposals, seed 0, edits of -2..+2 voxels and the lattice
/// tunnel the shipped policy was trained in.
///
/// Threads: safe from any thread.
#[no_mangle]
pub extern "C" fn aero_improve_def_default() -> AeroImproveDef {
    let blank = AeroImproveDef {
        evaluations: 0,
        seed: 0,
        max_cut: 0.0,
        max_add: 0.0,
        tunnel: super::def::aero_tunnel_def_default(),
        internal_cookie: 0,
    };
    call_value(blank, || {
        let c = GeneralConfig::default();
        AeroImproveDef {
            evaluations: DEFAULT_IMPROVE_EVALUATIONS,
            seed: 0,
            max_cut: c.max_cut,
            max_add: c.max_add,
            tunnel: AeroTunnelDef::from(&c.tunnel),
            internal_cookie: IMPROVE_DEF_COOKIE,
        }
    })
}

/// Improves a car's shape with a trained flow-reading policy: the policy's mean action on
/// the original's flow, then K - 1 more proposals around the best design so far (its mean
/// action, or the mean plus noise at the policy's standard deviation), each verified by a
/// lattice run warm from the design before and compared with a warm run of the original.
/// The best design and the original are then re-measured from rest on the car's grid and
/// on a grid 1.5 times finer; when the best loses to the original from rest, the improving
/// proposals before it are re-measured from rest, newest first (3 designs in all), and the
/// first that beats the original is returned. When none does, the original heights are
/// returned with `kept_original` = 1, so `drag_after` never exceeds `drag_before`. Takes seconds per proposal; runs on the library's worker threads.
///
/// @param m            the car (its editable mask decides which columns may change); only
///                     read.
/// @param def          from `aero_improve_def_default()`.
/// @param policy_path  NUL-terminated UTF-8 path of a `.safetensors` policy from
///                     `aero train --general`, or NULL for the policy shipped with the
///                     library (`.onnx` files are refused: they carry no standard
///                     deviation).
/// @param progress     called on this thread after every lattice run (may be NULL);
///                     non-zero stops the call with `AERO_ERROR_CANCELLED`.
/// @param user         passed to `progress` unchanged.
/// @param best_heights receives the returned design's column heights, m, row-major
///                     `[ny][nx]`; at least `nx * ny` floats.
/// @param len          length of `best_heights` in floats.
/// @param out          receives the result.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_UNINITIALIZED`,
///         `AERO_ERROR_BUFFER_TOO_SMALL` (checked before any run),
///         `AERO_ERROR_INVALID_ARGUMENT` (K out of range, no editable column, a policy for
///         other features, a tunnel that is not the lattice), `AERO_ERROR_IO`,
///         `AERO_ERROR_FORMAT` (a damaged policy file), `AERO_ERROR_CANCELLED`,
///         `AERO_ERROR_NUMERICAL`. Nothing is written on failure.
///
/// @pre `policy_path` must be NULL or a NUL-terminated string; `best_heights` must be NULL
///      or valid for writing `len` floats; `progress`, when not NULL, must be safe to call
///      with `user` on this thread.
#[no_mangle]
pub unsafe extern "C" fn aero_improve(
    m: *const AeroModel,
    def: Option<&AeroImproveDef>,
    policy_path: *const c_char,
    progress: AeroImproveProgressFn,
    user: *mut c_void,
    best_heights: *mut f32,
    len: usize,
    out: Option<&mut AeroImproveResult>,
) -> AeroStatus {
    call("aero_improve", || {
        let def = *required(def, "def")?;
        let out = required(out, "out")?;
        let (config, evaluations, seed) = def.to_config()?;
        let policy = if policy_path.is_null() {
            ImprovePolicy::shipped()?
        } else {
            // SAFETY: a NUL-terminated string (header contract).
            ImprovePolicy::load(&unsafe { c_path(policy_path, "policy_path") }?)?
        };
        let spec = ImproveSpec {
            evaluations,
            seed,
            config,
            ..ImproveSpec::new(policy)
        };
        spec.validate()?;
        let (outcome, heights) = with_model(m, "m", |model| {
            let cells = model.nx() * model.ny();
            if best_heights.is_null() {
                return Err(Failure::null("best_heights"));
            }
            if len < cells {
                return Err(Failure::buffer_too_small("best_heights", len, cells));
            }
            let stop = AtomicBool::new(false);
            let mut observer = |p: &ImproveProgress| {
                if let Some(callback) = progress {
                    // SAFETY: the caller vouches for the callback and its user pointer.
                    if unsafe { callback(p.runs_done, p.runs_total, p.best_drag, user) } != 0 {
                        stop.store(true, Ordering::SeqCst);
                    }
                }
            };
            let outcome = improve(model, &spec, &mut observer, &stop).map_err(|e| match e {
                crate::Error::Cancelled(_) => Failure::new(
                    AERO_ERROR_CANCELLED,
                    "aero_improve stopped by the progress callback",
                ),
                other => Failure::from(other),
            })?;
            let heights = outcome.run.best.heights.clone();
            Ok((outcome, heights))
        })?;
        // SAFETY: `best_heights` is valid for `len` floats (header contract).
        unsafe { write_buffer(best_heights, len, "best_heights", &heights) }?;
        let r = &outcome.run.report;
        let p = &outcome.policy;
        *out = AeroImproveResult {
            drag_before: r.original.drag_force,
            drag_after: r.optimised.drag_force,
            improvement_pct: r.improvement_pct.drag_force,
            improvement_pct_finer_grid: r
                .improvement_pct_finer_grid
                .map_or(f64::NAN, |f| f.drag_force),
            heightmap_sum_change: p.heightmap_sum_change,
            proposals: p.proposals,
            improvements: p.improvements,
            lattice_runs: r.tunnel_evaluations + 4,
            kept_original: u32::from(p.kept_original),
        };
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zeroed_and_bad_defs_are_rejected() {
        let zeroed = AeroImproveDef {
            internal_cookie: 0,
            ..aero_improve_def_default()
        };
        assert_eq!(
            zeroed.to_config().unwrap_err().status,
            AERO_ERROR_UNINITIALIZED
        );
        let mut particles = aero_improve_def_default();
        particles.tunnel.solver = super::super::AERO_SOLVER_FREE;
        assert!(particles
            .to_config()
            .unwrap_err()
            .message
            .contains("lattice"));
        let (config, k, seed) = aero_improve_def_default().to_config().unwrap();
        assert_eq!((k, seed), (32, 0));
        assert_eq!(config, GeneralConfig::default());
    }
}
