//! Objectives: the weights of the design potential `Φ`.

use serde::{Deserialize, Serialize};

use crate::model::VoxelModel;
use crate::tunnel::Metrics;
use crate::{Error, Result};

/// A design's metrics as ratios to the original design measured with the same particle seeds
/// (common random numbers), so 1 = unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ratios {
    /// Drag force over the original's drag force.
    pub drag: f64,
    /// Kinetic energy of the outgoing air over the original's.
    pub kinetic_energy: f64,
    /// Voxel collision count `C` over the original's.
    pub collision_count: f64,
    /// Height-map sum `H_s` over the original's.
    pub heightmap_sum: f64,
}

impl Ratios {
    /// All ratios 1: the original design.
    pub const ONE: Ratios = Ratios {
        drag: 1.0,
        kinetic_energy: 1.0,
        collision_count: 1.0,
        heightmap_sum: 1.0,
    };

    /// `design / original`, field by field. A zero original value gives ratio 1 when the design's
    /// value is also zero and `1 + value` otherwise, so a car that meets no particles still has a
    /// finite, monotone signal.
    pub fn of(design: &Metrics, original: &Metrics) -> Ratios {
        Ratios {
            drag: ratio(design.drag_force, original.drag_force),
            kinetic_energy: ratio(design.kinetic_energy, original.kinetic_energy),
            collision_count: ratio(design.collision_count, original.collision_count),
            heightmap_sum: ratio(design.heightmap_sum, original.heightmap_sum),
        }
    }
}

fn ratio(value: f64, reference: f64) -> f64 {
    if reference.abs() > 0.0 {
        value / reference
    } else {
        1.0 + value
    }
}

/// Weights of the potential
/// `Φ = w_ke·KE/KE₀ − w_df·F/F₀ − w_vcc·C/C₀ − w_h·|H_s/H_s₀ − 1| − w_tv·TV/TV₀`,
/// where `TV` is the total variation of the heights ([`total_variation`]).
/// All weights are dimensionless and must be finite and ≥ 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Objective {
    /// Weight of the outgoing air's kinetic energy (higher is better).
    pub w_ke: f64,
    /// Weight of the drag force (lower is better).
    pub w_df: f64,
    /// Weight of the voxel collision count (lower is better).
    pub w_vcc: f64,
    /// Weight of the height-sum penalty `|H_s/H_s₀ − 1|` that keeps the design close to the
    /// original's volume.
    pub w_h: f64,
    /// Weight of the smoothness penalty `TV/TV₀`: trades a little drag for a cleaner
    /// surface. Default 0 (off).
    #[serde(default)]
    pub w_tv: f64,
}

/// Total variation of a height map (`[ny][nx]`, m) in voxels: the sum of the height steps
/// `|h_a − h_b| / dx` between neighbouring columns along and across the car, the floor
/// around the footprint included (so the silhouette counts too).
pub fn total_variation(heights: &[f32], nx: usize, voxel_size: f32) -> f64 {
    let ny = heights.len() / nx.max(1);
    let at = |i: isize, j: isize| -> f64 {
        if i < 0 || j < 0 || i as usize >= nx || j as usize >= ny {
            0.0
        } else {
            (heights[j as usize * nx + i as usize] / voxel_size) as f64
        }
    };
    let mut tv = 0.0;
    for j in 0..=ny as isize {
        for i in 0..=nx as isize {
            tv += (at(i, j) - at(i - 1, j)).abs() + (at(i, j) - at(i, j - 1)).abs();
        }
    }
    tv
}

/// Names of the objective presets, the paper's three columns.
pub const OBJECTIVE_PRESETS: [&str; 3] = ["ke", "ke+df", "ke+df+vcc"];

/// Default height-sum penalty weight of the presets.
pub const DEFAULT_HEIGHT_WEIGHT: f64 = 2.0;

impl Default for Objective {
    /// The paper's full objective `ke+df+vcc`.
    fn default() -> Self {
        Objective::preset("ke+df+vcc").expect("built-in preset")
    }
}

impl Objective {
    /// One of [`OBJECTIVE_PRESETS`]: `ke`, `ke+df`, `ke+df+vcc` (unit weights on the named
    /// terms, height penalty [`DEFAULT_HEIGHT_WEIGHT`]). Spaces and case are ignored.
    pub fn preset(name: &str) -> Result<Objective> {
        let key: String = name
            .chars()
            .filter(|c| !c.is_whitespace())
            .collect::<String>()
            .to_ascii_lowercase();
        let (w_ke, w_df, w_vcc) = match key.as_str() {
            "ke" => (1.0, 0.0, 0.0),
            "ke+df" => (1.0, 1.0, 0.0),
            "ke+df+vcc" => (1.0, 1.0, 1.0),
            _ => {
                return Err(Error::invalid(format!(
                    "unknown objective {name:?}; expected one of {}",
                    OBJECTIVE_PRESETS.join(", ")
                )))
            }
        };
        Ok(Objective {
            w_ke,
            w_df,
            w_vcc,
            w_h: DEFAULT_HEIGHT_WEIGHT,
            w_tv: 0.0,
        })
    }

