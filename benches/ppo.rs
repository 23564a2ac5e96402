//! PPO speed: one update on the paper's default configuration (buffer 10240, minibatch 1024,
//! 2 × 128 swish, 133 observations, 128 continuous actions), and end-to-end CartPole training
//! with the `cartpole` preset (environment steps per second, rollout + updates).
//!
//! `cargo bench --bench ppo`

use std::time::Instant;

use aero::rl::{ActionSpace, CartPole, Env, Trainer, TrainerConfig, Transition};
use criterion::{criterion_group, Criterion};

/// A cheap environment with the design environment's sizes: the observation drifts with the
/// action, the reward prefers small actions. Episodes last 64 steps.
struct Synthetic {
    state: Vec<f32>,
    step: u32,
}

const OBS: usize = 133;
const ACT: usize = 128;

impl Env for Synthetic {
    fn observation_size(&self) -> usize {
        OBS
    }
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous(ACT)
    }
    fn reset(&mut self, seed: u64, observation: &mut [f32]) -> aero::Result<()> {
        for (k, s) in self.state.iter_mut().enumerate() {
            *s = ((seed.wrapping_mul(2654435761).wrapping_add(k as u64) % 1000) as f32) / 1000.0;
        }
        self.step = 0;
        observation.copy_from_slice(&self.state);
        Ok(())
    }
    fn step(&mut self, action: &[f32], observation: &mut [f32]) -> aero::Result<Transition> {
        for (s, a) in self.state.iter_mut().zip(action) {
            *s = 0.9 * *s + 0.1 * a;
        }
        self.step += 1;
        observation.copy_from_slice(&self.state);
        let reward = -action.iter().map(|a| a * a).sum::<f32>() / ACT as f32;
        Ok(Transition {
            reward,
            terminated: false,
            truncated: self.step >= 64,
        })
    }
}

fn paper_trainer() -> Trainer<Synthetic> {
    let envs = (0..8)
        .map(|_| Synthetic {
            state: vec![0.0; OBS],
            step: 0,
        })
        .collect();
    let mut t = Trainer::new(TrainerConfig::default(), envs, 1).expect("trainer");
    t.update_once().expect("first update");
    t
}

fn bench_update(c: &mut Criterion) {
    let mut group = c.benchmark_group("ppo_update");
    group.sample_size(10);
    let mut trainer = paper_trainer();
    group.bench_function("paper_default_optimise", |b| {
        b.iter(|| trainer.optimise_last_buffer().expect("update"))
    });
    group.bench_function("paper_default_collect_and_optimise", |b| {
        b.iter(|| trainer.update_once().expect("update"))
    });
    group.finish();
}

/// End-to-end CartPole: train 100k steps with the `cartpole` preset and 8 envs, three times.
fn cartpole_end_to_end() {
    let steps = 100_000;
    let mut rates = Vec::new();
    for seed in 0..3 {
        let config = TrainerConfig::preset("cartpole").expect("preset");
        let envs = (0..8).map(|_| CartPole::new()).collect();
        let start = Instant::now();
        let mut t = Trainer::new(config, envs, seed).expect("trainer");
        t.train(steps, &mut |_| true).expect("train");
        let seconds = start.elapsed().as_secs_f64();
        let rate = t.env_steps() as f64 / seconds;
        println!(
            "cartpole_end_to_end seed {seed}: {} steps in {seconds:.2} s = {rate:.0} steps/s \
             (mean return of the last 100 episodes {:.1})",
            t.env_steps(),
            t.mean_episode_return()
        );
        rates.push(rate);
    }
    rates.sort_by(f64::total_cmp);
    println!(
        "cartpole_end_to_end median: {:.0} env steps/s ({} rayon threads)",
        rates[1],
        rayon::current_num_threads()
    );
}

criterion_group!(benches, bench_update);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    cartpole_end_to_end();
}
