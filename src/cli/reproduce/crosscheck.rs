//! `aero reproduce --solver lattice`: the cross-check between the tunnels. For each car and
//! the full objective, designs optimised in the particle tunnel (PPO, CMA-ES), in the lattice
//! tunnel (CMA-ES, PPO and, in the full run, random search) and by the multi-fidelity method
//! are each measured in both tunnels, so the table shows which tunnel's optimum improves the
//! other's drag.

use std::fmt::Write as _;
use std::sync::atomic::AtomicBool;

use serde::Serialize;

use super::super::train::{interrupt_flag, optimise, prepare_out_dir, DEFAULT_STEPS};
use super::super::{print_json, CliError, CliResult};
use super::Args;
use aero::design::{
    self, compare_finer_grid, compare_heldout, design_domain_height, lattice_design_config,
    DesignConfig, Improvement, Method, Objective, RunSpec, LATTICE_DESIGN_EVALUATIONS,
    LATTICE_DESIGN_NX,
};
use aero::model::{VoxelModel, PRESETS};
use aero::tunnel::Solver;
use aero::Error;

/// One design of the cross-table, measured in both tunnels.
#[derive(Debug, Clone, Serialize)]
pub struct CrossRow {
    /// Car preset.
    pub car: String,
    /// Where the design was optimised: `particle`, `lattice` or `multifidelity`.
    pub tunnel: String,
    /// The optimiser.
    pub method: String,
    /// Tunnel evaluations the optimisation used.
    pub evaluations: u64,
    /// Drag change in the particle tunnel on held-out seeds, % (± one standard error).
    pub particle_drag_pct: f64,
    pub particle_drag_stderr_pct: f64,
    /// Drag change in the lattice tunnel on the training grid, %.
    pub lattice_drag_pct: f64,
    pub lattice_drag_stderr_pct: f64,
    /// Drag change in the lattice tunnel on the grid 1.5 times finer, %.
    pub finer_drag_pct: f64,
    pub finer_drag_stderr_pct: f64,
    /// Height-map sum change on the training grid, %.
    pub heightmap_sum_pct: f64,
    /// Wall time of the optimisation and all re-measurements, s.
    pub seconds: f64,
}

/// Lattice evaluations of each lattice run of `--quick`: enough for CMA-ES's first
/// generations, so that the whole cross-check stays within half an hour on 2 cores.
const QUICK_LATTICE_EVALUATIONS: u64 = 30;

/// Budgets of the cross-check.
struct Budgets {
    particle_steps: u64,
    lattice_evaluations: u64,
    lattice_methods: Vec<Method>,
}

fn budgets(args: &Args) -> Budgets {
    Budgets {
        particle_steps: args
            .steps
            .unwrap_or(if args.quick { 16_384 } else { DEFAULT_STEPS }),
        lattice_evaluations: args.evaluations.unwrap_or(if args.quick {
            QUICK_LATTICE_EVALUATIONS
        } else {
            LATTICE_DESIGN_EVALUATIONS
        }),
        lattice_methods: if args.quick {
            vec![Method::Cmaes, Method::Ppo]
        } else {
            vec![Method::Cmaes, Method::Ppo, Method::Random]
        },
    }
}

/// The particle and the lattice configurations: one design space (the lattice design
/// defaults' control grid and edit range) so that every design can be measured anywhere.
fn configs(args: &Args) -> aero::Result<(DesignConfig, DesignConfig)> {
    let lattice = match &args.config {
        Some(path) => {
            let mut c = DesignConfig::load(path)?;
            c.tunnel.solver = Solver::Lattice;
            c
        }
        None => lattice_design_config(),
    };
    let mut particle = lattice.clone();
    particle.tunnel = particle_tunnel(&lattice, args.quick);
    particle.ppo = DesignConfig::default().ppo;
    if args.quick {
        particle.heldout.seeds = 6;
        particle.heldout.bursts = 2;
        particle.selection.candidates = 4;
        particle.multifidelity.refine_evaluations = 20;
    }
    let mut lattice = lattice;
    lattice.objective = Objective::preset("ke+df+vcc")?;
    particle.objective = lattice.objective;
    Ok((particle, lattice))
}