    /// Checks that every weight is finite and ≥ 0 and that at least one metric term is weighted.
    pub fn validate(&self) -> Result<()> {
        for (name, w) in [
            ("w_ke", self.w_ke),
            ("w_df", self.w_df),
            ("w_vcc", self.w_vcc),
            ("w_h", self.w_h),
            ("w_tv", self.w_tv),
        ] {
            if !(w.is_finite() && w >= 0.0) {
                return Err(Error::invalid(format!(
                    "objective weight {name} must be finite and >= 0, got {w}"
                )));
            }
        }
        if self.w_ke + self.w_df + self.w_vcc <= 0.0 {
            return Err(Error::invalid(
                "objective weights w_ke, w_df and w_vcc are all zero: nothing to optimise",
            ));
        }
        Ok(())
    }

    /// The potential `Φ` of a design with the given ratios (dimensionless; the original has
    /// `Φ₀ = w_ke − w_df − w_vcc`).
    pub fn potential(&self, r: &Ratios) -> f64 {
        self.w_ke * r.kinetic_energy
            - self.w_df * r.drag
            - self.w_vcc * r.collision_count
            - self.w_h * (r.heightmap_sum - 1.0).abs()
    }

    /// `Φ(r) − Φ₀`: the total improvement of a design over the original (0 for the original).
    pub fn improvement(&self, r: &Ratios) -> f64 {
        self.potential(r) - self.potential(&Ratios::ONE)
    }

    /// `Φ` of a design with heights `heights` (m) of `model`, the smoothness term included
    /// (computed only when `w_tv > 0`).
    pub fn design_potential(&self, r: &Ratios, heights: &[f32], model: &VoxelModel) -> f64 {
        self.potential(r) - self.smoothness_penalty(heights, model)
    }

    /// `Φ − Φ₀` of a design with heights `heights` of `model` ([`Self::design_potential`]).
    pub fn design_improvement(&self, r: &Ratios, heights: &[f32], model: &VoxelModel) -> f64 {
        self.improvement(r) - self.smoothness_penalty(heights, model)
    }

    /// `w_tv·(TV/TV₀ − 1)`: 0 for the original and whenever `w_tv = 0`.
    pub fn smoothness_penalty(&self, heights: &[f32], model: &VoxelModel) -> f64 {
        if self.w_tv == 0.0 {
            return 0.0;
        }
        let tv0 = total_variation(model.heights(), model.nx(), model.voxel_size());
        let tv = total_variation(heights, model.nx(), model.voxel_size());
        let ratio = if tv0 > 0.0 { tv / tv0 } else { 1.0 + tv };
        self.w_tv * (ratio - 1.0)
    }

    /// A short name: the preset name when the weights match one, else `custom`.
    pub fn name(&self) -> String {
        for name in OBJECTIVE_PRESETS {
            if Objective::preset(name).ok().as_ref() == Some(self) {
                return name.to_string();
            }
        }
        "custom".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_and_typos() {
        let o = Objective::preset("KE + DF").unwrap();
        assert_eq!((o.w_ke, o.w_df, o.w_vcc), (1.0, 1.0, 0.0));
        assert_eq!(o.name(), "ke+df");
        let err = Objective::preset("ke+dff").unwrap_err().to_string();
        assert!(err.contains("ke+df+vcc"), "{err}");
    }

    #[test]
    fn potential_rewards_better_designs() {
        let o = Objective::default();
        assert_eq!(o.improvement(&Ratios::ONE), 0.0);
        let better = Ratios {
            drag: 0.9,
            kinetic_energy: 1.2,
            collision_count: 0.8,
            heightmap_sum: 1.0,
        };
        assert!((o.improvement(&better) - 0.5).abs() < 1e-12);
        let bulkier = Ratios {
            heightmap_sum: 1.1,
            ..Ratios::ONE
        };
        assert!(o.improvement(&bulkier) < 0.0);
    }

    #[test]
    fn smoothness_penalises_rough_designs() {
        let car = VoxelModel::from_heights(4, 1, 1.0, vec![1.0, 2.0, 2.0, 1.0]).unwrap();
        // Steps 1,1,0,1,1 along; 1,2,2,1 on each side across.
        assert_eq!(total_variation(car.heights(), 4, 1.0), 4.0 + 12.0);
        let o = Objective {
            w_tv: 0.5,
            ..Objective::default()
        };
        assert_eq!(o.smoothness_penalty(car.heights(), &car), 0.0);
        let rough = [1.0, 3.0, 1.0, 1.0];
        assert!(o.smoothness_penalty(&rough, &car) > 0.0);
        assert_eq!(Objective::default().smoothness_penalty(&rough, &car), 0.0);
        let r = Ratios::ONE;
        assert!(o.design_improvement(&r, &rough, &car) < 0.0);
    }

    #[test]
    fn validation() {
        let o = Objective {
            w_df: f64::NAN,
            ..Objective::default()
        };
        assert!(o.validate().is_err());
        let zero = Objective {
            w_ke: 0.0,
            w_df: 0.0,
            w_vcc: 0.0,
            w_h: 1.0,
            w_tv: 0.0,
        };
        assert!(zero.validate().is_err());
    }
}
