//! Design-loop costs: one design-environment step (one tunnel evaluation plus the edit) on the
//! F1 preset at the `aero train` defaults, and one PPO update of the tuned preset.

use criterion::{criterion_group, criterion_main, Criterion};

use aero::design::{design_trainer, DesignConfig, DesignEnv, Method, RunSpec};
use aero::model::VoxelModel;
use aero::rl::Env;

fn env_step(c: &mut Criterion) {
    let model = VoxelModel::preset("f1", 64).expect("preset");
    let config = DesignConfig::default();
    let mut env = DesignEnv::new(&model, &config, 1).expect("env");
    let mut obs = vec![0.0; env.observation_size()];
    env.reset(1, &mut obs).expect("reset");
    let cells = env.action_space().len();
    let mut k = 0usize;
    c.bench_function("design_env_step_f1_nx64_16k_particles", |b| {
        b.iter(|| {
            k += 1;
            let action: Vec<f32> = (0..cells)
                .map(|c| {
                    if (c + k).is_multiple_of(3) {
                        0.5
                    } else {
                        -0.25
                    }
                })
                .collect();
            let t = env.step(&action, &mut obs).expect("step");
            if t.truncated {
                env.reset(k as u64, &mut obs).expect("reset");
            }
        })
    });
}

fn ppo_update(c: &mut Criterion) {
    let model = VoxelModel::preset("f1", 32).expect("preset");
    let mut config = DesignConfig::default();
    config.tunnel.particles = 2048;
    config.tunnel.bursts = 1;
    let spec = RunSpec {
        method: Method::Ppo,
        steps: 1 << 20,
        seed: 1,
        config: config.clone(),
        checkpoint_dir: None,
        resume: false,
        cancel: None,
        evaluations: None,
        lattice_check: false,
    };
    let mut trainer = design_trainer(&model, &spec, &config.ppo).expect("trainer");
    let mut group = c.benchmark_group("design_ppo");
    group.sample_size(10);
    group.bench_function("tuned_update_512_steps_f1_nx32_2k_particles", |b| {
        // One step runs one whole update.
        b.iter(|| trainer.train(1, &mut |_, _| true).expect("update"))
    });
    group.finish();
}

criterion_group!(benches, env_step, ppo_update);
criterion_main!(benches);