/// The particle tunnel of the design loop with the lattice settings of `lattice` kept (the
/// multi-fidelity stage and the cross-measurements use them).
fn particle_tunnel(lattice: &DesignConfig, quick: bool) -> aero::tunnel::TunnelDef {
    let base = design::default_training_tunnel();
    aero::tunnel::TunnelDef {
        solver: Solver::Free,
        particles: if quick { 8192 } else { base.particles },
        bursts: if quick { 1 } else { base.bursts },
        ..lattice.tunnel.clone()
    }
}

fn pct_pm(v: f64, se: f64) -> String {
    if se.is_finite() {
        format!("{v:+.2} ± {se:.2}")
    } else {
        format!("{v:+.2}")
    }
}

/// Runs the cross-check into `args.out` (`cross_table.md`, `cross_table.csv`, `cross.json`).
pub fn run(args: &Args) -> CliResult {
    let nx = args.nx.unwrap_or(LATTICE_DESIGN_NX);
    let (particle, lattice) = configs(args)?;
    let b = budgets(args);
    prepare_out_dir(&args.out)?;
    let started = std::time::Instant::now();
    let never = AtomicBool::new(false);
    let cancel = interrupt_flag();
    let cancelled = |e: Error| match e {
        Error::Cancelled(m) => CliError {
            message: format!("interrupted: {m}"),
            code: 130,
        },
        other => CliError::from(other),
    };
    let mut rows = Vec::new();
    for car in PRESETS {
        let model = VoxelModel::preset(car, nx)?;
        let mut runs: Vec<(&str, Method, &DesignConfig, Option<u64>)> = vec![
            ("particle", Method::Ppo, &particle, None),
            ("particle", Method::Cmaes, &particle, None),
        ];
        for &m in &b.lattice_methods {
            runs.push(("lattice", m, &lattice, Some(b.lattice_evaluations)));
        }
        runs.push(("multifidelity", Method::MultiFidelity, &particle, None));
        for (tunnel, method, config, evaluations) in runs {
            let run_started = std::time::Instant::now();
            let spec = match evaluations {
                Some(n) => RunSpec::for_evaluations(method, n, args.seed, config.clone()),
                None => RunSpec::new(method, b.particle_steps, args.seed, config.clone()),
            };
            let dir = args
                .out
                .join("runs")
                .join(format!("{car}_{tunnel}_{}", method.name()));
            let spec = RunSpec {
                checkpoint_dir: Some(dir.join("checkpoint")),
                cancel: Some(cancel.clone()),
                lattice_check: true,
                ..spec
            };
            let label = format!("{car} {tunnel} {}", method.name());
            let outcome = optimise(&model, &spec, &label).map_err(cancelled)?;
            design::write_report_files(&dir, &outcome)?;
            design::write_design_files(&dir, &model, &outcome)?;
            let r = &outcome.report;
            let heights = &outcome.best.heights;
            let domain = design_domain_height(&model, &config.env);
            let (particle_pct, lattice_pct, finer_pct): (Improvement, Improvement, Improvement);
            let (particle_se, lattice_se, finer_se): (Improvement, Improvement, Improvement);
            if r.solver == Solver::Lattice.name() {
                let c =
                    compare_heldout(&model, &particle.tunnel, domain, &particle.heldout, heights)
                        .map_err(cancelled)?;
                let fine = r
                    .finer_grid
                    .as_ref()
                    .expect("lattice runs check the finer grid");
                (particle_pct, particle_se) = (c.improvement_pct, c.improvement_stderr_pct);
                (lattice_pct, lattice_se) = (r.improvement_pct, r.improvement_stderr_pct);
                (finer_pct, finer_se) = (fine.improvement_pct, fine.improvement_stderr_pct);
            } else {
                let check = r.lattice_check.as_ref().expect("the lattice check is on");
                let fine = compare_finer_grid(&model, &lattice.tunnel, domain, heights, &never)
                    .map_err(cancelled)?;
                (particle_pct, particle_se) = (r.improvement_pct, r.improvement_stderr_pct);
                (lattice_pct, lattice_se) = (check.improvement_pct, check.improvement_stderr_pct);
                (finer_pct, finer_se) = (fine.improvement_pct, fine.improvement_stderr_pct);
            }
            let row = CrossRow {
                car: car.to_string(),
                tunnel: tunnel.to_string(),
                method: method.name().to_string(),
                evaluations: r.tunnel_evaluations,
                particle_drag_pct: particle_pct.drag_force,
                particle_drag_stderr_pct: particle_se.drag_force,
                lattice_drag_pct: lattice_pct.drag_force,
                lattice_drag_stderr_pct: lattice_se.drag_force,
                finer_drag_pct: finer_pct.drag_force,
                finer_drag_stderr_pct: finer_se.drag_force,
                heightmap_sum_pct: lattice_pct.heightmap_sum,
                seconds: run_started.elapsed().as_secs_f64(),
            };
            eprintln!(
                "{label}: drag particle {}, lattice {}, finer grid {} % ({:.0} s)",
                pct_pm(row.particle_drag_pct, row.particle_drag_stderr_pct),
                pct_pm(row.lattice_drag_pct, row.lattice_drag_stderr_pct),
                pct_pm(row.finer_drag_pct, row.finer_drag_stderr_pct),
                row.seconds
            );
            rows.push(row);
        }
    }
    let md = cross_table(args, nx, &b, &rows, started.elapsed().as_secs_f64());
    aero::safe_file::write(&args.out.join("cross_table.md"), md.as_bytes())?;
    aero::safe_file::write(
        &args.out.join("cross_table.csv"),
        cross_csv(&rows).as_bytes(),
    )?;
    let json = serde_json::to_string_pretty(&rows).map_err(|e| Error::invalid(e.to_string()))?;
    aero::safe_file::write(&args.out.join("cross.json"), json.as_bytes())?;
    if args.json {
        print_json(&rows)?;
    } else {
        eprint!("{md}");
    }
    Ok(())
}

