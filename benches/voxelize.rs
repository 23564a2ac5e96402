//! Voxelising a 200k-triangle car-like mesh at nx = 256 (one ray per column, and 2 x 2).

use aero::model::mesh::{voxelize_triangles, MeshOptions};
use criterion::{criterion_group, criterion_main, Criterion};

/// A closed, car-like body (an ellipsoid with a cabin bulge): `nu x nv` quads, 2·nu·nv
/// triangles, aero axes, metres.
fn car_mesh(nu: usize, nv: usize) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let (a, b, c) = (2.3f32, 0.95f32, 0.62f32);
    let mut vertices = Vec::with_capacity(nu * (nv + 1));
    for iv in 0..=nv {
        let theta = std::f32::consts::PI * iv as f32 / nv as f32; // 0 = nose, π = tail
        for iu in 0..nu {
            let phi = std::f32::consts::TAU * iu as f32 / nu as f32;
            let x = -a * theta.cos();
            let r = theta.sin();
            let y = b * r * phi.cos();
            let mut z = c * r * phi.sin();
            if z > 0.0 {
                z *= 1.0 + 0.6 * (-((x - 0.3) / 0.9).powi(2)).exp();
            }
            vertices.push([x, y, z + c]);
        }
    }
    let mut indices = Vec::with_capacity(2 * nu * nv);
    for iv in 0..nv {
        for iu in 0..nu {
            let p = |v: usize, u: usize| (v * nu + u % nu) as u32;
            let (q00, q01, q10, q11) = (p(iv, iu), p(iv, iu + 1), p(iv + 1, iu), p(iv + 1, iu + 1));
            indices.push([q00, q10, q11]);
            indices.push([q00, q11, q01]);
        }
    }
    (vertices, indices)
}

fn bench_voxelize(c: &mut Criterion) {
    let (vertices, indices) = car_mesh(500, 200);
    assert_eq!(indices.len(), 200_000);
    let mut group = c.benchmark_group("voxelize");
    group.sample_size(10);
    for k in [1usize, 2] {
        let options = MeshOptions {
            nx: 256,
            supersample: k,
            ..MeshOptions::default()
        };
        group.bench_function(format!("200k_triangles_nx256_ss{k}"), |bench| {
            bench.iter(|| voxelize_triangles(&vertices, &indices, &options).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, bench_voxelize);
criterion_main!(benches);
