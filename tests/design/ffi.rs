//! The env and trainer C API called from Rust: statuses, cookies, buffers, the progress
//! callback stopping training, checkpoints.

use std::ffi::{c_void, CStr, CString};
use std::ptr;

use aero::ffi::*;

fn model() -> *mut AeroModel {
    let mut m = ptr::null_mut();
    let name = CString::new("f1").unwrap();
    // SAFETY: a valid NUL-terminated name and out pointer.
    let status = unsafe { aero_model_preset(name.as_ptr(), 32, Some(&mut m)) };
    assert_eq!(status, AERO_OK);
    m
}

fn last_error() -> String {
    // SAFETY: aero_last_error always returns a valid NUL-terminated string.
    unsafe { CStr::from_ptr(aero_last_error()) }
        .to_string_lossy()
        .into_owned()
}

fn small_env_def() -> AeroEnvDef {
    let mut d = aero_env_def_default();
    d.grid_x = 4;
    d.grid_y = 2;
    d.time_horizon = 4;
    d.tunnel.particles = 800;
    d.tunnel.bursts = 1;
    d
}

#[test]
fn env_resets_steps_and_checks_its_arguments() {
    let m = model();
    // SAFETY: valid handles and buffers throughout; lengths match the buffers.
    unsafe {
        let mut e = ptr::null_mut();
        let mut bad = small_env_def();
        bad.internal_cookie = 0;
        assert_eq!(
            aero_env_new(m, Some(&bad), Some(&mut e)),
            AERO_ERROR_UNINITIALIZED
        );
        assert!(e.is_null());
        let mut bad = small_env_def();
        bad.max_step = f32::NAN;
        assert_eq!(
            aero_env_new(m, Some(&bad), Some(&mut e)),
            AERO_ERROR_INVALID_ARGUMENT
        );
        let def = small_env_def();
        assert_eq!(aero_env_new(m, Some(&def), Some(&mut e)), AERO_OK);
        let (mut obs_n, mut act_n) = (0u32, 0u32);
        assert_eq!(
            aero_env_sizes(e.as_ref(), Some(&mut obs_n), Some(&mut act_n)),
            AERO_OK
        );
        assert_eq!((obs_n, act_n), (13, 8));
        let mut obs = vec![0.0f32; 13];
        let action = [0.5f32; 8];
        let (mut reward, mut done) = (0.0f32, 7u32);
        let obs_ptr = obs.as_mut_ptr();
        // One step with an action of `len` values (8 is right).
        let step = |e: *mut AeroEnv, len: usize, reward: &mut f32, done: &mut u32| {
            aero_env_step(
                e,
                action.as_ptr(),
                len,
                obs_ptr,
                13,
                Some(reward),
                Some(done),
            )
        };
        assert_eq!(
            step(e, 8, &mut reward, &mut done),
            AERO_ERROR_INVALID_ARGUMENT,
            "step before reset"
        );
        assert_eq!(
            aero_env_reset(e, 1, obs_ptr, 12),
            AERO_ERROR_BUFFER_TOO_SMALL
        );
        assert_eq!(
            step(e, 8, &mut reward, &mut done),
            AERO_ERROR_INVALID_ARGUMENT,
            "a reset refused for its buffer starts no episode"
        );
        assert_eq!(aero_env_reset(e, 1, obs_ptr, 13), AERO_OK);
        for k in 0..4 {
            assert_eq!(step(e, 8, &mut reward, &mut done), AERO_OK);
            assert_eq!(done, u32::from(k == 3));
            assert!(reward.is_finite());
        }
        assert_eq!(
            step(e, 7, &mut reward, &mut done),
            AERO_ERROR_INVALID_ARGUMENT
        );
        let (mut nx, mut ny, mut dx) = (0u32, 0u32, 0f32);
        aero_model_dims(m, Some(&mut nx), Some(&mut ny), Some(&mut dx));
        let n = (nx * ny) as usize;
        let mut heights = vec![0.0f32; n];
        let mut original = vec![0.0f32; n];
        aero_model_heights(m, original.as_mut_ptr(), n);
        assert_eq!(
            aero_env_heights(e.as_ref(), heights.as_mut_ptr(), n - 1),
            AERO_ERROR_BUFFER_TOO_SMALL
        );
        assert_eq!(
            aero_env_heights(e.as_ref(), heights.as_mut_ptr(), n),
            AERO_OK
        );
        assert_ne!(heights, original, "four steps of +0.5 changed the car");
        let (mut current, mut before) = (AeroMetrics::default(), AeroMetrics::default());
        assert_eq!(
            aero_env_metrics(e.as_ref(), Some(&mut current), None),
            AERO_ERROR_NULL_POINTER
        );
        assert_eq!(
            aero_env_metrics(e.as_ref(), Some(&mut current), Some(&mut before)),
            AERO_OK
        );
        assert!(current.drag_force > 0.0 && before.drag_force > 0.0);
        assert_ne!(current.drag_force, before.drag_force, "the design changed");
        aero_env_free(e);
        aero_env_free(std::ptr::null_mut());
        aero_model_free(m);
    }
}

