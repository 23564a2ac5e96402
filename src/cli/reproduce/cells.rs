//! The cells of the paper's matrix: one optimisation run (car × objective × method) or one
//! transfer of the F1 policy, each written into its own folder under `OUT/runs/` with the
//! settings it ran with (`cell.json`), so that the cells can run anywhere, in any order that
//! respects their inputs, and be assembled into the tables afterwards.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::super::train::optimise;
use super::super::CliError;
use super::nan_json;
use aero::design::{self, compare_heldout, Comparison, DesignConfig, Method, Objective, Report};
use aero::design::{RunSpec, OBJECTIVE_PRESETS};
use aero::model::{VoxelModel, PRESETS};
use aero::Error;

/// The full objective: the baselines and the transfer run only on it.
pub const FULL: &str = OBJECTIVE_PRESETS[2];
/// The car whose full-objective PPO policy is transferred to the others.
pub const SOURCE_CAR: &str = "f1";
/// What a cell folder records about its run.
pub const CELL_FILE: &str = "cell.json";
/// The trained policy, in a PPO cell's folder.
pub const POLICY_FILE: &str = "policy.safetensors";

/// What a cell does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Optimise with this method.
    Run(Method),
    /// Apply the F1 policy without training (`ppo-transfer`).
    Transfer,
}

impl Kind {
    /// The method's name in the tables.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Run(m) => m.name(),
            Kind::Transfer => "ppo-transfer",
        }
    }
}

/// One cell: `CAR/OBJECTIVE/METHOD`, e.g. `f1/ke+df/ppo` or `corvette-c8/ke+df+vcc/ppo-transfer`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cell {
    /// Car preset.
    pub car: &'static str,
    /// Objective preset.
    pub objective: &'static str,
    /// Method.
    pub kind: Kind,
}

impl fmt::Display for Cell {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}/{}", self.car, self.objective, self.kind.name())
    }
}

