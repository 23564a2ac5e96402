//! The design environment on the real tunnel: common random numbers, bounds, mask, episode
//! length, potential-based rewards, determinism and bad input.

use crate::common::design as design_common;

use aero::design::{DesignEnv, OBSERVATION_EXTRAS};
use aero::rl::{ActionSpace, Env};
use design_common::{quick_config, small_car};

#[test]
fn zero_action_keeps_the_original_and_pays_nothing() {
    let model = small_car(24);
    let config = quick_config();
    let mut env = DesignEnv::new(&model, &config, 7).unwrap();
    assert_eq!(env.action_space(), ActionSpace::Continuous(8));
    assert_eq!(env.observation_size(), 8 + OBSERVATION_EXTRAS);
    let mut obs = vec![0.0; env.observation_size()];
    env.reset(3, &mut obs).unwrap();
    assert_eq!(&obs[8..12], &[1.0, 1.0, 1.0, 1.0]);
    assert_eq!(obs[12], 0.0);
    let t = env.step(&[0.0; 8], &mut obs).unwrap();
    // Same design, same particle seed: identical metrics, so exactly zero reward.
    assert_eq!(t.reward, 0.0);
    assert_eq!(env.metrics(), env.original_metrics());
    assert_eq!(obs[12], 0.25);
}

#[test]
fn returns_telescope_and_episodes_end_at_the_horizon() {
    let model = small_car(24);
    let config = quick_config();
    let mut env = DesignEnv::new(&model, &config, 1).unwrap();
    let mut obs = vec![0.0; env.observation_size()];
    env.reset(11, &mut obs).unwrap();
    let action = [-1.0, 0.5, 1.0, -0.3, 0.2, -1.0, 0.7, 0.0];
    let mut total = 0.0f64;
    for step in 0..config.env.time_horizon {
        let t = env.step(&action, &mut obs).unwrap();
        total += t.reward as f64;
        assert!(!t.terminated);
        assert_eq!(t.truncated, step + 1 == config.env.time_horizon);
    }
    let improvement = env.objective().improvement(env.ratios());
    assert!(
        (total - improvement).abs() < 1e-4,
        "{total} vs {improvement}"
    );
    let done = env.drain_completed();
    assert_eq!(done.len(), 1);
    assert!((done[0].improvement - improvement).abs() < 1e-12);
    // One original plus one evaluation per step.
    assert_eq!(env.evaluations(), 1 + config.env.time_horizon as u64);
    let best = env.best().unwrap();
    assert!(best.improvement >= improvement);
}

#[test]
fn bounds_and_mask_are_respected() {
    let model = small_car(24);
    let (nx, ny) = (model.nx(), model.ny());
    // Freeze the front half of the car.
    let mask: Vec<bool> = (0..nx * ny)
        .map(|k| model.heights()[k] > 0.0 && k % nx >= nx / 2)
        .collect();
    let model = model.with_editable(mask.clone()).unwrap();
    let mut config = quick_config();
    config.env.time_horizon = 8;
    config.env.max_add = 2.0;
    config.env.max_cut = 3.0;
    let dx = model.voxel_size();
    let mut env = DesignEnv::new(&model, &config, 1).unwrap();
    let mut obs = vec![0.0; env.observation_size()];
    env.reset(0, &mut obs).unwrap();
    let up = [1.0f32, -1.0, 5.0, -5.0, 1.0, -1.0, 1.0, -1.0];
    for _ in 0..6 {
        env.step(&up, &mut obs).unwrap();
    }
    for (k, (&h, &h0)) in env.heights().iter().zip(model.heights()).enumerate() {
        assert!(h >= 0.0);
        assert!(
            h <= h0 + 2.0 * dx + 1e-5,
            "column {k}: {h} > {h0} + 2 voxels"
        );
        assert!(
            h >= h0 - 3.0 * dx - 1e-5,
            "column {k}: {h} < {h0} - 3 voxels"
        );
        if !mask[k] {
            assert_eq!(h, h0, "frozen column {k} changed");
        }
    }
    // Offsets saturate at the bounds and the observation shows them normalised.
    assert!(env.offsets().iter().all(|&o| o == 2.0 || o == -3.0));
    assert!(obs[..8].iter().all(|&v| v == 1.0 || v == -1.0));
    assert!(env.heights() != model.heights());
}

#[test]
fn same_seed_same_trajectory_for_any_thread_count() {
    let model = small_car(24);
    let run = |threads: u32| {
        let mut config = quick_config();
        config.tunnel.threads = threads;
        let mut env = DesignEnv::new(&model, &config, 5).unwrap();
        let mut obs = vec![0.0; env.observation_size()];
        env.reset(42, &mut obs).unwrap();
        let mut rewards = Vec::new();
        for k in 0..4 {
            let a: Vec<f32> = (0..8).map(|c| ((c + k) % 3) as f32 - 1.0).collect();
            rewards.push(env.step(&a, &mut obs).unwrap().reward);
        }
        (rewards, obs)
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn bad_input_is_a_clear_error() {
    let model = small_car(24);
    let config = quick_config();
    let mut env = DesignEnv::new(&model, &config, 1).unwrap();
    let mut obs = vec![0.0; env.observation_size()];
    let err = env.step(&[0.0; 8], &mut obs).unwrap_err().to_string();
    assert!(err.contains("before reset"), "{err}");
    env.reset(0, &mut obs).unwrap();
    let err = env.step(&[0.0; 7], &mut obs).unwrap_err().to_string();
    assert!(err.contains("expected 8"), "{err}");
    let mut nan = [0.0f32; 8];
    nan[3] = f32::NAN;
    assert!(env.step(&nan, &mut obs).is_err());
    let mut short = vec![0.0; 3];
    assert!(env.reset(0, &mut short).is_err());
    let mut bad = quick_config();
    bad.env.grid_x = 0;
    assert!(DesignEnv::new(&model, &bad, 1).is_err());
    let frozen = small_car(24).with_editable(vec![false; model.nx() * model.ny()]);
    assert!(DesignEnv::new(&frozen.unwrap(), &config, 1).is_err());
}
