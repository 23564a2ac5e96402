//! `aero reproduce`: the paper's experiment — 3 cars × 3 objectives with PPO, CMA-ES and random
//! search on each car for the full objective, and a transfer check of the F1 policy on the
//! other cars — written as the paper's three tables (Markdown and CSV) and figures.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::train::{optimise, prepare_out_dir, DEFAULT_STEPS};
use super::{print_json, CliError, CliResult};
use aero::design::{
    self, compare_heldout, plot_curves, Comparison, DesignConfig, Method, Objective, Report,
    RunSpec, Series, OBJECTIVE_PRESETS,
};
use aero::model::{VoxelModel, PRESETS};
use aero::Error;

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
    #[arg(long, value_parser = super::tunnel_args::parse_solver)]
    pub solver: Option<aero::tunnel::Solver>,
    /// With --solver lattice: tunnel evaluations of each lattice run (default 30 quick, 300).
    #[arg(long)]
    pub evaluations: Option<u64>,
    /// Skip re-measuring each particle design in the lattice tunnel (the tables' lattice
    /// column).
    #[arg(long)]
    pub no_lattice_check: bool,
}

/// One row of the paper's tables.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Car preset.
    pub car: String,
    /// Objective name.
    pub objective: String,
    /// `ppo`, `cmaes`, `random` or `ppo-transfer` (F1 policy, no retraining).
    pub method: String,
    /// The held-out report.
    pub report: Report,
}

fn quick_config(base: DesignConfig) -> DesignConfig {
    let mut c = base;
    c.tunnel.particles = 8192;
    c.tunnel.bursts = 1;
    c.heldout.seeds = 6;
    c.heldout.bursts = 2;
    c
}

fn row_dir(out: &Path, car: &str, objective: &str, method: &str) -> PathBuf {
    out.join("runs")
        .join(format!("{car}_{}_{method}", objective.replace('+', "-")))
}

fn pm(v: f64, se: f64) -> String {
    if se.is_finite() {
        format!("{v:.4} ± {se:.4}")
    } else {
        format!("{v:.4}")
    }
}

/// Writes one of the paper's tables (`name`: drag, ke or vcc) as Markdown and CSV.
fn write_table(out: &Path, name: &str, title: &str, rows: &[Row]) -> aero::Result<String> {
    let get = |r: &Report| -> (f64, f64, f64, f64, f64, f64) {
        match name {
            "drag" => (
                r.original.drag_force,
                r.original_stderr.drag_force,
                r.optimised.drag_force,
                r.optimised_stderr.drag_force,
                r.improvement_pct.drag_force,
                r.improvement_stderr_pct.drag_force,
            ),
            "ke" => (
                r.original.kinetic_energy,
                r.original_stderr.kinetic_energy,
                r.optimised.kinetic_energy,
                r.optimised_stderr.kinetic_energy,
                r.improvement_pct.kinetic_energy,
                r.improvement_stderr_pct.kinetic_energy,
            ),
            _ => (
                r.original.collision_count,
                r.original_stderr.collision_count,
                r.optimised.collision_count,
                r.optimised_stderr.collision_count,
                r.improvement_pct.collision_count,
                r.improvement_stderr_pct.collision_count,
            ),
        }
    };
    // The lattice cross-check of each design, when it was run.
    let lattice = |r: &Report| -> f64 {
        r.improvement_pct_lattice.map_or(f64::NAN, |i| match name {
            "drag" => i.drag_force,
            "ke" => i.kinetic_energy,
            _ => i.collision_count,
        })
    };
    let mut md = format!(
        "## {title}\n\n| car | objective | method | original | optimised | improvement % | ΔH_s % | lattice % |\n|---|---|---|---|---|---|---|---|\n"
    );
    let mut csv = String::from(
        "car,objective,method,original,original_stderr,optimised,optimised_stderr,improvement_pct,improvement_stderr_pct,heightmap_sum_pct,lattice_pct\n",
    );
    for row in rows {
        let (o, ose, d, dse, p, pse) = get(&row.report);
        let hs = row.report.improvement_pct.heightmap_sum;
        let lat = lattice(&row.report);
        let lat_md = if lat.is_finite() {
            format!("{lat:+.2}")
        } else {
            "–".to_string()
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {:+.2} ± {:.2} | {:+.2} | {lat_md} |",
            row.car,
            row.objective,
            row.method,
            pm(o, ose),
            pm(d, dse),
            p,
            pse,
            hs
        );
        let _ = writeln!(
            csv,
            "{},{},{},{o},{ose},{d},{dse},{p},{pse},{hs},{lat}",
            row.car, row.objective, row.method
        );
    }
    aero::safe_file::write(&out.join(format!("table_{name}.md")), md.as_bytes())?;
    aero::safe_file::write(&out.join(format!("table_{name}.csv")), csv.as_bytes())?;
    Ok(md)
}

