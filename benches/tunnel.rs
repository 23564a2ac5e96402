//! Wind-tunnel throughput (BENCHMARKS.md): the free solver on the `f1` preset at nx = 256 with
//! 2^20 particles (cold beam, the default def, and with 10 % turbulence, which takes the
//! general grid walk), and the collisional solver's particle-steps per second with 2^18
//! particles in flight.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

use aero::model::VoxelModel;
use aero::tunnel::{Solver, Tunnel, TunnelDef};

fn free_solver(c: &mut Criterion) {
    let model = VoxelModel::preset("f1", 256).unwrap();
    let mut group = c.benchmark_group("tunnel_free_f1_nx256");
    group.sample_size(10);
    let particles = 1u32 << 20;
    group.throughput(Throughput::Elements(particles as u64));
    for (name, jitter) in [("cold_beam", 0.0f32), ("jitter_0.1", 0.1)] {
        let def = TunnelDef {
            particles,
            bursts: 1,
            jitter,
            ..TunnelDef::default()
        };
        let mut tunnel = Tunnel::new(&model, &def).unwrap();
        group.bench_function(name, |b| b.iter(|| tunnel.run().unwrap().drag_force));
    }
    group.finish();
}

fn collisional_solver(c: &mut Criterion) {
    let model = VoxelModel::preset("f1", 256).unwrap();
    let particles = 1u32 << 18;
    let def = TunnelDef {
        particles,
        bursts: 1,
        solver: Solver::Collisional,
        ..TunnelDef::default()
    };
    let mut tunnel = Tunnel::new(&model, &def).unwrap();
    let steps = 20u32;
    let mut group = c.benchmark_group("tunnel_collisional_f1_nx256");
    group.sample_size(10);
    // Particle-steps: the whole burst is in flight during the first steps.
    group.throughput(Throughput::Elements(particles as u64 * steps as u64));
    group.bench_function("2^18_particles_20_steps", |b| {
        b.iter_custom(|iters| {
            let mut spent = std::time::Duration::ZERO;
            for _ in 0..iters {
                tunnel.reset();
                tunnel.step(1).unwrap();
                let start = std::time::Instant::now();
                tunnel.step(steps).unwrap();
                spent += start.elapsed();
            }
            spent
        })
    });
    group.finish();
}

criterion_group!(benches, free_solver, collisional_solver);
criterion_main!(benches);
