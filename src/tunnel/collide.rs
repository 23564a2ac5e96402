//! Particle–particle hard-sphere contacts for the collisional solver: a hashed uniform grid
//! (cell = contact diameter) finds candidate pairs in parallel; contacts are then resolved in
//! a fixed order, each particle at most once per step, so the result does not depend on
//! threads.

use rayon::prelude::*;

use super::flight::Particle;

/// Reusable buffers of the broad phase (sized at the first step, then reused).
#[derive(Default)]
pub(crate) struct PairCollider {
    bucket_of: Vec<u32>,
    bucket_start: Vec<u32>,
    sorted: Vec<u32>,
    used: Vec<bool>,
}

const CHUNK: usize = 2048;

/// The own cell first, then 13 neighbours such that no cell's opposite is also listed.
const HALF_SHELL: [[i64; 3]; 14] = [
    [0, 0, 0],
    [1, 0, 0],
    [-1, 1, 0],
    [0, 1, 0],
    [1, 1, 0],
    [-1, -1, 1],
    [0, -1, 1],
    [1, -1, 1],
    [-1, 0, 1],
    [0, 0, 1],
    [1, 0, 1],
    [-1, 1, 1],
    [0, 1, 1],
    [1, 1, 1],
];

impl PairCollider {
    /// Resolve contacts between spheres of `radius` with restitution `e`; returns how many.
    pub fn resolve(&mut self, particles: &mut [Particle], radius: f64, e: f64) -> u64 {
        let n = particles.len();
        if n < 2 || radius <= 0.0 {
            return 0;
        }
        let cell = 2.0 * radius;
        let buckets = (2 * n).next_power_of_two();
        let mask = (buckets - 1) as u64;
        let key = |p: &Particle| -> [i64; 3] {
            [
                (p.pos.x / cell).floor() as i64,
                (p.pos.y / cell).floor() as i64,
                (p.pos.z / cell).floor() as i64,
            ]
        };
        let hash = |c: [i64; 3]| -> u32 {
            let packed = (c[0] as u64 & 0x1f_ffff)
                | (c[1] as u64 & 0x1f_ffff) << 21
                | (c[2] as u64 & 0x1f_ffff) << 42;
            (super::rng::mix(packed) & mask) as u32
        };
        self.bucket_of.clear();
        self.bucket_of
            .par_extend(particles.par_iter().map(|p| hash(key(p))));
        self.bucket_start.clear();
        self.bucket_start.resize(buckets + 1, 0);
        for &b in &self.bucket_of {
            self.bucket_start[b as usize + 1] += 1;
        }
        for b in 0..buckets {
            self.bucket_start[b + 1] += self.bucket_start[b];
        }
        self.sorted.clear();
        self.sorted.resize(n, 0);
        let mut fill = self.bucket_start.clone();
        for (i, &b) in self.bucket_of.iter().enumerate() {
            self.sorted[fill[b as usize] as usize] = i as u32;
            fill[b as usize] += 1;
        }
        let (starts, sorted) = (&self.bucket_start, &self.sorted);
        let view: &[Particle] = particles;
        let limit = cell * cell;
        let pairs: Vec<(u32, u32)> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut out = Vec::new();
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    let pi = &view[i];
                    let k = key(pi);
                    // Own cell (partners after i) and the 13 cells of the forward half-shell:
                    // every pair of neighbouring cells is visited from exactly one side.
                    for (o, &[dx, dy, dz]) in HALF_SHELL.iter().enumerate() {
                        let b = hash([k[0] + dx, k[1] + dy, k[2] + dz]) as usize;
                        for &j in &sorted[starts[b] as usize..starts[b + 1] as usize] {
                            if o == 0 && j as usize <= i {
                                continue;
                            }
                            let pj = &view[j as usize];
                            let d = pj.pos - pi.pos;
                            if d.norm_sq() < limit && (pj.vel - pi.vel).dot(d) < 0.0 {
                                out.push((i.min(j as usize) as u32, i.max(j as usize) as u32));
                            }
                        }
                    }
                }
                out.sort_unstable();
                out
            })
            .flatten_iter()
            .collect();
        self.used.clear();
        self.used.resize(n, false);
        let mut count = 0;
        for (i, j) in pairs {
            let (i, j) = (i as usize, j as usize);
            if self.used[i] || self.used[j] {
                continue;
            }
            self.used[i] = true;
            self.used[j] = true;
            let d = particles[j].pos - particles[i].pos;
            let dist = d.norm();
            if dist <= 0.0 {
                continue;
            }
            let normal = d * (1.0 / dist);
            let closing = (particles[j].vel - particles[i].vel).dot(normal);
            // Equal masses: each gets half of the (1 + e) normal impulse.
            let dv = normal * (0.5 * (1.0 + e) * closing);
            particles[i].vel = particles[i].vel + dv;
            particles[j].vel = particles[j].vel - dv;
            count += 1;
        }
        count
    }
}
