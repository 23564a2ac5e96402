//! The design loop on the lattice tunnel: deterministic warm-started evaluations, the
//! finer-grid re-measurement, the lattice cross-check of particle designs, multi-fidelity
//! search, candidate re-ranking and the side-view figure, at sizes that run in seconds.

use crate::common::scratch;

use crate::common::design as design_common;

use std::process::Command;

use aero::design::{self, lattice_design_config, DesignConfig, Method, Probe, RunSpec, FINER_GRID};
use aero::model::VoxelModel;
use aero::tunnel::Solver;
use design_common::small_car;

/// The lattice design defaults shrunk to a 16-column car: a 4 × 2 control grid and a short
/// refinement.
fn lattice_config() -> DesignConfig {
    let mut c = lattice_design_config();
    c.env.grid_x = 4;
    c.env.grid_y = 2;
    c.env.time_horizon = 4;
    c.ppo.envs = 2;
    c.selection.candidates = 3;
    c.multifidelity.refine_evaluations = 10;
    // Looser convergence: the tests check the bookkeeping, BENCHMARKS.md the physics.
    c.tunnel.lattice_tolerance = 0.02;
    c
}

fn car() -> VoxelModel {
    small_car(16)
}

/// Heights of `model` with the columns of its first control cell raised by `voxels`.
fn edited(model: &VoxelModel, config: &DesignConfig, voxels: f32) -> Vec<f32> {
    let grid = design::ControlGrid::new(model, config.env.grid_x, config.env.grid_y).unwrap();
    let mut offsets = vec![0.0; grid.cells()];
    offsets[0] = voxels;
    let mut heights = vec![0.0; model.heights().len()];
    grid.apply(model.heights(), &offsets, model.voxel_size(), &mut heights);
    heights
}

#[test]
fn lattice_evaluations_depend_on_the_design_alone() {
    let model = car();
    let config = lattice_config();
    let domain = design::design_domain_height(&model, &config.env);
    let (a, b) = (edited(&model, &config, 1.0), edited(&model, &config, -1.0));
    let mut first = Probe::new(&model, &config.tunnel, domain).unwrap();
    let a1 = first.measure(&a, 1).unwrap();
    let b1 = first.measure(&b, 2).unwrap();
    // Another probe sharing the reference, the other order, other seeds (the lattice
    // ignores them): the same bits.
    let mut second = first.share();
    let b2 = second.measure(&b, 7).unwrap();
    let a2 = second.measure(&a, 9).unwrap();
    assert_eq!(a1, a2);
    assert_eq!(b1, b2);
    assert_ne!(a1.drag_force, b1.drag_force);
    // The original is the reference run itself, not re-run.
    let before = second.evaluations();
    let o = second.measure(model.heights(), 3).unwrap();
    assert_eq!(second.evaluations(), before);
    assert!(
        o.converged && o.lattice_steps > a1.lattice_steps / 4,
        "{o:?} {a1:?}"
    );
    // Warm starts from the original's flow need fewer steps than its cold run.
    assert!(
        a1.lattice_steps < o.lattice_steps,
        "{} vs {}",
        a1.lattice_steps,
        o.lattice_steps
    );
}

#[test]
fn cmaes_on_the_lattice_reports_the_training_and_the_finer_grid() {
    let model = car();
    let spec = RunSpec {
        evaluations: Some(22),
        ..RunSpec::new(Method::Cmaes, 22, 1, lattice_config())
    };
    let outcome = design::run(&model, &spec, &mut |_| true).unwrap();
    let r = &outcome.report;
    assert_eq!(r.solver, "lattice");
    assert!(r.tunnel_evaluations <= 22, "{}", r.tunnel_evaluations);
    assert_eq!(r.heldout_seeds, 0);
    let fine = r.finer_grid.as_ref().expect("finer grid measured");
    assert_eq!(fine.nx, (model.nx() as f64 * FINER_GRID).round() as usize);
    assert_eq!(r.improvement_pct_finer_grid, Some(fine.improvement_pct));
    assert!(r.improvement_pct_lattice.is_none());
    // The reported design is the best lattice design: never worse than the original.
    assert!(
        r.best_training_improvement >= 0.0,
        "{}",
        r.best_training_improvement
    );
    assert!(r.original.converged && r.optimised.converged);
    assert!(r.improvement_stderr_pct.drag_force.is_finite());
    let json: serde_json::Value = serde_json::from_str(&r.to_json()).unwrap();
    for key in [
        "improvement_pct",
        "improvement_pct_finer_grid",
        "finer_grid",
        "selection",
    ] {
        assert!(json.get(key).is_some(), "report.json lacks {key}");
    }
    assert!(r.to_markdown().contains("1.5 times finer"));

    // Stopped after two generations and resumed, the run ends where the whole one did: the
    // distribution is replayed and the original's reference run made again, uncounted.
    let dir = scratch("lattice-cmaes-resume");
    let _ = std::fs::remove_dir_all(&dir);
    let mut stopped_spec = RunSpec {
        checkpoint_dir: Some(dir),
        ..spec
    };
    let mut calls = 0;
    let stopped = design::run(&model, &stopped_spec, &mut |_| {
        calls += 1;
        calls < 2
    });
    assert!(matches!(stopped, Err(aero::Error::Cancelled(_))));
    stopped_spec.resume = true;
    let resumed = design::run(&model, &stopped_spec, &mut |_| true).unwrap();
    assert_eq!(resumed.curve, outcome.curve);
    assert_eq!(resumed.best, outcome.best);
    let q = &resumed.report;
    assert_eq!(q.tunnel_evaluations, r.tunnel_evaluations);
    assert_eq!(q.improvement_pct_finer_grid, r.improvement_pct_finer_grid);
}