fn cross_table(args: &Args, nx: usize, b: &Budgets, rows: &[CrossRow], seconds: f64) -> String {
    let mut md = format!(
        "# aero reproduce{} --solver lattice: the tunnels cross-checked\n\n\
         Cars {}, {nx} columns along each, objective ke+df+vcc, seed {}. Particle runs: PPO \
         {} steps and CMA-ES with the same evaluations; lattice runs: {} evaluations each; \
         multifidelity: the particle CMA-ES budget, then the best candidates re-ranked and \
         refined in the lattice. Every design is measured in both tunnels: the particle tunnel \
         on held-out seeds, the lattice from rest on the training grid and on a grid 1.5 times \
         finer. ± is one standard error. Negative = less drag.\n\n\
         | car | design optimised in | method | evaluations | drag change, particle tunnel (held-out seeds) % | drag change, lattice (training grid) % | (finer grid) % | ΔH_s % |\n\
         |---|---|---|---|---|---|---|---|\n",
        if args.quick { " --quick" } else { "" },
        PRESETS.join(", "),
        args.seed,
        b.particle_steps,
        b.lattice_evaluations,
    );
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {:+.2} |",
            r.car,
            r.tunnel,
            r.method,
            r.evaluations,
            pct_pm(r.particle_drag_pct, r.particle_drag_stderr_pct),
            pct_pm(r.lattice_drag_pct, r.lattice_drag_stderr_pct),
            pct_pm(r.finer_drag_pct, r.finer_drag_stderr_pct),
            r.heightmap_sum_pct
        );
    }
    let _ = writeln!(md, "\nTotal wall time: {seconds:.0} s.");
    md
}

fn cross_csv(rows: &[CrossRow]) -> String {
    let mut csv = String::from(
        "car,tunnel,method,evaluations,particle_drag_pct,particle_drag_stderr_pct,lattice_drag_pct,lattice_drag_stderr_pct,finer_drag_pct,finer_drag_stderr_pct,heightmap_sum_pct,seconds\n",
    );
    for r in rows {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            r.car,
            r.tunnel,
            r.method,
            r.evaluations,
            r.particle_drag_pct,
            r.particle_drag_stderr_pct,
            r.lattice_drag_pct,
            r.lattice_drag_stderr_pct,
            r.finer_drag_pct,
            r.finer_drag_stderr_pct,
            r.heightmap_sum_pct,
            r.seconds
        );
    }
    csv
}
