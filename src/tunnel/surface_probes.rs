//! Where the lattice tunnel samples the flow beside the car: the air cell before each exposed
//! face of a car cell (the surface pressure, and which way the face looks) and the air cell on
//! top of each column (the near-wall speed).

use super::lattice_tunnel::Geometry;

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
    /// Across y or up.
    Other,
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
                    ((x, y.wrapping_sub(1), z), FaceSide::Other),
                    ((x, y + 1, z), FaceSide::Other),
                    ((x, y, z + 1), FaceSide::Other),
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
