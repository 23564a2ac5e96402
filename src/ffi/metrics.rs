//! `AeroMetrics`: the C mirror of [`Metrics`], same fields in the same order.

use serde::Serialize;

use crate::tunnel::Metrics;

/// Results of a wind-tunnel evaluation, averaged over bursts where it says so. Same fields,
/// names and units as the library's `Metrics`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct AeroMetrics {
    /// Momentum given to the car per unit time along x, N (burst mean).
    pub drag_force: f64,
    /// Same along z, N (burst mean).
    pub lift_force: f64,
    /// Same along y, N (burst mean).
    pub side_force: f64,
    /// Standard error of drag_force over bursts, N; NaN with fewer than 2 bursts.
    pub drag_force_stderr: f64,
    /// 2 F / (rho U^2 A) with A = frontal_area.
    pub drag_coefficient: f64,
    /// Projected area of the voxel model on the y-z plane, m^2.
    pub frontal_area: f64,
    /// Sum of 1/2 m v^2 of a burst's particles as they leave the domain, J (burst mean).
    pub kinetic_energy: f64,
    /// Outgoing over incoming kinetic energy (1 = nothing lost).
    pub kinetic_energy_ratio: f64,
    /// The paper's voxel collision count C = sum v_c / (b * b_c).
    pub collision_count: f64,
    /// Particle-car contacts over the evaluation.
    pub collisions: u64,
    /// Particles released over the evaluation.
    pub particles_emitted: u64,
    /// Particles that touched the car at least once.
    pub particles_hit: u64,
    /// Particles that left through the outlet, sides or top.
    pub particles_exited: u64,
    /// Particles that stopped or ran out of time inside the domain.
    pub particles_absorbed: u64,
    /// Height-map sum H_s, voxel units.
    pub heightmap_sum: f64,
    /// Simulated time over the evaluation, s.
    pub simulated_time: f64,
    /// Reynolds number on the car length that the flow was computed at (lattice solver);
    /// 0 for the particle solvers.
    pub reynolds_number: f64,
    /// Lattice time steps of the evaluation; 0 for the particle solvers.
    pub lattice_steps: u64,
    /// 1 if the lattice drag settled before lattice_max_steps, else 0; always 1 for the
    /// particle solvers. (A 64-bit integer rather than a bool, so the struct has no padding
    /// bytes and hosts may compare metrics bytewise.)
    #[serde(serialize_with = "as_bool")]
    pub converged: u64,
    /// Frontal area over the tunnel's cross-section (lattice or particle box).
    pub blockage_ratio: f64,
}

fn as_bool<S: serde::Serializer>(v: &u64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_bool(*v != 0)
}

impl From<&Metrics> for AeroMetrics {
    fn from(m: &Metrics) -> Self {
        AeroMetrics {
            drag_force: m.drag_force,
            lift_force: m.lift_force,
            side_force: m.side_force,
            drag_force_stderr: m.drag_force_stderr,
            drag_coefficient: m.drag_coefficient,
            frontal_area: m.frontal_area,
            kinetic_energy: m.kinetic_energy,
            kinetic_energy_ratio: m.kinetic_energy_ratio,
            collision_count: m.collision_count,
            collisions: m.collisions,
            particles_emitted: m.particles_emitted,
            particles_hit: m.particles_hit,
            particles_exited: m.particles_exited,
            particles_absorbed: m.particles_absorbed,
            heightmap_sum: m.heightmap_sum,
            simulated_time: m.simulated_time,
            reynolds_number: m.reynolds_number,
            lattice_steps: m.lattice_steps,
            converged: u64::from(m.converged),
            blockage_ratio: m.blockage_ratio,
        }
    }
}

/// The library's metrics from what a host passes back (e.g. measured in its own tunnels).
impl From<&AeroMetrics> for Metrics {
    fn from(m: &AeroMetrics) -> Self {
        Metrics {
            drag_force: m.drag_force,
            lift_force: m.lift_force,
            side_force: m.side_force,
            drag_force_stderr: m.drag_force_stderr,
            drag_coefficient: m.drag_coefficient,
            frontal_area: m.frontal_area,
            kinetic_energy: m.kinetic_energy,
            kinetic_energy_ratio: m.kinetic_energy_ratio,
            collision_count: m.collision_count,
            collisions: m.collisions,
            particles_emitted: m.particles_emitted,
            particles_hit: m.particles_hit,
            particles_exited: m.particles_exited,
            particles_absorbed: m.particles_absorbed,
            heightmap_sum: m.heightmap_sum,
            simulated_time: m.simulated_time,
            reynolds_number: m.reynolds_number,
            lattice_steps: m.lattice_steps,
            converged: m.converged != 0,
            blockage_ratio: m.blockage_ratio,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_round_trip_through_the_c_mirror() {
        let m = Metrics {
            drag_force: 1.5,
            collisions: 7,
            lattice_steps: 3,
            converged: false,
            ..Metrics::default()
        };
        assert_eq!(Metrics::from(&AeroMetrics::from(&m)), m);
    }

    #[test]
    fn same_fields_in_the_same_order_as_metrics() {
        let m = Metrics {
            drag_force: 1.0,
            lift_force: 2.0,
            side_force: 3.0,
            drag_force_stderr: 4.0,
            drag_coefficient: 5.0,
            frontal_area: 6.0,
            kinetic_energy: 7.0,
            kinetic_energy_ratio: 8.0,
            collision_count: 9.0,
            collisions: 10,
            particles_emitted: 11,
            particles_hit: 12,
            particles_exited: 13,
            particles_absorbed: 14,
            heightmap_sum: 15.0,
            simulated_time: 16.0,
            reynolds_number: 17.0,
            lattice_steps: 18,
            converged: true,
            blockage_ratio: 19.0,
        };
        // Serialised field by field in declaration order, so names, order and values must
        // all agree.
        assert_eq!(
            serde_json::to_string(&AeroMetrics::from(&m)).unwrap(),
            serde_json::to_string(&m).unwrap()
        );
    }
}
