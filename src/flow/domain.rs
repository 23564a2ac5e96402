//! `Domain`: the box of lattice cells, which of them are solid, and what each face of the box is.

use super::boundary::{check_faces, Face};
use crate::{Error, Result};

/// Largest lattice, cells with the ghost shell: 268 435 456 (2^28), about 20 GB of
/// populations as D3Q19 and 29 GB as D3Q27. Checked before anything is allocated, so a
/// request past what a machine holds fails at once with what it needs, not later.
pub const MAX_CELLS: usize = 1 << 28;

/// Bytes a lattice of `q` velocities holds per cell: the populations (FP32) and two flags.
pub const fn bytes_per_cell(q: usize) -> usize {
    4 * q + 2
}

/// The geometry of a lattice: `n = [nx, ny, nz]` cells, a solid flag per cell (`[z][y][x]`),
/// the six faces `[x−, x+, y−, y+, z−, z+]` and the inflow velocity per inlet cell `[z][y]`.
#[derive(Debug, Clone)]
pub struct Domain {
    /// Cells along x, y, z.
    pub n: [usize; 3],
    /// `true` for solid cells, index `x + nx (y + ny z)`.
    pub solid: Vec<bool>,
    /// Boundary of each face: x−, x+, y−, y+, z−, z+.
    pub faces: [Face; 6],
    /// Inflow velocity, cells/step, per cell of the x− face, index `y + ny z`.
    pub inflow: Vec<[f32; 3]>,
}

/// `Err` when a lattice of `n` cells and `q` velocities is over [`MAX_CELLS`], saying how
/// much memory it would need; call it before building anything of that size.
pub fn check_size(n: [usize; 3], q: usize) -> Result<()> {
    let [nx, ny, nz] = n;
    let padded = (nx as u128 + 2) * (ny as u128 + 2) * (nz as u128 + 2);
    if padded > MAX_CELLS as u128 {
        return Err(Error::invalid(format!(
            "a lattice of {nx} x {ny} x {nz} cells (D3Q{q}) needs {:.1} GB, over the limit of {MAX_CELLS} cells ({:.1} GB)",
            padded as f64 * bytes_per_cell(q) as f64 / 1e9,
            MAX_CELLS as f64 * bytes_per_cell(q) as f64 / 1e9,
        )));
    }
    Ok(())
}

impl Domain {
    /// An all-fluid box with every face periodic and no inflow.
    pub fn periodic(n: [usize; 3]) -> Self {
        let cells = n[0] * n[1] * n[2];
        Domain {
            n,
            solid: vec![false; cells],
            faces: [Face::Periodic; 6],
            inflow: vec![[0.0; 3]; n[1] * n[2]],
        }
    }

    /// Index of cell `(x, y, z)`.
    pub fn index(&self, x: usize, y: usize, z: usize) -> usize {
        x + self.n[0] * (y + self.n[1] * z)
    }

    /// Sets uniform inflow velocity `u` (cells/step).
    pub fn set_uniform_inflow(&mut self, u: [f32; 3]) {
        self.inflow.iter_mut().for_each(|v| *v = u);
    }

    /// Checks sizes for a lattice of `q` velocities, and that the faces make sense together.
    pub fn validate(&self, q: usize) -> Result<()> {
        let [nx, ny, nz] = self.n;
        if nx < 2 || ny < 1 || nz < 1 {
            return Err(Error::invalid(format!(
                "a lattice needs at least 2 x 1 x 1 cells, got {nx} x {ny} x {nz}"
            )));
        }
        check_size(self.n, q)?;
        if self.solid.len() != nx * ny * nz {
            return Err(Error::invalid(format!(
                "solid mask has {} cells, the box {}",
                self.solid.len(),
                nx * ny * nz
            )));
        }
        if self.inflow.len() != ny * nz {
            return Err(Error::invalid("inflow needs one velocity per x− face cell"));
        }
        check_faces(&self.faces)?;
        if self
            .inflow
            .iter()
            .flatten()
            .any(|v| !v.is_finite() || v.abs() > 0.4)
        {
            return Err(Error::invalid(
                "inflow speed must be finite and below 0.4 cells/step",
            ));
        }
        Ok(())
    }
}
