//! Resampling a model onto a finer (or coarser) column grid, for grid-convergence checks.

use super::VoxelModel;
use crate::{Error, Result};

impl VoxelModel {
    /// The same car on a grid of `nx` columns along it: the column width becomes
    /// `voxel_size · self.nx / nx`, the rows follow the same ratio (rounded), and each new
    /// column takes the height (m) and editable flag of the old column under its centre. The
    /// car's length is kept exactly when `nx · 2 / self.nx` is whole (1.5× refinement of an
    /// even grid, for example); a column edge can move by up to half a new column.
    pub fn resampled(&self, nx: usize) -> Result<VoxelModel> {
        if nx == 0 {
            return Err(Error::invalid(
                "a resampled model needs at least one column",
            ));
        }
        let ratio = nx as f64 / self.nx as f64;
        let ny = ((self.ny as f64 * ratio).round() as usize).max(1);
        super::check_grid(nx, ny)?;
        let voxel_size = (self.voxel_size as f64 / ratio) as f32;
        let source = |i: usize, n_new: usize, n_old: usize| {
            let centre = (i as f64 + 0.5) * n_old as f64 / n_new as f64;
            (centre.floor() as usize).min(n_old - 1)
        };
        let mut heights = Vec::with_capacity(nx * ny);
        let mut editable = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            let sj = source(j, ny, self.ny);
            for i in 0..nx {
                let k = sj * self.nx + source(i, nx, self.nx);
                heights.push(self.heights[k]);
                editable.push(self.editable[k]);
            }
        }
        VoxelModel::from_heights(nx, ny, voxel_size, heights)?
            .with_name(self.name.clone())
            .with_editable(editable)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_and_a_half_times_keeps_the_car() {
        let car = VoxelModel::from_heights(4, 2, 0.3, vec![0.0, 0.3, 0.6, 0.9, 0.3, 0.3, 0.3, 0.3])
            .unwrap();
        let fine = car.resampled(6).unwrap();
        assert_eq!((fine.nx(), fine.ny()), (6, 3));
        assert!((fine.voxel_size() - 0.2).abs() < 1e-6);
        assert!((fine.length() - car.length()).abs() < 1e-5);
        assert_eq!(&fine.heights()[..6], &[0.0, 0.3, 0.3, 0.6, 0.9, 0.9]);
        assert_eq!(fine.max_height(), car.max_height());
        assert!(!fine.editable()[0] && fine.editable()[1]);
        assert!(car.resampled(0).is_err());
    }
}
