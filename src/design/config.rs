//! Configuration of a design run as data (TOML), with defaults that follow the paper.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::objective::Objective;
use crate::tunnel::TunnelDef;
use crate::{Error, Result};

/// How the design environment edits a car. Heights are in voxels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// Control cells along the car (x). Default 16.
    pub grid_x: usize,
    /// Control cells across the car (y). Default 8.
    pub grid_y: usize,
    /// Largest change of a cell's offset per step, voxels (action ±1 moves this much). Default 1.
    pub max_step: f32,
    /// Deepest cut below the original height, voxels. Default 4.
    pub max_cut: f32,
    /// Highest addition above the original height, voxels. Default 4.
    pub max_add: f32,
    /// Steps per episode before the design is reset to the original. Default 64 (paper).
    pub time_horizon: usize,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            grid_x: 16,
            grid_y: 8,
            max_step: 1.0,
            max_cut: 4.0,
            max_add: 4.0,
            time_horizon: 64,
        }
    }
}

impl EnvConfig {
    /// Checks ranges; the error names the field.
    pub fn validate(&self) -> Result<()> {
        if self.grid_x == 0 || self.grid_y == 0 || self.grid_x > 256 || self.grid_y > 256 {
            return Err(Error::invalid(format!(
                "control grid must be 1..256 cells per side, got {} x {}",
                self.grid_x, self.grid_y
            ))
            .with_fields(&["grid_x", "grid_y"]));
        }
        if !(self.max_step.is_finite() && self.max_step > 0.0) {
            return Err(Error::invalid(format!(
                "max_step must be a positive number of voxels, got {}",
                self.max_step
            ))
            .with_field("max_step"));
        }
        for (name, v) in [("max_cut", self.max_cut), ("max_add", self.max_add)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(format!(
                    "{name} must be a finite number of voxels >= 0, got {v}"
                ))
                .with_field(name));
            }
        }
        if self.max_cut + self.max_add <= 0.0 {
            return Err(
                Error::invalid("max_cut and max_add are both 0: the design cannot change")
                    .with_fields(&["max_cut", "max_add"]),
            );
        }
        if self.time_horizon == 0 {
            return Err(
                Error::invalid("time_horizon must be at least 1 step").with_field("time_horizon")
            );
        }
        Ok(())
    }
}

/// The tunnel settings used while optimising: fewer particles than the tunnel's own default so
/// that one evaluation takes milliseconds; held-out re-measurement uses more seeds instead.
pub fn default_training_tunnel() -> TunnelDef {
    TunnelDef {
        particles: 16_384,
        bursts: 2,
        ..TunnelDef::default()
    }
}

/// Columns along a built-in car that lattice design runs default to: each evaluation then
/// takes seconds, and the finer-grid check (1.5×) stays within a minute.
pub const LATTICE_DESIGN_NX: usize = 32;

/// Tunnel evaluations a lattice design run defaults to (`aero train --solver lattice`).
pub const LATTICE_DESIGN_EVALUATIONS: u64 = 450;

/// The design defaults for the lattice tunnel, where an evaluation costs seconds rather than
/// milliseconds: an 8 × 4 control grid (32 dimensions, which CMA-ES can search in a few
/// hundred evaluations), edits of up to 2 voxels either way, 16-step PPO episodes and
/// the `lattice` PPO preset (small buffer, so that a few hundred evaluations still make
/// several updates), 4 environments.
pub fn lattice_design_config() -> DesignConfig {
    DesignConfig {
        env: EnvConfig {
            grid_x: 8,
            grid_y: 4,
            max_cut: 2.0,
            max_add: 2.0,
            time_horizon: 16,
            ..EnvConfig::default()
        },
        tunnel: TunnelDef {
            solver: crate::tunnel::Solver::Lattice,
            ..TunnelDef::default()
        },
        ppo: super::preset::PpoSettings {
            preset: "lattice".to_string(),
            envs: 4,
            trainer: None,
        },
        ..DesignConfig::default()
    }
}

/// Most held-out seeds (`[heldout] seeds`): 1024.
pub const MAX_HELDOUT_SEEDS: usize = 1024;

/// How final designs are re-measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeldOutConfig {
    /// Held-out seeds (never used while optimising); one full evaluation each. Default 8.
    pub seeds: usize,
    /// Bursts per held-out evaluation. Default 4.
    pub bursts: u32,
}

impl Default for HeldOutConfig {
    fn default() -> Self {
        HeldOutConfig {
            seeds: 8,
            bursts: 4,
        }
    }
}

/// Everything that configures a design run except the car, the method and the budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DesignConfig {
    /// Design environment.
    pub env: EnvConfig,
    /// Objective weights.
    pub objective: Objective,
    /// Tunnel used for every optimisation evaluation (its `seed` is replaced per evaluation).
    pub tunnel: TunnelDef,
    /// Held-out re-measurement.
    pub heldout: HeldOutConfig,
    /// PPO trainer settings (ignored by the baselines).
    pub ppo: super::preset::PpoSettings,
    /// How the reported best design is chosen among the best candidates.
    pub selection: SelectionConfig,
    /// The lattice stage of the `multifidelity` method.
    pub multifidelity: MultiFidelityConfig,
}