#[allow(clippy::too_many_arguments)]
fn run_one(
    model: &VoxelModel,
    config: &DesignConfig,
    objective: &str,
    method: Method,
    steps: u64,
    seed: u64,
    out: &Path,
    lattice_check: bool,
) -> aero::Result<design::RunOutcome> {
    let mut config = config.clone();
    config.objective = Objective::preset(objective)?;
    let dir = row_dir(out, model.name(), objective, method.name());
    let spec = RunSpec {
        method,
        steps,
        seed,
        config,
        checkpoint_dir: Some(dir.join("checkpoint")),
        resume: false,
        cancel: Some(super::train::interrupt_flag()),
        evaluations: None,
        lattice_check,
    };
    let label = format!("{} {} {}", model.name(), objective, method.name());
    let outcome = optimise(model, &spec, &label)?;
    design::write_report_files(&dir, &outcome)?;
    design::write_design_files(&dir, model, &outcome)?;
    if let Some(policy) = &outcome.policy {
        design::write_policy_files(&dir, policy)?;
    }
    eprintln!(
        "{label}: drag {:+.2} %, KE {:+.2} %, VCC {:+.2} %, H_s {:+.2} % ({:.0} s)",
        outcome.report.improvement_pct.drag_force,
        outcome.report.improvement_pct.kinetic_energy,
        outcome.report.improvement_pct.collision_count,
        outcome.report.improvement_pct.heightmap_sum,
        outcome.report.seconds
    );
    Ok(outcome)
}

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
        "ppo-transfer",
        config.env.time_horizon as u64,
        config.env.time_horizon as u64 + 1,
        started.elapsed().as_secs_f64(),
        seed,
        true,
        f64::NAN,
        &cmp,
    ))
}

/// Entry point of `aero reproduce`.
pub fn run(args: Args) -> CliResult {
    match args.solver {
        Some(aero::tunnel::Solver::Lattice) => return super::crosscheck::run(&args),
        Some(other) => {
            return Err(CliError::usage(format!(
                "--solver {}: the paper's matrix runs in the particle tunnel of --config;                  --solver takes only lattice (the cross-check)",
                other.name()
            )))
        }
        None => {}
    }
    let base = match &args.config {
        Some(path) => DesignConfig::load(path)?,
        None => DesignConfig::default(),
    };
    let config = if args.quick { quick_config(base) } else { base };
    let steps = args
        .steps
        .unwrap_or(if args.quick { 16_384 } else { DEFAULT_STEPS });
    let nx = args.nx.unwrap_or(if args.quick { 40 } else { 64 });
    if steps == 0 {
        return Err(CliError::usage("--steps must be at least 1"));
    }
    prepare_out_dir(&args.out)?;
    let started = std::time::Instant::now();
    let full = OBJECTIVE_PRESETS[2];
    let mut rows: Vec<Row> = Vec::new();
    let mut f1_policy = None;
    let cancelled = |e: Error| match e {
        Error::Cancelled(m) => CliError {
            message: format!("interrupted: {m}"),
            code: 130,
        },
        other => CliError::from(other),
    };
    for car in PRESETS {
        let model = VoxelModel::preset(car, nx)?;
        let mut curves = Vec::new();
        for objective in OBJECTIVE_PRESETS {
            let outcome = run_one(
                &model,
                &config,
                objective,
                Method::Ppo,
                steps,
                args.seed,
                &args.out,
                !args.no_lattice_check,
            )
            .map_err(cancelled)?;
            if objective == full {
                curves.push(("ppo", outcome.curve.clone()));
                if *car == "f1" {
                    f1_policy = outcome.policy.clone();
                }
            }
            rows.push(Row {
                car: car.to_string(),
                objective: objective.to_string(),
                method: "ppo".into(),
                report: outcome.report,
            });
        }
        for method in [Method::Cmaes, Method::Random] {
            let outcome = run_one(
                &model,
                &config,
                full,
                method,
                steps,
                args.seed,
                &args.out,
                !args.no_lattice_check,
            )
            .map_err(cancelled)?;
            curves.push((method.name(), outcome.curve.clone()));
            rows.push(Row {
                car: car.to_string(),
                objective: full.to_string(),
                method: method.name().into(),
                report: outcome.report,
            });
        }
        let series: Vec<Series> = curves
            .iter()
            .map(|(label, points)| Series { label, points })
            .collect();
        plot_curves(
            &args.out.join(format!("curves_{car}.png")),
            &format!("{car} / {full}: PPO, CMA-ES and random search"),
            &series,
        )?;
    }
    if let Some(policy) = &f1_policy {
        let mut transfer_config = config.clone();
        transfer_config.objective = Objective::preset(full)?;
        for car in PRESETS.iter().filter(|c| **c != "f1") {
            let model = VoxelModel::preset(car, nx)?;
            let report = transfer_report(&model, &transfer_config, policy, args.seed)?;
            rows.push(Row {
                car: car.to_string(),
                objective: full.to_string(),
                method: "ppo-transfer".into(),
                report,
            });
        }
    }
    let mut summary = format!(
        "# aero reproduce{}\n\nCars {}, {} columns along each; PPO {} environment steps per run \
         (CMA-ES and random search: the same number of tunnel evaluations); seed {}; every \
         number re-measured on {} held-out seeds (± one standard error). `ppo-transfer` is the \
         F1 ke+df+vcc policy applied to the other cars without retraining. The lattice column \
         is the same design's change in the lattice tunnel (training grid, from rest).\n\n",
        if args.quick { " --quick" } else { "" },
        PRESETS.join(", "),
        nx,
        steps,
        args.seed,
        config.heldout.seeds
    );
    for (name, title) in [
        ("drag", "Drag force (N)"),
        ("ke", "Kinetic energy of the air (J)"),
        ("vcc", "Voxel collision count"),
    ] {
        summary.push_str(&write_table(&args.out, name, title, &rows)?);
        summary.push('\n');
    }
    let _ = writeln!(
        summary,
        "Total wall time: {:.0} s.",
        started.elapsed().as_secs_f64()
    );
    aero::safe_file::write(&args.out.join("summary.md"), summary.as_bytes())?;
    let json = serde_json::to_string_pretty(&rows).map_err(|e| Error::invalid(e.to_string()))?;
    aero::safe_file::write(&args.out.join("results.json"), json.as_bytes())?;
    if args.json {
        print_json(&rows)?;
    } else {
        eprint!("{summary}");
    }
    Ok(())
}