impl Cell {
    /// Parses `CAR/OBJECTIVE/METHOD`; only the matrix's cells are accepted.
    pub fn parse(text: &str) -> Result<Cell, CliError> {
        matrix()
            .into_iter()
            .find(|c| c.to_string() == text.trim())
            .ok_or_else(|| {
                CliError::usage(format!(
                    "--cell {text:?} is not a cell of the matrix; the cells are {}",
                    matrix()
                        .iter()
                        .map(Cell::to_string)
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })
    }

    /// Its folder, relative to the output folder.
    pub fn dir(&self) -> PathBuf {
        Path::new("runs").join(format!(
            "{}_{}_{}",
            self.car,
            self.objective.replace('+', "-"),
            self.kind.name()
        ))
    }

    /// The cell whose output this one reads (the transfer reads the F1 policy).
    pub fn needs(&self) -> Option<Cell> {
        (self.kind == Kind::Transfer).then_some(Cell {
            car: SOURCE_CAR,
            objective: FULL,
            kind: Kind::Run(Method::Ppo),
        })
    }

    /// Files under the output folder this cell reads.
    pub fn inputs(&self) -> Vec<PathBuf> {
        self.needs()
            .map(|n| vec![n.dir().join(CELL_FILE), n.dir().join(POLICY_FILE)])
            .unwrap_or_default()
    }
}

/// Every cell in the order of the tables: for each car PPO on each objective, then CMA-ES
/// and random search on the full objective; then the F1 policy on each other car.
pub fn matrix() -> Vec<Cell> {
    let mut cells = Vec::new();
    for car in PRESETS {
        for objective in OBJECTIVE_PRESETS {
            cells.push(Cell {
                car,
                objective,
                kind: Kind::Run(Method::Ppo),
            });
        }
        for method in [Method::Cmaes, Method::Random] {
            cells.push(Cell {
                car,
                objective: FULL,
                kind: Kind::Run(method),
            });
        }
    }
    for car in PRESETS.iter().filter(|c| **c != SOURCE_CAR) {
        cells.push(Cell {
            car,
            objective: FULL,
            kind: Kind::Transfer,
        });
    }
    cells
}

/// The settings every cell of one experiment shares (from the command's flags).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// `--quick`.
    pub quick: bool,
    /// PPO environment steps per run (the baselines: the same tunnel evaluations).
    pub steps: u64,
    /// Columns along each car.
    pub nx: usize,
    /// Seed of every run.
    pub seed: u64,
    /// Whether each particle design is re-measured in the lattice tunnel.
    pub lattice_check: bool,
    /// The configuration every run starts from (objective weights are set per cell).
    pub config: DesignConfig,
}

impl Settings {
    /// Names the first setting in which `self` (the cell's) differs from `wanted`.
    pub fn difference(&self, wanted: &Settings) -> Option<String> {
        let pairs = [
            ("--quick", self.quick.to_string(), wanted.quick.to_string()),
            ("--steps", self.steps.to_string(), wanted.steps.to_string()),
            ("--nx", self.nx.to_string(), wanted.nx.to_string()),
            ("--seed", self.seed.to_string(), wanted.seed.to_string()),
            (
                "--no-lattice-check",
                (!self.lattice_check).to_string(),
                (!wanted.lattice_check).to_string(),
            ),
        ];
        for (flag, have, want) in pairs {
            if have != want {
                return Some(format!("{flag} {have} instead of {want}"));
            }
        }
        (self.config != wanted.config).then(|| "another --config".to_string())
    }
}

/// `cell.json`: the cell and its settings.
#[derive(Debug, Serialize, Deserialize)]
struct Record {
    cell: String,
    settings: Settings,
}

/// Reads the folder of `cell` under `out` and checks that it ran with `settings`; returns its
/// report.
pub fn read_report(out: &Path, cell: &Cell, settings: &Settings) -> Result<Report, CliError> {
    let dir = out.join(cell.dir());
    check_record(&dir, cell, settings)?;
    let path = dir.join("report.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| Error::io(&path, format!("cannot read the cell's report: {e}")))?;
    nan_json::from_str(&text).map_err(|e| Error::format(&path, format!("not a report: {e}")).into())
}

fn check_record(dir: &Path, cell: &Cell, settings: &Settings) -> Result<(), CliError> {
    let path = dir.join(CELL_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        Error::io(
            &path,
            format!("cell {cell} has not run (run it with `aero reproduce --cell {cell}`): {e}"),
        )
    })?;
    let record: Record = serde_json::from_str(&text)
        .map_err(|e| Error::format(&path, format!("not a cell record: {e}")))?;
    if record.cell != cell.to_string() {
        return Err(
            Error::format(&path, format!("records cell {}, not {cell}", record.cell)).into(),
        );
    }
    if let Some(diff) = record.settings.difference(settings) {
        return Err(CliError::usage(format!(
            "cell {cell} ran with {diff}; run it again with these settings or give its settings"
        )));
    }
    Ok(())
}

fn write_record(dir: &Path, cell: &Cell, settings: &Settings) -> aero::Result<()> {
    let record = Record {
        cell: cell.to_string(),
        settings: settings.clone(),
    };
    let text = serde_json::to_string_pretty(&record).map_err(|e| Error::invalid(e.to_string()))?;
    aero::safe_file::write(&dir.join(CELL_FILE), text.as_bytes())
}

/// Runs `cell` into `out/<cell.dir()>` (its inputs must be there already).
pub fn run(out: &Path, cell: &Cell, settings: &Settings) -> Result<(), CliError> {
    let model = VoxelModel::preset(cell.car, settings.nx)?;
    let mut config = settings.config.clone();
    config.objective = Objective::preset(cell.objective)?;
    let dir = out.join(cell.dir());
    // A record left by an earlier run would vouch for this one's files until it ends.
    match std::fs::remove_file(dir.join(CELL_FILE)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(Error::io(&dir.join(CELL_FILE), format!("cannot remove: {e}")).into())
        }
        _ => {}
    }
    let report = match cell.kind {
        Kind::Run(method) => run_optimisation(&model, &config, method, settings, &dir)?,
        Kind::Transfer => {
            let source = cell.needs().expect("a transfer reads a policy");
            let source_dir = out.join(source.dir());
            check_record(&source_dir, &source, settings)?;
            let policy = aero::rl::Policy::load(&source_dir.join(POLICY_FILE))?;
            let report = transfer_report(&model, &config, &policy, settings.seed)?;
            std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
            aero::safe_file::write(&dir.join("report.json"), report.to_json().as_bytes())?;
            aero::safe_file::write(&dir.join("report.md"), report.to_markdown().as_bytes())?;
            report
        }
    };
    // Written last: a folder with its record holds a finished cell.
    write_record(&dir, cell, settings)?;
    eprintln!(
        "{} {} {}: drag {:+.2} %, KE {:+.2} %, VCC {:+.2} %, H_s {:+.2} % ({:.0} s)",
        cell.car,
        cell.objective,
        cell.kind.name(),
        report.improvement_pct.drag_force,
        report.improvement_pct.kinetic_energy,
        report.improvement_pct.collision_count,
        report.improvement_pct.heightmap_sum,
        report.seconds
    );
    Ok(())
}

