//! Continuum flow: a lattice-Boltzmann solver on a box of cubic cells.
//!
//! The solver knows nothing of cars. It takes a general 3-D solid mask and six face
//! conditions ([`Domain`]), advances the populations in place ([`Lattice`]) and reports the
//! momentum the solid cells receive each step. The wind tunnel builds its mask from the
//! column heights (`tunnel::lattice_tunnel`); the validation cases ([`cases`]) build channels,
//! spheres and cylinders and compare with closed forms and published benchmarks.
//!
//! Everything here is in lattice units: one cell is 1 long, one step lasts 1, the rest
//! density is 1 and the speed of sound is `1/√3`.

/// Runs `body` once for each literal index `$n` below `q`, with `$k` that index as a
/// constant, so that whatever the body reads of the stencil at `$k` folds into the code
/// (a runtime loop over the directions would keep them in registers and branch on them).
/// `each_pair!` (the collision) and `each_direction!` (the boundary gather) pick the indices.
macro_rules! unroll_below {
    ($q:expr, $k:ident, $body:block, $($n:literal)*) => {
        $({
            const $k: usize = $n;
            if $k < $q $body
        })*
    };
}

/// Runs `body` once per moving direction `I = 1, 2, …` below `Q`, with `I` a constant
/// (`unroll_below!`): the gathers of `links` and `boundary`.
macro_rules! each_direction {
    ($q:expr, $i:ident => $body:block) => {
        unroll_below!($q, $i, $body,
            1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26)
    };
}

mod boundary;
mod bulk;
pub mod cases;
mod collide;
mod converge;
mod domain;
mod instruction_set;
mod lattice;
mod links;
mod stencil;
mod tally;
mod wall_function;
mod wall_kind;

pub use boundary::Face;
pub use collide::{Collision, Relaxation};
pub use converge::Monitor;
pub use domain::{check_size, Domain, MAX_CELLS};
pub use lattice::{InstructionSet, LatticeOf, StepTally};
pub use stencil::{SetQ19, SetQ27, Stencil, VelocitySet, CS2, D3Q19, D3Q27};
pub use wall_function::WallFunction;
pub use wall_kind::WallKind;

use serde::{Deserialize, Serialize};

use crate::Result;

/// The discrete velocity set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Velocities {
    /// 19 velocities: the usual choice for incompressible flow (76 bytes per cell).
    #[default]
    D3Q19,
    /// 27 velocities: better isotropy at high Reynolds number, 40 % more memory traffic.
    D3Q27,
}

impl Velocities {
    /// Number of velocities, 19 or 27.
    pub fn count(self) -> usize {
        match self {
            Velocities::D3Q19 => 19,
            Velocities::D3Q27 => 27,
        }
    }
}

/// A lattice of either velocity set, with one interface.
#[derive(Clone)]
pub enum Lattice {
    /// D3Q19 populations.
    Q19(Box<LatticeOf<19, SetQ19>>),
    /// D3Q27 populations.
    Q27(Box<LatticeOf<27, SetQ27>>),
}

macro_rules! each {
    ($self:expr, $c:ident => $e:expr) => {
        match $self {
            Lattice::Q19($c) => $e,
            Lattice::Q27($c) => $e,
        }
    };
}

impl Lattice {
    /// A lattice over `domain` at density 1 and velocity `u0` (cells/step) everywhere.
    pub fn new(
        velocities: Velocities,
        domain: &Domain,
        relax: Relaxation,
        u0: [f32; 3],
    ) -> Result<Self> {
        Ok(match velocities {
            Velocities::D3Q19 => Lattice::Q19(Box::new(LatticeOf::new(domain, relax, u0)?)),
            Velocities::D3Q27 => Lattice::Q27(Box::new(LatticeOf::new(domain, relax, u0)?)),
        })
    }
    /// The velocity set.
    pub fn velocities(&self) -> Velocities {
        match self {
            Lattice::Q19(_) => Velocities::D3Q19,
            Lattice::Q27(_) => Velocities::D3Q27,
        }
    }
    /// One time step; what the solid cells received during it.
    pub fn step(&mut self) -> StepTally {
        each!(self, c => c.step())
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        each!(self, c => c.steps())
    }
    /// Cells along x, y, z.
    pub fn size(&self) -> [usize; 3] {
        each!(self, c => c.size())
    }
    /// The relaxation in use.
    pub fn relaxation(&self) -> Relaxation {
        each!(self, c => c.relaxation())
    }
    /// The compiled step in use (see [`InstructionSet`]).
    pub fn instruction_set(&self) -> InstructionSet {
        each!(self, c => c.instruction_set())
    }
    /// The law of the wall at the solid cells' bounce-back links, or plain no-slip
    /// bounce-back (`None`, the default); see [`WallFunction`].
    pub fn set_wall_function(&mut self, wall: Option<WallFunction>) {
        each!(self, c => c.set_wall_function(wall))
    }
    /// The collision of the cells next to a solid (see [`LatticeOf::set_wall_collision`]).
    pub fn set_wall_collision(&mut self, collision: Option<Collision>) {
        each!(self, c => c.set_wall_collision(collision))
    }
    /// Uniform body force per unit volume, lattice units.
    pub fn set_body_force(&mut self, g: [f32; 3]) {
        each!(self, c => c.set_body_force(g))
    }
    /// Density and velocity of a cell (see [`LatticeOf::moments`]).
    pub fn moments(&self, x: usize, y: usize, z: usize) -> Option<(f32, [f32; 3])> {
        each!(self, c => c.moments(x, y, z))
    }
    /// Smallest and largest density and largest speed over the fluid.
    pub fn health(&self) -> (f32, f32, f32) {
        each!(self, c => c.health())
    }
    /// Replaces the solid mask, keeping the flow (see [`LatticeOf::set_solid`]).
    pub fn set_solid(&mut self, solid: &[bool]) -> Result<usize> {
        each!(self, c => c.set_solid(solid))
    }
    /// Every fluid cell to equilibrium at density 1 and velocity `u(x, y, z)`.
    pub fn set_equilibrium(&mut self, u: &impl Fn(usize, usize, usize) -> [f32; 3]) {
        each!(self, c => c.set_equilibrium(u))
    }
    /// Memory held per interior cell, bytes.
    pub fn bytes_per_cell(&self) -> f64 {
        each!(self, c => c.bytes_per_cell())
    }
}

/// Stops a run whose flow has left the physical range: NaN, density outside 0.5..1.5, or a
/// speed near the lattice's sound speed. The error names the cause, the step, and `hint`
/// (what to change).
pub fn check_health(lat: &Lattice, hint: &str) -> Result<()> {
    let (lo, hi, umax) = lat.health();
    let steps = lat.steps();
    if lo.is_nan() {
        return Err(crate::Error::Numerical(format!(
            "the lattice flow diverged (NaN) after {steps} steps: {hint}"
        )));
    }
    if !(0.5..=1.5).contains(&lo) || !(0.5..=1.5).contains(&hi) {
        return Err(crate::Error::Numerical(format!(
            "lattice density left 0.5..1.5 (range {lo:.3}..{hi:.3}) after {steps} steps: {hint}"
        )));
    }
    if umax > 0.45 {
        return Err(crate::Error::Numerical(format!(
            "lattice flow speed reached {umax:.3} cells/step (Mach {:.2}) after {steps} steps: {hint}",
            umax * 3f32.sqrt()
        )));
    }
    Ok(())
}
