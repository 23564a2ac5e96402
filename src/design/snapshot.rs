//! Bit-exact little-endian encoding of the design layer's state (the design environment's
//! snapshots, the search checkpoints), for checkpoints that resume exactly.

use super::objective::Ratios;
use crate::tunnel::Metrics;
use crate::{Error, Result};

/// Little-endian writer.
#[derive(Default)]
pub(super) struct Writer(pub Vec<u8>);

impl Writer {
    pub fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    pub fn f32s(&mut self, v: &[f32]) {
        self.u64(v.len() as u64);
        for x in v {
            self.0.extend_from_slice(&x.to_bits().to_le_bytes());
        }
    }
    pub fn ratios(&mut self, r: &Ratios) {
        for v in [r.drag, r.kinetic_energy, r.collision_count, r.heightmap_sum] {
            self.f64(v);
        }
    }
    pub fn metrics(&mut self, m: &Metrics) {
        for v in [
            m.drag_force,
            m.lift_force,
            m.side_force,
            m.drag_force_stderr,
            m.drag_coefficient,
            m.frontal_area,
            m.kinetic_energy,
            m.kinetic_energy_ratio,
            m.collision_count,
        ] {
            self.f64(v);
        }
        for v in [
            m.collisions,
            m.particles_emitted,
            m.particles_hit,
            m.particles_exited,
            m.particles_absorbed,
        ] {
            self.u64(v);
        }
        self.f64(m.heightmap_sum);
        self.f64(m.simulated_time);
    }
}

/// Little-endian reader; every read checks the length.
pub(super) struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

/// The error of a snapshot that ends early or holds what no writer wrote.
pub(super) fn truncated() -> Error {
    Error::invalid("design environment snapshot is truncated or corrupt")
}

impl<'a> Reader<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes, at: 0 }
    }
    pub fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.at.checked_add(n).ok_or_else(truncated)?;
        let s = self.bytes.get(self.at..end).ok_or_else(truncated)?;
        self.at = end;
        Ok(s)
    }
    pub fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    pub fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_bits(self.u64()?))
    }
    pub fn f32s(&mut self, expected: usize) -> Result<Vec<f32>> {
        let n = self.u64()? as usize;
        if n != expected {
            return Err(Error::invalid(format!(
                "design environment snapshot has {n} values where this environment has {expected}"
            )));
        }
        let raw = self.take(n.checked_mul(4).ok_or_else(truncated)?)?;
        Ok(raw
            .chunks_exact(4)
            .map(|c| f32::from_bits(u32::from_le_bytes(c.try_into().expect("4 bytes"))))
            .collect())
    }
    pub fn ratios(&mut self) -> Result<Ratios> {
        Ok(Ratios {
            drag: self.f64()?,
            kinetic_energy: self.f64()?,
            collision_count: self.f64()?,
            heightmap_sum: self.f64()?,
        })
    }
    pub fn metrics(&mut self) -> Result<Metrics> {
        Ok(Metrics {
            drag_force: self.f64()?,
            lift_force: self.f64()?,
            side_force: self.f64()?,
            drag_force_stderr: self.f64()?,
            drag_coefficient: self.f64()?,
            frontal_area: self.f64()?,
            kinetic_energy: self.f64()?,
            kinetic_energy_ratio: self.f64()?,
            collision_count: self.f64()?,
            collisions: self.u64()?,
            particles_emitted: self.u64()?,
            particles_hit: self.u64()?,
            particles_exited: self.u64()?,
            particles_absorbed: self.u64()?,
            heightmap_sum: self.f64()?,
            simulated_time: self.f64()?,
            // Not stored in snapshots: the design report does not use them.
            reynolds_number: 0.0,
            lattice_steps: 0,
            converged: true,
            blockage_ratio: 0.0,
        })
    }
    pub fn finish(&self) -> Result<()> {
        if self.at == self.bytes.len() {
            Ok(())
        } else {
            Err(truncated())
        }
    }
}