unsafe extern "C" fn stop_after_two(
    _step: u64,
    _mean_reward: f64,
    metrics: *const AeroMetrics,
    user: *mut c_void,
) -> i32 {
    // SAFETY: `user` is the counter passed below.
    let calls = unsafe { &mut *(user as *mut u32) };
    // SAFETY: `metrics` is valid during the call.
    assert!(unsafe { (*metrics).drag_force } > 0.0);
    *calls += 1;
    i32::from(*calls >= 2)
}

#[test]
fn trainer_trains_stops_on_request_and_checkpoints() {
    let m = model();
    let env_def = small_env_def();
    let mut def = aero_trainer_def_default();
    assert_eq!((def.batch_size, def.buffer_size), (1024, 10240));
    def.batch_size = 8;
    def.buffer_size = 16;
    def.hidden_units = 8;
    def.time_horizon = 4;
    def.envs = 2;
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("design_ffi");
    std::fs::create_dir_all(&dir).unwrap();
    let ckpt = CString::new(dir.join("t.ckpt").to_str().unwrap()).unwrap();
    // SAFETY: valid handles, buffers, strings and callback throughout.
    unsafe {
        let mut t = ptr::null_mut();
        let mut bad = def;
        bad.internal_cookie = 1;
        assert_eq!(
            aero_trainer_new(m, Some(&env_def), Some(&bad), Some(&mut t)),
            AERO_ERROR_UNINITIALIZED
        );
        assert_eq!(
            aero_trainer_new(m, Some(&env_def), Some(&def), Some(&mut t)),
            AERO_OK
        );
        let mut calls = 0u32;
        let status = aero_trainer_train(
            t,
            160,
            Some(stop_after_two),
            &mut calls as *mut u32 as *mut c_void,
        );
        assert_eq!(status, AERO_ERROR_CANCELLED);
        assert_eq!(calls, 2);
        assert_eq!(aero_trainer_train(t, 16, None, ptr::null_mut()), AERO_OK);
        assert_eq!(
            aero_trainer_save_checkpoint(t.as_ref(), ckpt.as_ptr()),
            AERO_OK
        );
        assert_eq!(
            aero_trainer_load_checkpoint(t.as_ref(), ckpt.as_ptr()),
            AERO_OK
        );
        let mut policy = ptr::null_mut();
        assert_eq!(aero_trainer_policy(t.as_ref(), Some(&mut policy)), AERO_OK);
        let (mut o, mut a) = (0u32, 0u32);
        assert_eq!(
            aero_policy_sizes(policy.as_ref(), Some(&mut o), Some(&mut a)),
            AERO_OK
        );
        assert_eq!((o, a), (13, 8));
        let (mut nx, mut ny, mut dx) = (0u32, 0u32, 0f32);
        aero_model_dims(m, Some(&mut nx), Some(&mut ny), Some(&mut dx));
        let mut best = vec![-1.0f32; (nx * ny) as usize];
        assert_eq!(
            aero_trainer_best_heights(t.as_ref(), best.as_mut_ptr(), best.len()),
            AERO_OK
        );
        assert!(best.iter().all(|&h| h >= 0.0));
        aero_policy_free(policy);
        aero_trainer_free(t);
        aero_model_free(m);
    }
}

#[test]
fn trainer_presets_and_enum_fields_are_checked() {
    let m = model();
    let env_def = small_env_def();
    let tuned_name = CString::new("tuned").unwrap();
    let typo = CString::new("tunde").unwrap();
    // SAFETY: valid strings, handles and out pointers (or deliberate NULLs).
    unsafe {
        let mut def = aero_trainer_def_default();
        assert_eq!(def.activation, AERO_ACTIVATION_SWISH);
        assert_eq!(def.epsilon_schedule, AERO_SCHEDULE_LINEAR);
        assert_eq!(def.beta_schedule, AERO_SCHEDULE_CONSTANT);
        let untouched = def;
        assert_eq!(
            aero_trainer_def_preset(typo.as_ptr(), 4096, Some(&mut def)),
            AERO_ERROR_INVALID_ARGUMENT
        );
        assert!(last_error().contains("unknown PPO preset"));
        assert_eq!(
            aero_trainer_def_preset(tuned_name.as_ptr(), 0, Some(&mut def)),
            AERO_ERROR_INVALID_ARGUMENT
        );
        assert_eq!(
            aero_trainer_def_preset(ptr::null(), 4096, Some(&mut def)),
            AERO_ERROR_NULL_POINTER
        );
        assert_eq!(
            aero_trainer_def_preset(tuned_name.as_ptr(), 4096, None),
            AERO_ERROR_NULL_POINTER
        );
        assert_eq!(def.buffer_size, untouched.buffer_size);
        assert_eq!(
            aero_trainer_def_preset(tuned_name.as_ptr(), 4096, Some(&mut def)),
            AERO_OK
        );
        // The same configuration `aero train` uses.
        let expected = aero::design::trainer_preset("tuned", 4096, 64).unwrap();
        assert_eq!(def.gamma, expected.gamma);
        assert_eq!(def.epsilon, expected.epsilon);
        assert_eq!(def.buffer_size as usize, expected.buffer_size);
        assert_eq!(def.max_steps, 4096);
        assert_eq!(def.activation, AERO_ACTIVATION_TANH);
        assert_eq!(def.epsilon_schedule, AERO_SCHEDULE_CONSTANT);
        assert_eq!(def.initial_log_std, expected.initial_log_std);
        assert_eq!(def.reward_scale, expected.reward_scale);

        let mut t = ptr::null_mut();
        for (field, mut bad) in [("activation", def), ("epsilon_schedule", def)] {
            if field == "activation" {
                bad.activation = 9;
            } else {
                bad.epsilon_schedule = 9;
            }
            assert_eq!(
                aero_trainer_new(m, Some(&env_def), Some(&bad), Some(&mut t)),
                AERO_ERROR_INVALID_ARGUMENT
            );
            assert!(last_error().contains(field), "{field}");
            assert!(t.is_null());
        }
        def.hidden_units = 8;
        def.buffer_size = 16;
        def.batch_size = 8;
        assert_eq!(
            aero_trainer_new(m, Some(&env_def), Some(&def), Some(&mut t)),
            AERO_OK
        );
        aero_trainer_free(t);
        aero_model_free(m);
    }
}

