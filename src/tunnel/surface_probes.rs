//! Where the lattice tunnel samples the flow beside the car: the air cell before each exposed
//! face of a car cell (the surface pressure and the wall's stress, and which way the face
//! looks) and the air cell on top of each column (the near-wall speed).

use super::lattice_tunnel::Geometry;
use crate::flow::{self, WallFunction};

/// A fluid cell before one face of a car cell, where the surface pressure is sampled.
#[derive(Debug, Clone, Copy)]
pub(super) struct Probe {
    pub cell: [usize; 3],
    /// The car's column of the solid cell.
    pub column: usize,
    pub side: FaceSide,
}

/// Which way a car cell's face looks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum FaceSide {
    /// Towards −x, into the oncoming air.
    Front,
    /// Towards +x, downstream.
    Rear,
    /// Towards ±y.
    Side,
    /// Up.
    Top,
}

/// Distance from a car face to the centre of the fluid cell before it, cells.
const FACE_DISTANCE: f64 = 0.5;

/// The forces on the car's exposed faces in one flow state, lattice units (faces of one
/// cell², so pressures and stresses are forces), as a cell-centred finite-volume solver with
/// a wall function takes them: each face carries the pressure and the wall stress of the
/// fluid cell before it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct FaceForces {
    /// Σ of the gauge pressure over the faces towards −x.
    pub front: f64,
    /// Σ of the gauge pressure over the faces towards +x (a suction is negative).
    pub rear: f64,
    /// Σ of the wall stress's x part over the faces along the stream (sides and tops).
    pub friction: f64,
}

impl FaceForces {
    /// The drag these forces make: pressure on the faces across the stream, friction on
    /// the faces along it.
    pub fn drag(&self) -> f64 {
        self.front - self.rear + self.friction
    }

    pub fn add(&mut self, o: &FaceForces) {
        self.front += o.front;
        self.rear += o.rear;
        self.friction += o.friction;
    }

    pub fn scaled(&self, by: f64) -> FaceForces {
        FaceForces {
            front: self.front * by,
            rear: self.rear * by,
            friction: self.friction * by,
        }
    }

    /// Adds the face before which `probe`'s air cell, of density `rho` and velocity `u`
    /// (lattice units), sits. The wall stress is Spalding's law of the wall (`wall`, the
    /// lattice's molecular viscosity) for the cell's speed along the face half a cell from
    /// it, pointing along that velocity: in the viscous sublayer the laminar `ρ ν U / y`,
    /// in the log layer the turbulent stress the grid cannot resolve.
    pub fn add_face(&mut self, probe: &Probe, rho: f64, u: [f64; 3], wall: &WallFunction) {
        let across = match probe.side {
            FaceSide::Front => {
                self.front += (rho - 1.0) * flow::CS2 as f64;
                return;
            }
            FaceSide::Rear => {
                self.rear += (rho - 1.0) * flow::CS2 as f64;
                return;
            }
            FaceSide::Side => u[2],
            FaceSide::Top => u[1],
        };
        let along = (u[0] * u[0] + across * across).sqrt();
        if along > 1e-12 {
            self.friction += rho * wall.stress(along, FACE_DISTANCE) * u[0] / along;
        }
    }
}

/// The lowest fluid cell above each lattice column under the car, with its car column;
/// a column that fills the lattice to the top has none.
pub(super) fn find_tops(g: &Geometry, solid: &[bool]) -> Vec<([usize; 3], usize)> {
    let [nx, ny, nz] = g.n;
    let k = g.per_voxel;
    let [x0, y0] = g.offset;
    let mut tops = Vec::with_capacity(g.columns[0] * g.columns[1] * k * k);
    for y in y0..y0 + g.columns[1] * k {
        for x in x0..x0 + g.columns[0] * k {
            let Some(col) = g.column(x, y) else {
                continue;
            };
            if let Some(z) = (0..nz).find(|&z| !solid[x + nx * (y + ny * z)]) {
                tops.push(([x, y, z], col));
            }
        }
    }
    tops
}

/// The fluid cells before each exposed face of a car cell (not the underside: the car
/// stands on the floor), with the car's column and the face's side.
pub(super) fn find_probes(g: &Geometry, solid: &[bool]) -> Vec<Probe> {
    let [nx, ny, nz] = g.n;
    let at = |x: usize, y: usize, z: usize| solid[x + nx * (y + ny * z)];
    let mut probes = Vec::new();
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                if !at(x, y, z) {
                    continue;
                }
                let Some(col) = g.column(x, y) else {
                    continue;
                };
                let faces = [
                    ((x.wrapping_sub(1), y, z), FaceSide::Front),
                    ((x + 1, y, z), FaceSide::Rear),
                    ((x, y.wrapping_sub(1), z), FaceSide::Side),
                    ((x, y + 1, z), FaceSide::Side),
                    ((x, y, z + 1), FaceSide::Top),
                ];
                for ((a, b, c), side) in faces {
                    if a < nx && b < ny && c < nz && !at(a, b, c) {
                        probes.push(Probe {
                            cell: [a, b, c],
                            column: col,
                            side,
                        });
                    }
                }
            }
        }
    }
    probes
}

#[cfg(test)]
mod tests {
    use super::*;

    fn probe(side: FaceSide) -> Probe {
        Probe {
            cell: [0, 0, 0],
            column: 0,
            side,
        }
    }

    #[test]
    fn a_face_takes_the_gauge_pressure_across_the_stream_and_the_wall_stress_along_it() {
        // Deep in the viscous sublayer the law of the wall is the laminar stress ρ ν U / y,
        // y half a cell.
        let wall = WallFunction { nu: 0.1 };
        let mut f = FaceForces::default();
        f.add_face(&probe(FaceSide::Front), 1.03, [0.0; 3], &wall);
        f.add_face(&probe(FaceSide::Rear), 0.97, [0.05; 3], &wall);
        assert!(
            (f.front - 0.01).abs() < 1e-6 && (f.rear + 0.01).abs() < 1e-6,
            "{f:?}"
        );
        assert_eq!(f.friction, 0.0);
        assert!((f.drag() - 0.02).abs() < 1e-6);
        // A top face in air at 1e-3 along x and as much across y: the stress lies along the
        // air's velocity along the face, so x takes 1/√2 of it.
        let mut top = FaceForces::default();
        top.add_face(&probe(FaceSide::Top), 1.0, [1e-3, 1e-3, 0.5], &wall);
        let speed = 2f64.sqrt() * 1e-3;
        let laminar = 0.1 * speed / 0.5;
        let want = laminar / 2f64.sqrt();
        assert!(
            (top.friction - want).abs() < 0.02 * want,
            "{top:?} against {want}"
        );
        // A side face reads the speed along x and z; air running upstream pulls the car
        // forward.
        let mut side = FaceForces::default();
        side.add_face(&probe(FaceSide::Side), 1.0, [-1e-3, 0.5, 0.0], &wall);
        let laminar = 0.1 * 1e-3 / 0.5;
        assert!((side.friction + laminar).abs() < 0.02 * laminar, "{side:?}");
    }
}
