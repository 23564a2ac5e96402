//! Particle–particle hard-sphere contacts for the collisional solver.
//!
//! Broad phase: particles are binned into columns across the flow (y–z cells at least one
//! contact diameter wide, coarser when that would mean far more columns than particles), each
//! column sorted along x; a two-pointer sweep over a column and its four forward neighbours
//! finds every pair closer than a diameter. The particles themselves are kept in that order,
//! so memory is walked sequentially. Contacts are resolved in a fixed order, each
//! particle at most once per step, so the result does not depend on threads.

use rayon::prelude::*;

use super::flight::Particle;

/// Reusable buffers of the broad phase (sized at the first step, then reused).
#[derive(Default)]
pub(crate) struct PairCollider {
    column_of: Vec<u32>,
    column_start: Vec<u32>,
    order: Vec<u32>,
    scratch: Vec<Particle>,
    used: Vec<bool>,
}

/// Columns per parallel task.
const COLUMNS_PER_TASK: usize = 256;

/// Forward neighbours (dy, dz) of a column: with the column itself, every pair of adjacent
/// columns is swept from exactly one side.
const FORWARD: [(i64, i64); 4] = [(0, 1), (1, -1), (1, 0), (1, 1)];

impl PairCollider {
    /// Resolve contacts between spheres of `radius` with restitution `e` inside the box
    /// `y ∈ [y0, y1], z ∈ [z0, z1]` (particles outside are binned at its edge); returns how
    /// many contacts were resolved.
    pub fn resolve(
        &mut self,
        particles: &mut [Particle],
        radius: f64,
        e: f64,
        y: (f64, f64),
        z: (f64, f64),
    ) -> u64 {
        if particles.len() < 2 || radius <= 0.0 {
            return 0;
        }
        let pairs = self.candidate_pairs(particles, radius, y, z);
        self.used.clear();
        self.used.resize(particles.len(), false);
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

    /// Reorders `particles` by column across the flow and by x within each column (stable,
    /// so deterministic; nearly sorted from one step to the next, so cheap and cache-friendly),
    /// then returns every pair `(i, j)`, `i < j` of the new order, closer than `2·radius` and
    /// approaching, in a fixed order.
    fn candidate_pairs(
        &mut self,
        particles: &mut [Particle],
        radius: f64,
        (y0, y1): (f64, f64),
        (z0, z1): (f64, f64),
    ) -> Vec<(u32, u32)> {
        let n = particles.len();
        let diameter = 2.0 * radius;
        // Column side: at least a diameter, and no more than ~4 columns per particle.
        let area = ((y1 - y0) * (z1 - z0)).max(diameter * diameter);
        let side = diameter.max((area / (4.0 * n as f64)).sqrt());
        let ny = (((y1 - y0) / side).ceil() as i64).max(1);
        let nz = (((z1 - z0) / side).ceil() as i64).max(1);
        let columns = (ny * nz) as usize;
        self.column_of.clear();
        self.column_of.par_extend(particles.par_iter().map(|p| {
            // Truncation of a non-negative value is its floor (and needs no libm call).
            let cy = (((p.pos.y - y0) / side).max(0.0) as i64).min(ny - 1);
            let cz = (((p.pos.z - z0) / side).max(0.0) as i64).min(nz - 1);
            (cy * nz + cz) as u32
        }));
        self.column_start.clear();
        self.column_start.resize(columns + 1, 0);
        for &c in &self.column_of {
            self.column_start[c as usize + 1] += 1;
        }
        for c in 0..columns {
            self.column_start[c + 1] += self.column_start[c];
        }
        self.order.clear();
        self.order.resize(n, 0);
        let mut fill = self.column_start[..columns].to_vec();
        for (i, &c) in self.column_of.iter().enumerate() {
            self.order[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        self.scratch.clear();
        self.scratch
            .par_extend(self.order.par_iter().map(|&i| particles[i as usize]));
        particles.copy_from_slice(&self.scratch);
        let starts = &self.column_start;
        {
            let mut rest: &mut [Particle] = particles;
            let mut slices = Vec::with_capacity(columns);
            for c in 0..columns {
                let (head, tail) = rest.split_at_mut((starts[c + 1] - starts[c]) as usize);
                if head.len() > 1 {
                    slices.push(head);
                }
                rest = tail;
            }
            slices
                .par_iter_mut()
                .for_each(|s| s.sort_by(|a, b| a.pos.x.total_cmp(&b.pos.x)));
        }
        let view: &[Particle] = particles;
        let range = |c: i64| starts[c as usize] as usize..starts[c as usize + 1] as usize;
        let limit = diameter * diameter;
        (0..columns.div_ceil(COLUMNS_PER_TASK))
            .into_par_iter()
            .map(|task| {
                let mut out = Vec::new();
                let mut test = |a: usize, b: usize| {
                    let (pa, pb) = (&view[a], &view[b]);
                    let d = pb.pos - pa.pos;
                    if d.norm_sq() < limit && (pb.vel - pa.vel).dot(d) < 0.0 {
                        out.push((a.min(b) as u32, a.max(b) as u32));
                    }
                };
                for c in task * COLUMNS_PER_TASK..((task + 1) * COLUMNS_PER_TASK).min(columns) {
                    let own = range(c as i64);
                    if own.is_empty() {
                        continue;
                    }
                    for a in own.clone() {
                        let xa = view[a].pos.x;
                        for b in a + 1..own.end {
                            if view[b].pos.x - xa >= diameter {
                                break;
                            }
                            test(a, b);
                        }
                    }
                    let (cy, cz) = (c as i64 / nz, c as i64 % nz);
                    for (dy, dz) in FORWARD {
                        let (ey, ez) = (cy + dy, cz + dz);
                        if ey < 0 || ey >= ny || ez < 0 || ez >= nz {
                            continue;
                        }
                        let other = range(ey * nz + ez);
                        let mut first = other.start;
                        for a in own.clone() {
                            let xa = view[a].pos.x;
                            while first < other.end && view[first].pos.x <= xa - diameter {
                                first += 1;
                            }
                            for b in first..other.end {
                                if view[b].pos.x - xa >= diameter {
                                    break;
                                }
                                test(a, b);
                            }
                        }
                    }
                }
                out.sort_unstable();
                out
            })
            .flatten_iter()
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tunnel::vec3::Vec3;

    fn particle(x: f64, y: f64, z: f64, vx: f64) -> Particle {
        Particle {
            pos: Vec3::new(x, y, z),
            vel: Vec3::new(vx, 0.0, 0.0),
            age: 0.0,
            touched: false,
        }
    }

    #[test]
    fn head_on_pair_exchanges_velocity_when_elastic() {
        let mut ps = vec![
            particle(0.0, 0.5, 0.5, 1.0),
            particle(0.015, 0.5, 0.5, -1.0),
            particle(3.0, 0.9, 0.1, 1.0),
        ];
        let n = PairCollider::default().resolve(&mut ps, 0.01, 1.0, (0.0, 1.0), (0.0, 1.0));
        assert_eq!(n, 1);
        assert!((ps[0].vel.x + 1.0).abs() < 1e-12 && (ps[1].vel.x - 1.0).abs() < 1e-12);
        assert_eq!(ps[2].vel.x, 1.0);
    }

    #[test]
    fn finds_pairs_across_columns_like_brute_force() {
        let mut rng = crate::rng::SplitMix::keyed(3, 0, 0);
        let mut ps: Vec<Particle> = (0..3000)
            .map(|_| {
                let mut p = particle(rng.next_f64(), rng.next_f64(), rng.next_f64(), 0.0);
                p.vel = Vec3::new(rng.normal(), rng.normal(), rng.normal());
                p
            })
            .collect();
        let r = 0.01;
        let mut brute = Vec::new();
        for i in 0..ps.len() {
            for j in i + 1..ps.len() {
                let d = ps[j].pos - ps[i].pos;
                if d.norm_sq() < 4.0 * r * r && (ps[j].vel - ps[i].vel).dot(d) < 0.0 {
                    brute.push((i as u32, j as u32));
                }
            }
        }
        assert!(brute.len() > 5);
        let mut reordered = ps.clone();
        let found =
            PairCollider::default().candidate_pairs(&mut reordered, r, (0.0, 1.0), (0.0, 1.0));
        // Map the pairs back to the original indices through the (unique) positions.
        let index_of = |p: &Particle| ps.iter().position(|q| q.pos == p.pos).unwrap() as u32;
        let mut found: Vec<(u32, u32)> = found
            .iter()
            .map(|&(a, b)| {
                let (a, b) = (
                    index_of(&reordered[a as usize]),
                    index_of(&reordered[b as usize]),
                );
                (a.min(b), a.max(b))
            })
            .collect();
        found.sort_unstable();
        assert_eq!(found, brute);
        // Each particle takes part in at most one contact per step.
        let resolved = PairCollider::default().resolve(&mut ps, r, 1.0, (0.0, 1.0), (0.0, 1.0));
        assert!(resolved > 0 && resolved as usize <= brute.len());
    }
}