fn run_optimisation(
    model: &VoxelModel,
    config: &DesignConfig,
    method: Method,
    settings: &Settings,
    dir: &Path,
) -> Result<Report, CliError> {
    let spec = RunSpec {
        method,
        steps: settings.steps,
        seed: settings.seed,
        config: config.clone(),
        checkpoint_dir: Some(dir.join("checkpoint")),
        resume: false,
        cancel: Some(super::super::train::interrupt_flag()),
        evaluations: None,
        lattice_check: settings.lattice_check,
    };
    let label = format!(
        "{} {} {}",
        model.name(),
        config.objective.name(),
        method.name()
    );
    let outcome = optimise(model, &spec, &label).map_err(|e| match e {
        Error::Cancelled(m) => CliError {
            message: format!("interrupted: {m}"),
            code: 130,
        },
        other => CliError::from(other),
    })?;
    design::write_report_files(dir, &outcome)?;
    design::write_design_files(dir, model, &outcome)?;
    if let Some(policy) = &outcome.policy {
        design::write_policy_files(dir, policy)?;
    }
    Ok(outcome.report)
}

/// The F1 policy applied to `model` for one episode, the final design re-measured on the
/// held-out seeds.
fn transfer_report(
    model: &VoxelModel,
    config: &DesignConfig,
    policy: &aero::rl::Policy,
    seed: u64,
) -> aero::Result<Report> {
    let started = std::time::Instant::now();
    let mut policy = aero::onnx::InferencePolicy::native(policy.clone())?;
    let heights = design::apply_policy(model, config, &mut policy)?;
    let domain = design::design_domain_height(model, &config.env);
    let cmp: Comparison =
        compare_heldout(model, &config.tunnel, domain, &config.heldout, &heights)?;
    Ok(Report::new(
        model.name(),
        &config.objective,
        Kind::Transfer.name(),
        config.env.time_horizon as u64,
        config.env.time_horizon as u64 + 1,
        started.elapsed().as_secs_f64(),
        seed,
        true,
        f64::NAN,
        &cmp,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_matrix_has_every_cell_once_and_names_parse_back() {
        let cells = matrix();
        assert_eq!(cells.len(), 3 * (3 + 2) + 2);
        for cell in &cells {
            assert_eq!(Cell::parse(&cell.to_string()).unwrap(), *cell);
            // A cell's input comes before it.
            if let Some(n) = cell.needs() {
                let at = |c: &Cell| cells.iter().position(|x| x == c).unwrap();
                assert!(at(&n) < at(cell), "{cell}");
            }
        }
        let dirs: std::collections::HashSet<_> = cells.iter().map(Cell::dir).collect();
        assert_eq!(dirs.len(), cells.len());
        assert!(
            Cell::parse("f1/ke/cmaes").is_err(),
            "baselines run on the full objective"
        );
        assert!(Cell::parse("f1/ke+df+vcc/ppo-transfer").is_err());
    }
}