#[test]
fn multifidelity_ranks_particle_candidates_in_the_lattice() {
    let model = car();
    let mut config = lattice_config();
    config.tunnel = aero::tunnel::TunnelDef {
        solver: Solver::Free,
        particles: 1500,
        bursts: 1,
        ..config.tunnel
    };
    config.heldout.seeds = 2;
    let spec = RunSpec {
        evaluations: Some(40),
        ..RunSpec::new(Method::MultiFidelity, 40, 3, config.clone())
    };
    let outcome = design::run(&model, &spec, &mut |_| true).unwrap();
    let r = &outcome.report;
    assert_eq!(
        (r.method.as_str(), r.solver.as_str()),
        ("multifidelity", "lattice")
    );
    assert!(r.finer_grid.is_some());
    // The original competes in the lattice ranking, so the choice is never worse than it.
    let s = r.selection.as_ref().unwrap();
    assert!(s.chosen_improvement >= 0.0, "{s:?}");
    assert!(
        r.tunnel_evaluations > r.env_steps,
        "lattice evaluations are counted too"
    );
    // A lattice tunnel for the search is refused with the reason.
    let mut wrong = spec.clone();
    wrong.config.tunnel.solver = Solver::Lattice;
    match design::run(&model, &wrong, &mut |_| true) {
        Err(e) => assert!(e.to_string().contains("particle tunnel"), "{e}"),
        Ok(_) => panic!("multifidelity accepted a lattice search tunnel"),
    }
}

#[test]
fn particle_runs_choose_among_candidates_and_cross_check_in_the_lattice() {
    let model = car();
    let mut config = design_common::quick_config();
    config.selection.seeds = 2;
    let spec = RunSpec {
        lattice_check: true,
        ..RunSpec::new(Method::Random, 40, 5, config)
    };
    let outcome = design::run(&model, &spec, &mut |_| true).unwrap();
    let r = &outcome.report;
    assert_eq!(r.solver, "free");
    let s = r.selection.as_ref().unwrap();
    assert_eq!((s.candidates, s.seeds), (8, 2));
    assert!(s.chosen_rank < 8);
    let check = r.lattice_check.as_ref().expect("lattice check on");
    assert_eq!(r.improvement_pct_lattice, Some(check.improvement_pct));
    assert_eq!((check.nx, check.ny), (model.nx(), model.ny()));
    assert!(check.original.lattice_steps > 0 && check.optimised.lattice_steps > 0);
}

#[test]
fn train_cli_on_the_lattice_writes_the_report_and_the_side_view() {
    let dir = scratch("train-lattice");
    let config = dir.join("c.toml");
    std::fs::write(
        &config,
        "[env]\ngrid_x = 4\ngrid_y = 2\nmax_cut = 2\nmax_add = 2\ntime_horizon = 4\n\
         [tunnel]\nsolver = \"lattice\"\nlattice_tolerance = 0.02\n[ppo]\nenvs = 2\npreset = \"lattice\"\n",
    )
    .unwrap();
    let out = dir.join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_aero"))
        .args([
            "train",
            "--car",
            "f1",
            "--nx",
            "16",
            "--method",
            "ppo",
            "--evaluations",
            "20",
        ])
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["solver"], "lattice");
    assert!(report["improvement_pct_finer_grid"]["drag_force"].is_number());
    for f in ["side_view.png", "best_model.obj", "report.md", "curves.png"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // Bad budgets are refused before any work.
    let o = Command::new(env!("CARGO_BIN_EXE_aero"))
        .args([
            "train",
            "--car",
            "f1",
            "--solver",
            "lattice",
            "--evaluations",
            "1",
        ])
        .arg("--out")
        .arg(dir.join("bad"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--evaluations"));
}
