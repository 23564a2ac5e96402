//! `aero reproduce`: the paper's experiment — 3 cars × 3 objectives with PPO, CMA-ES and random
//! search on each car for the full objective, and a transfer check of the F1 policy on the
//! other cars — written as the paper's three tables (Markdown and CSV) and figures.
//!
//! The experiment is a matrix of cells ([`cells`]), each run into its own folder, and an
//! assembly step ([`assemble`]) that reads the folders and writes the tables. `aero
//! reproduce` runs every cell and then the assembly; `--cell` runs one cell and `--assemble`
//! only the assembly, so a scheduler (`aero.ray.reproduce`) can run the cells on other
//! machines and the tables come out of the same code. `--solver lattice` runs the
//! cross-check between the tunnels instead ([`crosscheck`]).

mod assemble;
mod cells;
mod crosscheck;
mod nan_json;

use std::path::PathBuf;

use super::train::{prepare_out_dir, DEFAULT_STEPS};
use super::{print_json, CliError, CliResult};
use aero::design::DesignConfig;
use cells::{Cell, Settings};

/// Arguments of `aero reproduce`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Small budget (under 5 minutes on 2 cores) instead of the full run.
    #[arg(long)]
    pub quick: bool,
    /// PPO environment steps per run (default: 16384 quick, as `aero train` full).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Columns along each car (default: 40 quick, 64 full).
    #[arg(long)]
    pub nx: Option<usize>,
    /// Seed of every run.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// TOML configuration shared by all runs (objective weights are set per run).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Print a JSON summary (all reports) on standard output.
    #[arg(long)]
    pub json: bool,
    /// `lattice`: instead of the paper's matrix, cross-check the tunnels: designs optimised in
    /// the particle tunnel, in the lattice tunnel and by the multi-fidelity method, each
    /// measured in both (`cross_table.md`). Default: the paper's matrix (particles).
    #[arg(long, value_parser = super::tunnel_args::parse_solver, conflicts_with_all = ["cell", "assemble", "plan"])]
    pub solver: Option<aero::tunnel::Solver>,
    /// With --solver lattice: tunnel evaluations of each lattice run (default 30 with
    /// --quick, else the lattice design default, 450).
    #[arg(long)]
    pub evaluations: Option<u64>,
    /// Skip re-measuring each particle design in the lattice tunnel (the tables' lattice
    /// column).
    #[arg(long)]
    pub no_lattice_check: bool,
    /// Run only this cell of the matrix, CAR/OBJECTIVE/METHOD (e.g. f1/ke+df/ppo,
    /// corvette-c8/ke+df+vcc/cmaes, duesen-bayern/ke+df+vcc/ppo-transfer), into
    /// OUT/runs/CAR_OBJECTIVE_METHOD/. A transfer cell reads the F1 ke+df+vcc PPO cell's
    /// folder. `--plan` lists the cells.
    #[arg(long, conflicts_with_all = ["assemble", "plan"])]
    pub cell: Option<String>,
    /// Only write the tables, figures, summary.md and results.json from the cells already in
    /// OUT/runs/ (each must have run with the same settings).
    #[arg(long, conflicts_with = "plan")]
    pub assemble: bool,
    /// With --assemble: the experiment's wall time to state in summary.md, s (default: the
    /// cells' run times summed).
    #[arg(long, requires = "assemble")]
    pub wall_time: Option<f64>,
    /// Check the settings, print the cells of the matrix as JSON (name, folder, the files
    /// each reads) and stop.
    #[arg(long)]
    pub plan: bool,
}

fn quick_config(base: DesignConfig) -> DesignConfig {
    let mut c = base;
    c.tunnel.particles = 8192;
    c.tunnel.bursts = 1;
    c.heldout.seeds = 6;
    c.heldout.bursts = 2;
    c
}

/// The settings every cell of this command shares.
fn settings(args: &Args) -> Result<Settings, CliError> {
    let base = match &args.config {
        Some(path) => DesignConfig::load(path)?,
        None => DesignConfig::default(),
    };
    let config = if args.quick { quick_config(base) } else { base };
    let steps = args
        .steps
        .unwrap_or(if args.quick { 16_384 } else { DEFAULT_STEPS });
    if steps == 0 {
        return Err(CliError::usage("--steps must be at least 1"));
    }
    Ok(Settings {
        quick: args.quick,
        steps,
        nx: args.nx.unwrap_or(if args.quick { 40 } else { 64 }),
        seed: args.seed,
        lattice_check: !args.no_lattice_check,
        config,
    })
}

/// `--plan`: the cells in the order of the tables, one JSON object each.
fn plan() -> CliResult {
    let cells: Vec<serde_json::Value> = cells::matrix()
        .iter()
        .map(|c| {
            serde_json::json!({
                "cell": c.to_string(),
                "dir": c.dir(),
                "needs": c.needs().map(|n| n.to_string()),
                "inputs": c.inputs(),
            })
        })
        .collect();
    print_json(&cells)
}

/// Entry point of `aero reproduce`.
pub fn run(args: Args) -> CliResult {
    match args.solver {
        Some(aero::tunnel::Solver::Lattice) => return crosscheck::run(&args),
        Some(other) => {
            return Err(CliError::usage(format!(
                "--solver {}: the paper's matrix runs in the particle tunnel of --config; \
                 --solver takes only lattice (the cross-check)",
                other.name()
            )))
        }
        None => {}
    }
    let settings = settings(&args)?;
    if args.plan {
        return plan();
    }
    if let Some(name) = &args.cell {
        let cell = Cell::parse(name)?;
        prepare_out_dir(&args.out)?;
        return cells::run(&args.out, &cell, &settings);
    }
    if let Some(s) = args.wall_time {
        if !(s.is_finite() && s >= 0.0) {
            return Err(CliError::usage(format!(
                "--wall-time must be a time in seconds, got {s}"
            )));
        }
    }
    prepare_out_dir(&args.out)?;
    let wall_time = if args.assemble {
        args.wall_time
    } else {
        let started = std::time::Instant::now();
        for cell in cells::matrix() {
            cells::run(&args.out, &cell, &settings)?;
        }
        Some(started.elapsed().as_secs_f64())
    };
    let (rows, summary) = assemble::assemble(&args.out, &settings, wall_time)?;
    if args.json {
        print_json(&rows)?;
    } else {
        eprint!("{summary}");
    }
    Ok(())
}