/// The C trainer runs the library's design trainer: with the same settings and seeds it ends
/// with the same policy and best design as `DesignTrainer` in Rust, memory included (the
/// `paper` preset's LSTM, shrunk here).
#[test]
fn c_trainer_with_memory_trains_like_the_design_trainer() {
    let m = model();
    let env_def = small_env_def();
    let paper = CString::new("paper").unwrap();
    // SAFETY: valid strings, handles, buffers and out pointers.
    unsafe {
        let mut def = aero_trainer_def_default();
        assert_eq!(
            aero_trainer_def_preset(paper.as_ptr(), 4096, Some(&mut def)),
            AERO_OK
        );
        assert_eq!((def.memory_size, def.sequence_length), (256, 64));
        assert_eq!(def.gae_lambda, 0.95);
        (def.memory_size, def.sequence_length) = (16, 4);
        (def.hidden_units, def.buffer_size, def.batch_size) = (8, 16, 8);
        (def.time_horizon, def.envs, def.seed) = (4, 2, 3);
        let mut t = ptr::null_mut();
        assert_eq!(
            aero_trainer_new(m, Some(&env_def), Some(&def), Some(&mut t)),
            AERO_OK
        );
        assert_eq!(aero_trainer_train(t, 48, None, ptr::null_mut()), AERO_OK);
        let mut best = vec![0.0f32; 32 * 16];
        let (mut nx, mut ny, mut dx) = (0u32, 0u32, 0f32);
        aero_model_dims(m, Some(&mut nx), Some(&mut ny), Some(&mut dx));
        best.resize((nx * ny) as usize, 0.0);
        assert_eq!(
            aero_trainer_best_heights(t.as_ref(), best.as_mut_ptr(), best.len()),
            AERO_OK
        );
        let mut policy = ptr::null_mut();
        assert_eq!(aero_trainer_policy(t.as_ref(), Some(&mut policy)), AERO_OK);
        let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("design_ffi_memory");
        std::fs::create_dir_all(&dir).unwrap();
        let c_policy = dir.join("c.safetensors");
        let path = CString::new(c_policy.to_str().unwrap()).unwrap();
        assert_eq!(aero_policy_save(policy.as_ref(), path.as_ptr()), AERO_OK);

        let rust_model = aero::model::VoxelModel::preset("f1", 32).unwrap();
        let mut config = aero::design::DesignConfig::default();
        (
            config.env.grid_x,
            config.env.grid_y,
            config.env.time_horizon,
        ) = (4, 2, 4);
        (config.tunnel.particles, config.tunnel.bursts) = (800, 1);
        let trainer_config = aero::rl::TrainerConfig {
            memory_size: 16,
            sequence_length: 4,
            hidden_units: 8,
            buffer_size: 16,
            batch_size: 8,
            time_horizon: 4,
            ..aero::design::trainer_preset("paper", 4096, 64).unwrap()
        };
        let mut trainer = aero::design::DesignTrainer::new(
            &rust_model,
            &config,
            trainer_config,
            2,
            env_def.seed_salt,
            3,
        )
        .unwrap();
        assert!(trainer.train(48, &mut |_, _| true).unwrap());
        assert_eq!(trainer.best_heights(), best.as_slice());
        assert!(aero::rl::Policy::load(&c_policy).unwrap() == trainer.policy());
        aero_policy_free(policy);
        aero_trainer_free(t);
        aero_model_free(m);
    }
}
