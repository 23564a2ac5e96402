//! Objectives: the weights of the design potential `Φ`.

use serde::{Deserialize, Serialize};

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
/// `Φ = w_ke·KE/KE₀ − w_df·F/F₀ − w_vcc·C/C₀ − w_h·|H_s/H_s₀ − 1|`.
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
        })
    }

    /// Checks that every weight is finite and ≥ 0 and that at least one metric term is weighted.
    pub fn validate(&self) -> Result<()> {
        for (name, w) in [
            ("w_ke", self.w_ke),
            ("w_df", self.w_df),
            ("w_vcc", self.w_vcc),
            ("w_h", self.w_h),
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
        };
        assert!(zero.validate().is_err());
    }
}
