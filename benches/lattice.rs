//! Lattice-Boltzmann throughput (BENCHMARKS.md): cell updates per second of one time step on
//! a periodic box of 256 x 128 x 128 cells (4.2 M cells, 341 MB of D3Q19 populations), D3Q19
//! (the tunnel's regularised collision and TRT) and D3Q27, with the Smagorinsky model as the
//! tunnel runs it, and the machine's copy bandwidth, which bounds any streaming kernel: a
//! D3Q19 FP32 update moves 152 bytes.
//! `scripts/lbm_speed.py` runs lbmpy's D3Q19 kernel on the same box beside it. The step runs
//! the kernel the CPU supports best; `AERO_LATTICE_KERNEL=baseline` measures the baseline one.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};

use aero::flow::{Collision, Domain, Lattice, Relaxation, Velocities};
use rayon::prelude::*;

const BOX: [usize; 3] = [256, 128, 128];

fn copy_bandwidth(c: &mut Criterion) {
    // 256 MB each way: read + write bytes per second, on as many threads as the step uses
    // (one thread's copy reaches only about two thirds of this machine's bandwidth).
    let n = 64 << 20;
    let src = vec![1.0f32; n];
    let mut dst = vec![0.0f32; n];
    let chunk = 1 << 20;
    let mut group = c.benchmark_group("lattice");
    group.sample_size(10);
    group.throughput(Throughput::Bytes((2 * n * 4) as u64));
    group.bench_function("copy_bandwidth_256MB", |b| {
        b.iter(|| {
            dst.par_chunks_mut(chunk)
                .zip(black_box(&src).par_chunks(chunk))
                .for_each(|(d, s)| d.copy_from_slice(s));
            black_box(dst[n / 2])
        })
    });
    group.finish();
}

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("lattice");
    group.sample_size(10);
    let cells = (BOX[0] * BOX[1] * BOX[2]) as u64;
    group.throughput(Throughput::Elements(cells));
    for (name, velocities, collision) in [
        (
            "d3q19_regularised_smagorinsky_4M",
            Velocities::D3Q19,
            Collision::Regularised,
        ),
        (
            "d3q19_trt_smagorinsky_4M",
            Velocities::D3Q19,
            Collision::Trt,
        ),
        (
            "d3q27_regularised_smagorinsky_4M",
            Velocities::D3Q27,
            Collision::Regularised,
        ),
    ] {
        let d = Domain::periodic(BOX);
        let relax = Relaxation::for_viscosity(1e-4, 0.16).with(collision);
        let mut lattice = Lattice::new(velocities, &d, relax, [0.05, 0.01, 0.0]).unwrap();
        eprintln!(
            "{name}: {:.1} bytes per cell, {} kernel",
            lattice.bytes_per_cell(),
            lattice.instruction_set()
        );
        group.bench_function(name, |b| b.iter(|| lattice.step().bounced));
    }
    group.finish();
}

criterion_group!(benches, copy_bandwidth, step);
criterion_main!(benches);