impl Default for DesignConfig {
    fn default() -> Self {
        DesignConfig {
            env: EnvConfig::default(),
            objective: Objective::default(),
            tunnel: default_training_tunnel(),
            heldout: HeldOutConfig::default(),
            ppo: super::preset::PpoSettings::default(),
            selection: SelectionConfig::default(),
            multifidelity: MultiFidelityConfig::default(),
        }
    }
}

/// `over` laid over `base`, table by table (a value in `over` replaces the one in `base`).
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

/// Renames the deprecated keys of a design config file read from `source` (see
/// [`crate::rl::upgrade_deprecated_keys`] for `[ppo.trainer]`).
fn upgrade_deprecated_keys(file: &mut toml::Table, source: &Path) -> Result<()> {
    let trainer = file
        .get_mut("ppo")
        .and_then(|ppo| ppo.as_table_mut())
        .and_then(|ppo| ppo.get_mut("trainer"))
        .and_then(|trainer| trainer.as_table_mut());
    match trainer {
        Some(t) => crate::rl::upgrade_deprecated_keys(t, source, "[ppo.trainer]"),
        None => Ok(()),
    }
}

/// Most candidates `[selection] candidates` may name.
pub const MAX_CANDIDATES: usize = 64;

/// How a run picks the design it reports. One training measurement flatters whichever
/// design was luckiest under its seed (the winner's curse), so the best `candidates`
/// distinct designs are measured again on `seeds` common selection seeds (never training
/// or held-out seeds) and the best mean wins. The lattice is deterministic: there the
/// candidates are ranked as measured. `multifidelity` ranks its candidates in the lattice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SelectionConfig {
    /// Distinct best designs re-measured (1 = the best training measurement wins). Default 8.
    pub candidates: usize,
    /// Common seeds each candidate (and the original) is re-measured on. Default 4.
    pub seeds: usize,
}

impl Default for SelectionConfig {
    fn default() -> Self {
        SelectionConfig {
            candidates: 8,
            seeds: 4,
        }
    }
}

/// The lattice stage of the `multifidelity` method: after the particle search, its best
/// `selection.candidates` designs are measured in the lattice tunnel, and a short CMA-ES in
/// the lattice refines the winner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MultiFidelityConfig {
    /// Lattice evaluations of the refining CMA-ES (0: no refinement). Default 60.
    pub refine_evaluations: u64,
    /// Its initial step size in the unit box of control offsets. Default 0.1.
    pub refine_sigma: f64,
}

impl Default for MultiFidelityConfig {
    fn default() -> Self {
        MultiFidelityConfig {
            refine_evaluations: 60,
            refine_sigma: 0.1,
        }
    }
}

impl DesignConfig {
    /// Checks every part.
    pub fn validate(&self) -> Result<()> {
        self.env.validate()?;
        self.objective.validate()?;
        self.tunnel.validate()?;
        if !(2..=MAX_HELDOUT_SEEDS).contains(&self.heldout.seeds) {
            return Err(Error::invalid(format!(
                "heldout.seeds must be within 2..={MAX_HELDOUT_SEEDS} (a standard error needs two measurements), got {}",
                self.heldout.seeds
            ))
            .with_field("heldout.seeds"));
        }
        if !(1..=crate::tunnel::MAX_BURSTS).contains(&self.heldout.bursts) {
            return Err(Error::invalid(format!(
                "heldout.bursts must be within 1..={}, got {}",
                crate::tunnel::MAX_BURSTS,
                self.heldout.bursts
            ))
            .with_field("heldout.bursts"));
        }
        if !(1..=MAX_CANDIDATES).contains(&self.selection.candidates) {
            return Err(Error::invalid(format!(
                "selection.candidates must be within 1..={MAX_CANDIDATES}, got {}",
                self.selection.candidates
            ))
            .with_field("selection.candidates"));
        }
        if !(1..=MAX_HELDOUT_SEEDS).contains(&self.selection.seeds) {
            return Err(Error::invalid(format!(
                "selection.seeds must be within 1..={MAX_HELDOUT_SEEDS}, got {}",
                self.selection.seeds
            ))
            .with_field("selection.seeds"));
        }
        let sigma = self.multifidelity.refine_sigma;
        if !(sigma.is_finite() && sigma > 0.0 && sigma <= 1.0) {
            return Err(Error::invalid(format!(
                "multifidelity.refine_sigma must be within (0, 1], got {sigma}"
            ))
            .with_field("multifidelity.refine_sigma"));
        }
        if self.multifidelity.refine_evaluations == 1 {
            return Err(Error::invalid(
                "multifidelity.refine_evaluations must be 0 (no refinement) or at least 2",
            )
            .with_field("multifidelity.refine_evaluations"));
        }
        self.ppo.validate()
    }

