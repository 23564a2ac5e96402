//! One particle's flight: straight lines between events (car contact, floor, exit). Exact in
//! time, so the free solver needs no time step and the stepped one only bounds each leg.

use std::sync::atomic::{AtomicU32, Ordering};

use super::scene::Scene;
use super::vec3::Vec3;
use crate::rng::SplitMix;

/// A live particle.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Particle {
    /// Centre, m.
    pub pos: Vec3,
    /// Velocity, m/s.
    pub vel: Vec3,
    /// Time since emission, s.
    pub age: f64,
    /// Touched the car at least once.
    pub touched: bool,
}

/// Sums over a set of particles, per unit particle mass (every parcel has the same mass).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Tally {
    /// Σ (v_before − v_after) over car contacts: momentum given to the car / m, m/s.
    pub impulse: Vec3,
    /// Σ ½|v|² at emission / m, J/kg.
    pub ke_in: f64,
    /// Σ ½|v|² at exit / m, J/kg.
    pub ke_out: f64,
    pub collisions: u64,
    pub emitted: u64,
    pub hit: u64,
    pub exited: u64,
    pub absorbed: u64,
}

impl Tally {
    pub fn add(&mut self, o: &Tally) {
        self.impulse = self.impulse + o.impulse;
        self.ke_in += o.ke_in;
        self.ke_out += o.ke_out;
        self.collisions += o.collisions;
        self.emitted += o.emitted;
        self.hit += o.hit;
        self.exited += o.exited;
        self.absorbed += o.absorbed;
    }
}

/// What became of a particle at the end of a flight leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Fate {
    Flying,
    Exited,
    Absorbed,
}

/// Contacts one particle may make before it counts as trapped (absorbed).
const MAX_CONTACTS: u32 = 10_000;

/// Particle `index` of burst `burst`: uniform over the inlet window, on the inlet plane
/// (`in_slab = false`) or spread over the burst's slab upstream of it (`in_slab = true`).
pub(crate) fn emit(
    scene: &Scene,
    seed: u64,
    burst: u64,
    index: u64,
    in_slab: bool,
    tally: &mut Tally,
) -> Particle {
    let mut rng = SplitMix::keyed(seed, burst, index);
    let y = scene.inlet_y.0 + rng.next_f64() * (scene.inlet_y.1 - scene.inlet_y.0);
    let z = scene.inlet_z.0 + rng.next_f64() * (scene.inlet_z.1 - scene.inlet_z.0);
    let depth = rng.next_f64() * scene.slab_length;
    let mut vel = scene.inflow;
    if scene.jitter > 0.0 {
        vel = vel + Vec3::new(rng.normal(), rng.normal(), rng.normal()) * scene.jitter;
    }
    let x = if in_slab {
        scene.min.x - depth
    } else {
        scene.min.x
    };
    tally.emitted += 1;
    tally.ke_in += 0.5 * vel.norm_sq();
    Particle {
        pos: Vec3::new(x, y, z),
        vel,
        age: 0.0,
        touched: false,
    }
}

/// Fly `p` for at most `budget` seconds (∞ = until it leaves or stops); a particle older
/// than `time_limit` seconds counts as absorbed.
pub(crate) fn fly(
    scene: &Scene,
    p: &mut Particle,
    (budget, time_limit): (f64, f64),
    tally: &mut Tally,
    heat: &[AtomicU32],
) -> Fate {
    let mut remaining = budget;
    let mut contacts = 0u32;
    let eps = 1e-9 * scene.body.grid().dx;
    loop {
        let t_exit = scene.exit_time(p.pos, p.vel);
        let t_floor = if p.vel.z < 0.0 {
            ((p.pos.z - scene.radius) / -p.vel.z).max(0.0)
        } else {
            f64::INFINITY
        };
        let horizon = t_exit.min(t_floor).min(remaining).min(time_limit - p.age);
        let hit = scene.body.first_hit(p.pos, p.vel, horizon);
        let t = hit.map_or(horizon, |h| h.t);
        p.pos = p.pos.along(p.vel, t);
        p.age += t;
        remaining -= t;
        if let Some(hit) = hit {
            let vn = hit.normal * p.vel.dot(hit.normal);
            let vt = p.vel - vn;
            let after = vt * (1.0 - scene.friction) - vn * scene.restitution;
            tally.impulse = tally.impulse + (p.vel - after);
            tally.collisions += 1;
            heat[hit.column].fetch_add(1, Ordering::Relaxed);
            if !p.touched {
                p.touched = true;
                tally.hit += 1;
            }
            p.vel = after;
            p.pos = p.pos + hit.normal * eps;
            contacts += 1;
            if p.vel.norm() < scene.stop_speed || contacts >= MAX_CONTACTS {
                tally.absorbed += 1;
                return Fate::Absorbed;
            }
        } else if t >= t_exit {
            tally.exited += 1;
            tally.ke_out += 0.5 * p.vel.norm_sq();
            return Fate::Exited;
        } else if t >= t_floor {
            p.vel.z = -p.vel.z; // the tunnel floor is a mirror: no momentum to the car
            p.pos.z = scene.radius + eps;
        } else if p.age >= time_limit {
            tally.absorbed += 1;
            return Fate::Absorbed;
        } else {
            return Fate::Flying;
        }
    }
}
