//! The two ways to run an evaluation: the free solver's parallel one-pass flights, and the
//! time-stepped simulation (with or without particle–particle contacts) for hosts that render
//! frames. Both produce one [`Tally`] per burst.

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};

use rayon::prelude::*;

use super::flight::{emit, fly, Fate, Particle, Tally};
use super::particle_collisions::PairCollider;
use super::scene::Scene;

/// Particles per parallel task; partial sums are combined in task order (determinism).
const CHUNK: usize = 1024;

/// One burst of the free solver: every particle flown to the end, in parallel. Chunks not
/// yet started when `cancel` is set are skipped (the caller then discards the burst).
pub(crate) fn free_burst(
    scene: &Scene,
    seed: u64,
    burst: u64,
    particles: usize,
    heat: &[AtomicU32],
    cancel: &AtomicBool,
) -> Tally {
    let parts: Vec<Tally> = (0..particles.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut tally = Tally::default();
            if cancel.load(Ordering::Relaxed) {
                return tally;
            }
            for k in c * CHUNK..((c + 1) * CHUNK).min(particles) {
                let mut p = emit(scene, seed, burst, k as u64, false, &mut tally);
                fly(
                    scene,
                    &mut p,
                    (f64::INFINITY, scene.free_time_limit),
                    &mut tally,
                    heat,
                );
            }
            tally
        })
        .collect();
    let mut total = Tally::default();
    parts.iter().for_each(|t| total.add(t));
    total
}

/// The state of the time-stepped simulation: the live particles of the current burst.
#[derive(Default)]
pub(crate) struct Stepped {
    pub particles: Vec<Particle>,
    fates: Vec<Fate>,
    /// Bursts finished so far, in order.
    pub finished: Vec<Tally>,
    /// Sums of the burst in flight.
    pub current: Tally,
    in_burst: bool,
    /// Simulated time so far, s.
    pub time: f64,
    collider: PairCollider,
    /// Particle–particle contacts so far.
    pub pair_contacts: u64,
    /// Σ live particles over the steps taken (the stepped solvers' unit of work).
    pub particle_steps: u64,
}

impl Stepped {
    /// Advance by one step of `dt` seconds. `contact_radius` > 0 enables particle–particle
    /// contacts. Does nothing once `bursts` bursts are finished. Fails, changing nothing, when
    /// the burst's particles cannot be allocated.
    pub fn step(
        &mut self,
        scene: &Scene,
        seed: u64,
        bursts: usize,
        particles: usize,
        dt: f64,
        contact_radius: f64,
        heat: &[AtomicU32],
    ) -> crate::Result<()> {
        if self.finished.len() >= bursts {
            return Ok(());
        }
        if !self.in_burst {
            let burst = self.finished.len() as u64;
            self.particles.clear();
            crate::memory::reserve(&mut self.particles, particles, "the burst's particles")?;
            crate::memory::reserve(&mut self.fates, particles, "the particle fates")?;
            let current = &mut self.current;
            self.particles
                .extend((0..particles as u64).map(|k| emit(scene, seed, burst, k, true, current)));
            self.in_burst = true;
        }
        self.particle_steps += self.particles.len() as u64;
        self.fates.clear();
        self.fates.resize(self.particles.len(), Fate::Flying);
        let parts: Vec<Tally> = self
            .particles
            .par_chunks_mut(CHUNK)
            .zip(self.fates.par_chunks_mut(CHUNK))
            .map(|(ps, fates)| {
                let mut tally = Tally::default();
                for (p, fate) in ps.iter_mut().zip(fates.iter_mut()) {
                    *fate = fly(scene, p, (dt, scene.stepped_time_limit), &mut tally, heat);
                }
                tally
            })
            .collect();
        parts.iter().for_each(|t| self.current.add(t));
        let mut k = 0;
        let fates = &self.fates;
        self.particles.retain(|_| {
            k += 1;
            fates[k - 1] == Fate::Flying
        });
        if contact_radius > 0.0 {
            self.pair_contacts += self.collider.resolve(
                &mut self.particles,
                contact_radius,
                scene.restitution,
                (scene.min.y, scene.max.y),
                (scene.min.z, scene.max.z),
            );
        }
        self.time += dt;
        if self.particles.is_empty() {
            self.finished.push(std::mem::take(&mut self.current));
            self.in_burst = false;
        }
        Ok(())
    }

    /// True when every burst has finished.
    pub fn done(&self, bursts: usize) -> bool {
        self.finished.len() >= bursts
    }
}