    /// Parses TOML text (missing tables and fields take their defaults) and validates it.
    pub fn from_toml_str(text: &str) -> Result<DesignConfig> {
        let bad = |e: &dyn std::fmt::Display| Error::invalid(format!("design config: {e}"));
        let mut table: toml::Table = toml::from_str(text).map_err(|e| bad(&e))?;
        upgrade_deprecated_keys(&mut table, Path::new("design config"))?;
        let config: DesignConfig = table.try_into().map_err(|e| bad(&e))?;
        config.validate()?;
        Ok(config)
    }

    /// Reads and validates a TOML file.
    pub fn load(path: &Path) -> Result<DesignConfig> {
        DesignConfig::load_for(path, None)
    }

    /// [`Self::load`] whose unset fields take the lattice design defaults
    /// ([`lattice_design_config`]) when the file's `[tunnel] solver` or `solver` (a command
    /// line's choice, which then also overrides the file's) is the lattice, and the usual
    /// defaults otherwise.
    pub fn load_for(path: &Path, solver: Option<crate::tunnel::Solver>) -> Result<DesignConfig> {
        let text =
            crate::read_file::read_text(path, crate::read_file::MAX_CONFIG_BYTES, "configuration")?;
        // A bad key or value is the user's input, like a bad flag (exit code 2 in the CLI).
        let bad = |e: &dyn std::fmt::Display| Error::invalid(format!("{}: {e}", path.display()));
        let mut file: toml::Table = toml::from_str(&text).map_err(|e| bad(&e))?;
        upgrade_deprecated_keys(&mut file, path)?;
        if let Some(s) = solver {
            let tunnel = file
                .entry("tunnel")
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            if let toml::Value::Table(t) = tunnel {
                t.insert("solver".into(), toml::Value::String(s.name().into()));
            }
        }
        let lattice = file
            .get("tunnel")
            .and_then(|t| t.get("solver"))
            .and_then(|s| s.as_str())
            == Some("lattice");
        let config: DesignConfig = if lattice {
            let mut base = toml::Table::try_from(lattice_design_config())
                .map_err(|e| Error::invalid(format!("lattice defaults: {e}")))?;
            merge(&mut base, file);
            base.try_into().map_err(|e| bad(&e))?
        } else {
            file.try_into().map_err(|e| bad(&e))?
        };
        config.validate()?;
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_overrides_and_defaults() {
        let c = DesignConfig::from_toml_str(
            "[env]\ngrid_x = 4\n[objective]\nw_ke = 1.0\nw_df = 0.5\nw_vcc = 0.0\nw_h = 1.0\n",
        )
        .unwrap();
        assert_eq!(c.env.grid_x, 4);
        assert_eq!(c.env.grid_y, 8);
        assert_eq!(c.objective.w_df, 0.5);
        assert_eq!(c.tunnel.particles, default_training_tunnel().particles);
    }

    #[test]
    fn a_lattice_config_file_starts_from_the_lattice_defaults() {
        let dir = std::env::temp_dir().join(format!("aero-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("lattice.toml");
        std::fs::write(&path, "[tunnel]\nsolver = \"lattice\"\n[env]\ngrid_x = 4\n").unwrap();
        let c = DesignConfig::load_for(&path, None).unwrap();
        let defaults = lattice_design_config();
        assert_eq!(c.env.grid_x, 4);
        assert_eq!(c.env.grid_y, defaults.env.grid_y);
        assert_eq!(c.env.max_add, defaults.env.max_add);
        assert_eq!(c.ppo, defaults.ppo);
        // A command line's --solver lattice does the same for a particle file.
        std::fs::write(&path, "[env]\ngrid_x = 4\n").unwrap();
        assert_eq!(DesignConfig::load(&path).unwrap().env.grid_y, 8);
        let c = DesignConfig::load_for(&path, Some(crate::tunnel::Solver::Lattice)).unwrap();
        assert_eq!(
            (c.tunnel.solver, c.env.grid_y),
            (crate::tunnel::Solver::Lattice, 4)
        );
        std::fs::write(&path, "[tunnel]\nsolver = \"lattice\"\nbogus = 1\n").unwrap();
        let e = DesignConfig::load_for(&path, None).unwrap_err().to_string();
        assert!(e.contains("bogus"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn bad_toml_is_an_error() {
        assert!(DesignConfig::from_toml_str("[env]\ngrid_xx = 4\n").is_err());
        assert!(DesignConfig::from_toml_str("[env]\nmax_step = -1.0\n").is_err());
        match DesignConfig::from_toml_str("[heldout]\nseeds = 1\n") {
            Err(Error::InvalidArgument(e)) => assert_eq!(e.fields, ["heldout.seeds"]),
            other => panic!("expected an invalid heldout.seeds, got {other:?}"),
        }
    }
}
