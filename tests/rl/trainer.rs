//! PPO trainer: determinism across thread counts, exact checkpoint resume, short learning
//! runs on CartPole and Pendulum, and bad-input handling.

use aero::rl::{
    ActionSpace, CartPole, Env, Pendulum, Policy, Trainer, TrainerConfig, Transition, UpdateStats,
};
use aero::Error;

fn temp_path(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("aero-rl-trainer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn small_config(preset: &str) -> TrainerConfig {
    let mut c = TrainerConfig::preset(preset).unwrap();
    c.buffer_size = 256;
    c.batch_size = 64;
    c.num_epoch = 3;
    c.hidden_units = 32;
    c.time_horizon = 16;
    c.max_steps = 20_000;
    c
}

fn cartpoles(n: usize) -> Vec<CartPole> {
    (0..n).map(|_| CartPole::new()).collect()
}

fn pendulums(n: usize) -> Vec<Pendulum> {
    (0..n).map(|_| Pendulum::new()).collect()
}

fn train_updates<E: Env>(t: &mut Trainer<E>, updates: u64) -> Vec<UpdateStats> {
    let target = t.env_steps() + updates * t.steps_per_update();
    let mut stats = Vec::new();
    t.train(target, &mut |s| {
        stats.push(s.clone());
        true
    })
    .unwrap();
    stats
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

fn weights(p: &Policy) -> Vec<u32> {
    let mut w: Vec<u32> = Vec::new();
    for l in &p.actor.layers {
        w.extend(l.weight.iter().chain(&l.bias).map(|v| v.to_bits()));
    }
    w.extend(p.log_std.iter().map(|v| v.to_bits()));
    w.extend(
        p.normaliser
            .mean
            .iter()
            .chain(&p.normaliser.var)
            .map(|v| v.to_bits()),
    );
    w
}

#[test]
fn same_seed_same_run_for_any_thread_count() {
    let run = |threads: usize, seed: u64| {
        in_pool(threads, || {
            let mut t = Trainer::new(small_config("pendulum"), pendulums(3), seed).unwrap();
            let stats = train_updates(&mut t, 3);
            (
                weights(&t.policy()),
                stats.last().unwrap().policy_loss.to_bits(),
            )
        })
    };
    let one = run(1, 5);
    assert_eq!(one, run(2, 5));
    assert_eq!(one, run(3, 5));
    assert_ne!(one.0, run(1, 6).0);
    // Discrete actions and a larger, parallel-kernel network.
    let run = |threads: usize| {
        in_pool(threads, || {
            let mut c = small_config("cartpole");
            c.hidden_units = 256;
            c.batch_size = 128;
            let mut t = Trainer::new(c, cartpoles(4), 9).unwrap();
            train_updates(&mut t, 2);
            weights(&t.policy())
        })
    };
    assert_eq!(run(1), run(2));
}

fn resume_is_exact<E: Env>(name: &str, config: TrainerConfig, make: fn(usize) -> Vec<E>, k: u64) {
    let mut straight = Trainer::new(config.clone(), make(3), 42).unwrap();
    train_updates(&mut straight, 2 * k);

    let path = temp_path(&format!("resume-{name}.ckpt"));
    let mut first = Trainer::new(config.clone(), make(3), 42).unwrap();
    train_updates(&mut first, k);
    first.save_checkpoint(&path).unwrap();
    drop(first);
    // A fresh trainer built with another seed: everything must come from the checkpoint.
    let mut resumed = Trainer::new(config, make(3), 7).unwrap();
    resumed.load_checkpoint(&path).unwrap();
    assert_eq!(resumed.env_steps(), k * resumed.steps_per_update());
    train_updates(&mut resumed, k);

    assert_eq!(weights(&straight.policy()), weights(&resumed.policy()));
    assert_eq!(straight.env_steps(), resumed.env_steps());
    assert_eq!(straight.episodes(), resumed.episodes());
    assert_eq!(
        straight.mean_episode_return().to_bits(),
        resumed.mean_episode_return().to_bits()
    );
}

#[test]
fn checkpoint_resume_is_bit_identical_continuous() {
    resume_is_exact("pendulum", small_config("pendulum"), pendulums, 3);
}

#[test]
fn checkpoint_resume_is_bit_identical_discrete() {
    resume_is_exact("cartpole", small_config("cartpole"), cartpoles, 3);
}

#[test]
fn cartpole_learns_in_a_short_run() {
    let config = TrainerConfig::preset("cartpole").unwrap();
    let mut t = Trainer::new(config, cartpoles(8), 1).unwrap();
    let mut first = f64::NAN;
    t.train(40_000, &mut |s| {
        if first.is_nan() {
            first = s.mean_episode_return;
        }
        assert!(s.approx_kl.is_finite() && s.value_loss.is_finite());
        true
    })
    .unwrap();
    let last = t.mean_episode_return();
    // A random policy averages about 22 steps.
    assert!(first < 60.0, "first {first}");
    assert!(last > 150.0, "CartPole did not learn: {first} → {last}");
    let mut action = [0.0];
    t.policy()
        .act_deterministic(&[0.0; 4], &mut action)
        .unwrap();
    assert!(action[0] == 0.0 || action[0] == 1.0);
}

#[test]
fn pendulum_improves_in_a_short_run() {
    let config = TrainerConfig::preset("pendulum").unwrap();
    let mut t = Trainer::new(config, pendulums(8), 3).unwrap();
    let mut history = Vec::new();
    t.train(120_000, &mut |s| {
        history.push(s.mean_episode_return);
        true
    })
    .unwrap();
    let first = history[0];
    let last = *history.last().unwrap();
    assert!(
        last > first + 200.0,
        "Pendulum did not improve: {first} → {last}"
    );
}

#[test]
fn callback_stops_cleanly_and_stats_are_sane() {
    let mut t = Trainer::new(small_config("cartpole"), cartpoles(2), 0).unwrap();
    let mut calls = 0;
    t.train(1_000_000, &mut |s| {
        calls += 1;
        assert_eq!(s.update, 1);
        assert_eq!(s.env_steps, 256);
        assert_eq!(s.mean_reward, 1.0);
        assert!(s.entropy > 0.0 && s.entropy <= 2f64.ln() + 1e-6);
        assert!((0.0..=1.0).contains(&s.clip_fraction));
        assert!(s.learning_rate > 0.0 && s.steps_per_second > 0.0);
        false
    })
    .unwrap();
    assert_eq!(calls, 1);
    assert_eq!(t.env_steps(), 256);
}

/// An environment that emits a NaN observation after a few steps.
struct Broken {
    steps: u32,
}

impl Env for Broken {
    fn observation_size(&self) -> usize {
        2
    }
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous(1)
    }
    fn reset(&mut self, _seed: u64, observation: &mut [f32]) -> aero::Result<()> {
        observation.fill(0.0);
        Ok(())
    }
    fn step(&mut self, _action: &[f32], observation: &mut [f32]) -> aero::Result<Transition> {
        self.steps += 1;
        observation[0] = if self.steps > 10 { f32::NAN } else { 1.0 };
        Ok(Transition {
            reward: 0.0,
            terminated: false,
            truncated: false,
        })
    }
}

#[test]
fn bad_inputs_are_clear_errors() {
    let mut t = Trainer::new(small_config("pendulum"), vec![Broken { steps: 0 }], 0).unwrap();
    let err = t.train(1000, &mut |_| true).unwrap_err();
    assert!(matches!(err, Error::Numerical(_)), "{err}");
    assert!(err.to_string().contains("not finite"), "{err}");

    assert!(Trainer::<CartPole>::new(small_config("cartpole"), vec![], 0).is_err());
    let mut c = small_config("cartpole");
    c.batch_size = 0;
    assert!(matches!(
        Trainer::new(c, cartpoles(1), 0),
        Err(Error::InvalidArgument(_))
    ));

    // Checkpoints: wrong kind, corrupt, truncated.
    let path = temp_path("bad.ckpt");
    let t = Trainer::new(small_config("pendulum"), pendulums(2), 0).unwrap();
    t.save_checkpoint(&path).unwrap();
    let mut other = Trainer::new(small_config("cartpole"), cartpoles(2), 0).unwrap();
    assert!(other.load_checkpoint(&path).is_err());
    let mut fewer = Trainer::new(small_config("pendulum"), pendulums(1), 0).unwrap();
    assert!(fewer.load_checkpoint(&path).is_err());
    let bytes = std::fs::read(&path).unwrap();
    let bad = temp_path("bad2.ckpt");
    let mut same = Trainer::new(small_config("pendulum"), pendulums(2), 0).unwrap();
    for len in [0, 9, bytes.len() / 3, bytes.len() - 2] {
        std::fs::write(&bad, &bytes[..len]).unwrap();
        let err = same.load_checkpoint(&bad).unwrap_err();
        assert!(matches!(err, Error::Format { .. }), "{err}");
    }
    // A policy file is not a checkpoint and vice versa.
    let policy_path = temp_path("p.safetensors");
    t.policy().save(&policy_path).unwrap();
    assert!(matches!(
        same.load_checkpoint(&policy_path),
        Err(Error::Format { .. })
    ));
    assert!(matches!(Policy::load(&path), Err(Error::Format { .. })));
    // After failed loads the trainer still works.
    train_updates(&mut same, 1);
}
