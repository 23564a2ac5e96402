//! `Metrics`: what one wind-tunnel evaluation measures.

use serde::{Deserialize, Serialize};

/// Results of an evaluation, averaged over bursts where it says so.
///
/// The lattice solver fills the same fields from the continuum flow, averaged over the last
/// convergence window: forces by momentum exchange on the car's links (`drag_force_stderr`
/// from batch means of the drag series); `kinetic_energy` is the kinetic energy carried out
/// through the outlet during one flow-through time of the domain (length over air speed) and
/// `kinetic_energy_ratio` the outlet's kinetic-energy flux over the inlet's;
/// `collision_count` is the population mass the car bounces back per step, in units of one
/// cell's rest mass, over `base_cycle_count`, and `collisions` that mass summed over the
/// window; the particle counts are 0; the heat map holds the time-averaged surface pressure
/// coefficient per column.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Metrics {
    /// Momentum given to the car per unit time along x, N (burst mean).
    pub drag_force: f64,
    /// Same along z, N (burst mean).
    pub lift_force: f64,
    /// Same along y, N (burst mean).
    pub side_force: f64,
    /// Standard error of `drag_force` over bursts, N; NaN with fewer than 2 bursts.
    pub drag_force_stderr: f64,
    /// `2F / (ρ U² A)` with `A = frontal_area`.
    pub drag_coefficient: f64,
    /// Projected area of the (voxel) model on the y–z plane, m².
    pub frontal_area: f64,
    /// Σ ½ m v² of a burst's particles as they leave the domain, J (burst mean).
    pub kinetic_energy: f64,
    /// Outgoing over incoming kinetic energy (1 = nothing lost).
    pub kinetic_energy_ratio: f64,
    /// The paper's voxel collision count `C = Σ v_c / (b · b_c)`.
    pub collision_count: f64,
    /// Particle–car contacts over the evaluation.
    pub collisions: u64,
    /// Particles released over the evaluation.
    pub particles_emitted: u64,
    /// Particles that touched the car at least once.
    pub particles_hit: u64,
    /// Particles that left through the outlet, sides or top.
    pub particles_exited: u64,
    /// Particles that stopped or ran out of time inside the domain.
    pub particles_absorbed: u64,
    /// `H_s`, voxel units.
    pub heightmap_sum: f64,
    /// Simulated time over the evaluation, s.
    pub simulated_time: f64,
    /// Reynolds number on the car's length that the flow was computed at (lattice solver);
    /// 0 for the particle solvers, which have no viscosity.
    #[serde(default)]
    pub reynolds_number: f64,
    /// Lattice time steps of the evaluation; 0 for the particle solvers.
    #[serde(default)]
    pub lattice_steps: u64,
    /// The lattice drag settled within `lattice_tolerance` before `lattice_max_steps`; always
    /// true for the particle solvers.
    #[serde(default)]
    pub converged: bool,
    /// Frontal area over the tunnel's cross-section (the lattice's or the particle box's):
    /// how much the walls crowd the flow. Drag rises with it; below about 2 % the walls'
    /// effect on drag is small.
    #[serde(default)]
    pub blockage_ratio: f64,
}

impl Metrics {
    /// `Err(Numerical)` naming the first field that is NaN or infinite (`drag_force_stderr`
    /// may be NaN: it is undefined for one burst).
    pub fn check_finite(&self) -> crate::Result<()> {
        let fields = [
            ("drag_force", self.drag_force),
            ("lift_force", self.lift_force),
            ("side_force", self.side_force),
            ("drag_coefficient", self.drag_coefficient),
            ("frontal_area", self.frontal_area),
            ("kinetic_energy", self.kinetic_energy),
            ("kinetic_energy_ratio", self.kinetic_energy_ratio),
            ("collision_count", self.collision_count),
            ("heightmap_sum", self.heightmap_sum),
            ("simulated_time", self.simulated_time),
        ];
        match fields.iter().find(|(_, v)| !v.is_finite()) {
            Some((name, v)) => Err(crate::Error::Numerical(format!(
                "the evaluation gave {name} = {v}; check the car's size and the tunnel settings"
            ))),
            None => Ok(()),
        }
    }
}
