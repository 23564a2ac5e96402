//! PPO on the design environment: a short run, exact resume after an interruption, the
//! transfer of a policy to another car, and that the tuned preset learns.

use crate::common::design as design_common;

use aero::design::{apply_policy, run, Method, RunSpec};
use aero::onnx::InferencePolicy;
use aero::Error;
use design_common::{quick_config, small_car};

fn spec(dir: &std::path::Path, resume: bool) -> RunSpec {
    let mut config = quick_config();
    config.ppo.envs = 2;
    config.ppo.trainer = Some(aero::rl::TrainerConfig {
        batch_size: 16,
        buffer_size: 32,
        num_epoch: 2,
        hidden_units: 16,
        time_horizon: 4,
        max_steps: 96,
        ..aero::rl::TrainerConfig::default()
    });
    RunSpec {
        method: Method::Ppo,
        steps: 96,
        seed: 3,
        config,
        checkpoint_dir: Some(dir.to_path_buf()),
        resume,
        cancel: None,
        evaluations: None,
        lattice_check: false,
    }
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn interrupted_ppo_resumes_exactly() {
    let model = small_car(24);
    let full = run(&model, &spec(&scratch("ppo_full"), false), &mut |_| true).unwrap();
    assert_eq!(full.report.env_steps, 96);
    assert_eq!(full.curve.len(), 3);
    assert!(full.policy.is_some());
    assert!(full.report.tunnel_evaluations > 96);

    let dir = scratch("ppo_resume");
    let mut calls = 0;
    let err = run(&model, &spec(&dir, false), &mut |_| {
        calls += 1;
        calls < 2
    })
    .err()
    .expect("stopped");
    assert!(matches!(err, Error::Cancelled(_)), "{err}");
    assert!(aero::design::manifest::exists(&dir));
    let resumed = run(&model, &spec(&dir, true), &mut |_| true).unwrap();
    // The curve and best design saved as JSON round-trip to within an ulp or so; the policy,
    // the environments and the designs themselves resume bit for bit.
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(1.0);
    assert_eq!(resumed.curve.len(), full.curve.len());
    for (a, b) in resumed.curve.iter().zip(&full.curve) {
        assert_eq!(a.step, b.step);
        assert!(close(a.improvement, b.improvement), "{a:?} vs {b:?}");
        assert!(close(a.ratios.drag, b.ratios.drag), "{a:?} vs {b:?}");
    }
    assert_eq!(resumed.best.heights, full.best.heights);
    assert!(close(resumed.best.improvement, full.best.improvement));
    assert_eq!(
        resumed.policy.as_ref().unwrap().actor.layers[0].weight,
        full.policy.as_ref().unwrap().actor.layers[0].weight
    );
    assert_eq!(resumed.report.optimised, full.report.optimised);
    assert_eq!(
        resumed.report.tunnel_evaluations,
        full.report.tunnel_evaluations
    );

    // The trained policy drives another car of the same control grid without retraining.
    let other = small_car(32);
    let mut policy = InferencePolicy::native(full.policy.clone().unwrap()).unwrap();
    let heights = apply_policy(&other, &spec(&dir, false).config, &mut policy).unwrap();
    assert_eq!(heights.len(), other.nx() * other.ny());
    let mut wrong = spec(&dir, false).config;
    wrong.env.grid_x = 3;
    assert!(apply_policy(&other, &wrong, &mut policy).is_err());
}

#[test]
fn resume_of_another_run_is_refused() {
    let model = small_car(24);
    let dir = scratch("ppo_mismatch");
    run(&model, &spec(&dir, false), &mut |_| true).unwrap();
    let mut other = spec(&dir, true);
    other.seed = 4;
    let err = run(&model, &other, &mut |_| true).err().unwrap();
    assert!(err.to_string().contains("seed"), "{err}");
    let missing = spec(&scratch("ppo_missing"), true);
    assert!(run(&model, &missing, &mut |_| true).is_err());
}

/// Final `Φ − Φ₀` of one deterministic episode of `policy` under a fixed training seed.
fn deterministic_improvement(
    model: &aero::model::VoxelModel,
    config: &aero::design::DesignConfig,
    policy: &aero::rl::Policy,
) -> f64 {
    use aero::rl::Env;
    let mut env = aero::design::DesignEnv::new(model, config, 11).unwrap();
    let mut obs = vec![0.0; env.observation_size()];
    let mut action = vec![0.0; env.action_space().len()];
    env.reset(5, &mut obs).unwrap();
    for _ in 0..config.env.time_horizon {
        policy.act_deterministic(&obs, &mut action).unwrap();
        env.step(&action, &mut obs).unwrap();
    }
    config.objective.improvement(env.ratios())
}

#[test]
fn tuned_ppo_learns_to_improve_the_design() {
    let model = small_car(24);
    let mut config = quick_config();
    config.env.time_horizon = 8;
    let steps = 8192;
    let spec = RunSpec {
        method: Method::Ppo,
        steps,
        seed: 2,
        config: config.clone(),
        checkpoint_dir: None,
        resume: false,
        cancel: None,
        evaluations: None,
        lattice_check: false,
    };
    let mut trainer = aero::design::design_trainer(&model, &spec, &config.ppo).unwrap();
    let before = deterministic_improvement(&model, &config, &trainer.policy());
    assert!(trainer.train(steps, &mut |_, _| true).unwrap());
    let after = deterministic_improvement(&model, &config, &trainer.policy());
    // The untrained policy barely moves the design; the trained one must have learned edits
    // that pay under a seed it never trained on.
    assert!(
        before.abs() < 0.05,
        "untrained policy already moved: {before}"
    );
    assert!(
        after > 0.08,
        "trained policy improves only {after} (before {before})"
    );
}
