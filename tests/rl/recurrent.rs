//! Recurrent PPO: determinism across thread counts, exact checkpoint resume with the
//! memories, recurrent policies acting with memory and saved / loaded, and learning
//! CartPole without velocities, which needs memory.

use aero::rl::{CartPoleNoVel, Env, Pendulum, Policy, Trainer, TrainerConfig};

fn temp_path(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("aero-rl-recurrent-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn small_recurrent(preset: &str) -> TrainerConfig {
    let mut c = TrainerConfig::preset(preset).unwrap();
    c.buffer_size = 240;
    c.batch_size = 64;
    c.num_epoch = 2;
    c.hidden_units = 16;
    c.time_horizon = 20;
    c.memory_size = 12;
    c.sequence_length = 16;
    c.max_steps = 20_000;
    c
}

fn novels(n: usize) -> Vec<CartPoleNoVel> {
    (0..n).map(|_| CartPoleNoVel::new()).collect()
}

fn pendulums(n: usize) -> Vec<Pendulum> {
    (0..n).map(|_| Pendulum::new()).collect()
}

fn train_updates<E: Env>(t: &mut Trainer<E>, updates: u64) {
    let target = t.env_steps() + updates * t.steps_per_update();
    t.train(target, &mut |_| true).unwrap();
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// Every parameter of the policy, bitwise (encoder, LSTM, head, log-std, normaliser).
fn weights(p: &Policy) -> Vec<u32> {
    let mut w: Vec<u32> = Vec::new();
    for l in &p.actor.layers {
        w.extend(l.weight.iter().chain(&l.bias).map(|v| v.to_bits()));
    }
    let m = p.memory.as_ref().expect("a recurrent policy");
    for t in m.tensors() {
        w.extend(t.iter().map(|v| v.to_bits()));
    }
    w.extend(p.log_std.iter().map(|v| v.to_bits()));
    w.extend(p.normaliser.mean.iter().map(|v| v.to_bits()));
    w
}

#[test]
fn same_seed_same_run_for_any_thread_count() {
    let run = |threads: usize, seed: u64| {
        in_pool(threads, || {
            let mut t = Trainer::new(small_recurrent("pendulum"), pendulums(3), seed).unwrap();
            train_updates(&mut t, 3);
            weights(&t.policy())
        })
    };
    let one = run(1, 5);
    assert_eq!(one, run(2, 5));
    assert_eq!(one, run(3, 5));
    assert_ne!(one, run(1, 6));
}

#[test]
fn checkpoint_resume_is_bit_identical_with_memory() {
    let config = small_recurrent("cartpole-lstm");
    let mut straight = Trainer::new(config.clone(), novels(3), 42).unwrap();
    train_updates(&mut straight, 6);

    let path = temp_path("resume-novel.ckpt");
    let mut first = Trainer::new(config.clone(), novels(3), 42).unwrap();
    train_updates(&mut first, 3);
    first.save_checkpoint(&path).unwrap();
    drop(first);
    let mut resumed = Trainer::new(config, novels(3), 7).unwrap();
    resumed.load_checkpoint(&path).unwrap();
    train_updates(&mut resumed, 3);
    assert_eq!(weights(&straight.policy()), weights(&resumed.policy()));
    assert_eq!(straight.episodes(), resumed.episodes());
    assert_eq!(
        straight.mean_episode_return().to_bits(),
        resumed.mean_episode_return().to_bits()
    );

    // A feed-forward trainer cannot take a recurrent checkpoint's networks silently: the
    // checkpoint's configuration (with its memory) replaces the trainer's.
    let mut other = Trainer::new(small_recurrent("cartpole"), novels(3), 1).unwrap();
    other.load_checkpoint(&path).unwrap();
    assert_eq!(other.config().memory_size, 12);
}

#[test]
fn recurrent_policy_acts_with_memory_and_round_trips() {
    let mut t = Trainer::new(small_recurrent("cartpole-lstm"), novels(2), 3).unwrap();
    train_updates(&mut t, 2);
    let p = t.policy();
    assert_eq!(p.memory_size(), 12);
    let obs = [0.01f32, -0.02];
    let mut out = [0.0f32; 2];
    let err = p.actor_output(&obs, &mut out).unwrap_err().to_string();
    assert!(err.contains("recurrent"), "{err}");
    let mut action = [0.0f32];
    assert!(p.act_deterministic(&obs, &mut action).is_err());

    // The memory carries information: the same observation after different histories gives
    // different outputs, and zero memory is the start of an episode.
    let (mut m1, mut m2) = (vec![0.0f32; 12], vec![0.0f32; 12]);
    let zero = vec![0.0f32; 12];
    p.actor_output_with_memory(&obs, &zero, &mut m1, &mut out)
        .unwrap();
    let first = out;
    p.actor_output_with_memory(&[0.3, 0.1], &zero, &mut m2, &mut out)
        .unwrap();
    let mut m3 = vec![0.0f32; 12];
    p.actor_output_with_memory(&obs, &m2, &mut m3, &mut out)
        .unwrap();
    assert_ne!(first, out);
    assert_ne!(m1, zero);

    let path = temp_path("recurrent.safetensors");
    p.save(&path).unwrap();
    let back = Policy::load(&path).unwrap();
    assert_eq!(back, p);
    let bad = vec![0.0f32; 11];
    assert!(back
        .actor_output_with_memory(&obs, &bad, &mut m1, &mut out)
        .is_err());
    let nan = vec![f32::NAN; 12];
    assert!(back
        .actor_output_with_memory(&obs, &nan, &mut m1, &mut out)
        .is_err());
}

#[test]
fn bad_memory_settings_are_clear_errors() {
    let mut c = small_recurrent("cartpole-lstm");
    c.memory_size = 7;
    let e = Trainer::new(c, novels(1), 0).err().unwrap().to_string();
    assert!(e.contains("memory_size"), "{e}");
    let mut c = small_recurrent("cartpole-lstm");
    c.sequence_length = 0;
    let e = Trainer::new(c, novels(1), 0).err().unwrap().to_string();
    assert!(e.contains("sequence_length"), "{e}");
    let mut c = small_recurrent("cartpole-lstm");
    c.sequence_length = 24;
    let e = Trainer::new(c, novels(1), 0).err().unwrap().to_string();
    assert!(e.contains("multiple of sequence_length"), "{e}");
}

#[test]
fn memory_learns_cartpole_without_velocities() {
    // 40 k steps (linear schedules over 200 k) of the recurrent preset and of the same PPO
    // without memory: positions alone do not tell which way the pole is falling.
    let run = |preset: &str| {
        let mut c = TrainerConfig::preset(preset).unwrap();
        c.max_steps = 200_000;
        let mut t = Trainer::new(c, novels(8), 1).unwrap();
        t.train(40_000, &mut |_| true).unwrap();
        t.mean_episode_return()
    };
    let (with_memory, without) = (run("cartpole-lstm"), run("cartpole"));
    assert!(without < 80.0, "memoryless mean return {without}");
    assert!(
        with_memory > 100.0 && with_memory > 2.0 * without,
        "with memory {with_memory}, without {without}"
    );
}
