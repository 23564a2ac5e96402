//! The wind tunnel against closed forms: Newtonian drag of x-facing voxel faces,
//! Newton's sine-square law on smooth ramps, energy and mass conservation, N-independence.

use aero::model::VoxelModel;
use aero::tunnel::{evaluate, Metrics, Solver, Surface, Tunnel, TunnelDef};

/// Cold beam of point particles, no friction.
fn cold_beam(restitution: f32, particles: u32) -> TunnelDef {
    TunnelDef {
        particles,
        bursts: 4,
        restitution,
        friction: 0.0,
        particle_radius: 0.0,
        jitter: 0.0,
        margin_side: 0.2,
        margin_top: 0.2,
        margin_upstream: 0.5,
        margin_downstream: 0.5,
        ..TunnelDef::default()
    }
}

/// A plate of full-height columns across the grid at i = 3.
fn plate() -> VoxelModel {
    let (nx, ny, dx) = (10, 20, 0.05);
    let mut h = vec![0.0; nx * ny];
    for j in 0..ny {
        h[j * nx + 3] = 0.6;
    }
    VoxelModel::from_heights(nx, ny, dx, h).unwrap()
}

/// A voxel hemisphere of radius 0.5 m on a 0.05 m grid.
fn hemisphere() -> VoxelModel {
    let (n, dx, radius) = (24, 0.05f32, 0.5f32);
    let c = n as f32 * dx / 2.0;
    let mut h = vec![0.0; n * n];
    for j in 0..n {
        for i in 0..n {
            let (x, y) = ((i as f32 + 0.5) * dx - c, (j as f32 + 0.5) * dx - c);
            let rho2 = x * x + y * y;
            if rho2 < radius * radius {
                h[j * n + i] = (radius * radius - rho2).sqrt();
            }
        }
    }
    VoxelModel::from_heights(n, n, dx, h).unwrap()
}

fn assert_rel(what: &str, got: f64, want: f64, tol: f64) {
    let rel = (got - want).abs() / want.abs();
    assert!(
        rel <= tol,
        "{what}: got {got}, want {want} (relative error {rel:.4} > {tol})"
    );
}

fn assert_conserves_mass(m: &Metrics) {
    assert_eq!(
        m.particles_emitted,
        m.particles_exited + m.particles_absorbed,
        "{m:?}"
    );
}

#[test]
fn voxel_bodies_have_newtonian_drag_coefficient() {
    for model in [plate(), hemisphere()] {
        for e in [0.0f32, 0.5, 1.0] {
            let m = evaluate(&model, &cold_beam(e, 100_000)).unwrap();
            assert_rel("C_d", m.drag_coefficient, 2.0 * (1.0 + e as f64), 0.01);
            assert!(
                m.lift_force.abs() < 1e-9 * m.drag_force,
                "no lift from x faces: {m:?}"
            );
            assert_conserves_mass(&m);
        }
    }
}

/// A smooth ramp rising at `alpha` over most of the grid, full width.
fn ramp(alpha_deg: f64) -> VoxelModel {
    let (nx, ny, dx) = (400usize, 8usize, 0.005f64);
    let (start, end) = (40usize, 360usize);
    let slope = alpha_deg.to_radians().tan();
    let mut h = vec![0.0f32; nx * ny];
    for j in 0..ny {
        for i in start..nx {
            let x = (i.min(end) - start) as f64 + 0.5;
            h[j * nx + i] = (x * dx * slope) as f32;
        }
    }
    VoxelModel::from_heights(nx, ny, dx as f32, h).unwrap()
}

#[test]
fn smooth_ramps_follow_newtons_sine_square_law() {
    for alpha in [10.0f64, 20.0, 30.0, 45.0] {
        for e in [0.0f32, 1.0] {
            let def = TunnelDef {
                surface: Surface::Smooth,
                margin_top: 0.05,
                ..cold_beam(e, 60_000)
            };
            let m = evaluate(&ramp(alpha), &def).unwrap();
            let want = 2.0 * (1.0 + e as f64) * alpha.to_radians().sin().powi(2);
            assert_rel(
                &format!("C_D at {alpha} deg, e = {e}"),
                m.drag_coefficient,
                want,
                0.03,
            );
            assert_conserves_mass(&m);
        }
    }
}

#[test]
fn elastic_walls_conserve_kinetic_energy_and_mass() {
    for surface in [Surface::Voxel, Surface::Smooth] {
        for radius in [0.0f32, 0.02] {
            let def = TunnelDef {
                surface,
                particle_radius: radius,
                jitter: 0.3,
                yaw_deg: 10.0,
                ..cold_beam(1.0, 20_000)
            };
            let m = evaluate(&hemisphere(), &def).unwrap();
            assert!(m.collisions > 0);
            assert!(
                (m.kinetic_energy_ratio - 1.0).abs() < 1e-6,
                "{surface:?} r={radius}: KE ratio {}",
                m.kinetic_energy_ratio
            );
            assert_eq!(m.particles_absorbed, 0);
            assert_conserves_mass(&m);
        }
    }
}

#[test]
fn drag_does_not_depend_on_particle_count() {
    let def = TunnelDef {
        jitter: 0.1,
        ..cold_beam(0.5, 5_000)
    };
    let few = evaluate(&hemisphere(), &def).unwrap();
    let many = evaluate(
        &hemisphere(),
        &TunnelDef {
            particles: 20_000,
            ..def
        },
    )
    .unwrap();
    let se = (few.drag_force_stderr.powi(2) + many.drag_force_stderr.powi(2)).sqrt();
    assert!(se > 0.0);
    assert!(
        (few.drag_force - many.drag_force).abs() <= 3.0 * se,
        "N: {} ± {}, 4N: {} ± {}",
        few.drag_force,
        few.drag_force_stderr,
        many.drag_force,
        many.drag_force_stderr
    );
}

#[test]
fn same_seed_same_metrics_for_any_thread_count() {
    let base = TunnelDef {
        jitter: 0.2,
        particle_radius: 0.01,
        ..cold_beam(0.5, 30_000)
    };
    for solver in [Solver::Free, Solver::Collisional] {
        let def = TunnelDef {
            solver,
            particles: if solver == Solver::Free {
                30_000
            } else {
                3_000
            },
            ..base.clone()
        };
        let run = |threads| {
            let mut t = Tunnel::new(
                &hemisphere(),
                &TunnelDef {
                    threads,
                    ..def.clone()
                },
            )
            .unwrap();
            let m = *t.run().unwrap();
            (m, t.heatmap().to_vec())
        };
        let (m1, h1) = run(1);
        let (m2, h2) = run(2);
        assert_eq!(format!("{m1:?}"), format!("{m2:?}"));
        assert_eq!(h1, h2);
        let (m3, _) = run(0);
        assert_eq!(format!("{m1:?}"), format!("{m3:?}"));
    }
}

fn run_by_steps(tunnel: &mut Tunnel) -> Metrics {
    tunnel.reset();
    let def = tunnel.def().clone();
    let total = def.particles as u64 * def.bursts as u64;
    let mut frames = 0;
    while tunnel.metrics().particles_emitted < total || !tunnel.particles().is_empty() {
        tunnel.step(10).unwrap();
        frames += 1;
        assert!(frames < 100_000);
        if frames == 3 {
            assert!(
                !tunnel.particles().is_empty(),
                "particles are visible while stepping"
            );
        }
    }
    *tunnel.metrics()
}

#[test]
fn stepping_gives_the_same_metrics_as_run() {
    // A cold beam: stepped particles start further upstream on the same lines, so the
    // results agree to rounding.
    let def = TunnelDef {
        bursts: 2,
        ..cold_beam(0.5, 5_000)
    };
    let mut tunnel = Tunnel::new(&hemisphere(), &def).unwrap();
    let ran = *tunnel.run().unwrap();
    let stepped = run_by_steps(&mut tunnel);
    assert_rel("drag", stepped.drag_force, ran.drag_force, 1e-6);
    assert_rel("KE", stepped.kinetic_energy, ran.kinetic_energy, 1e-6);
    assert_eq!(stepped.collisions, ran.collisions);
    assert_conserves_mass(&stepped);
    // With turbulence the paths differ; the metrics agree within noise.
    let def = TunnelDef {
        jitter: 0.1,
        bursts: 6,
        ..def
    };
    let mut tunnel = Tunnel::new(&hemisphere(), &def).unwrap();
    let ran = *tunnel.run().unwrap();
    let stepped = run_by_steps(&mut tunnel);
    let se = (ran.drag_force_stderr.powi(2) + stepped.drag_force_stderr.powi(2)).sqrt();
    assert!(
        (ran.drag_force - stepped.drag_force).abs() <= 3.0 * se,
        "{ran:?} vs {stepped:?}"
    );
}

#[test]
fn collisional_solver_conserves_mass_and_agrees_when_dilute() {
    let def = TunnelDef {
        solver: Solver::Collisional,
        particle_radius: 0.002,
        bursts: 3,
        ..cold_beam(0.5, 4_000)
    };
    let m = evaluate(&hemisphere(), &def).unwrap();
    assert_conserves_mass(&m);
    let free = evaluate(
        &hemisphere(),
        &TunnelDef {
            solver: Solver::Free,
            ..def
        },
    )
    .unwrap();
    let se = (m.drag_force_stderr.powi(2) + free.drag_force_stderr.powi(2))
        .sqrt()
        .max(1e-3 * free.drag_force);
    assert!(
        (m.drag_force - free.drag_force).abs() <= 4.0 * se,
        "{} vs {}",
        m.drag_force,
        free.drag_force
    );
}

#[test]
fn set_heights_changes_the_result_and_checks_input() {
    let model = plate();
    let mut tunnel = Tunnel::new(&model, &cold_beam(0.5, 10_000)).unwrap();
    let before = tunnel.run().unwrap().drag_force;
    let lower: Vec<f32> = model.heights().iter().map(|h| h * 0.5).collect();
    tunnel.set_heights(&lower).unwrap();
    let after = tunnel.run().unwrap().drag_force;
    assert_rel("half plate", after, before * 0.5, 0.03);
    assert!(tunnel.set_heights(&lower[1..]).is_err());
    let mut bad = lower.clone();
    bad[5] = f32::NAN;
    assert!(tunnel.set_heights(&bad).is_err());
    assert_eq!(tunnel.heights(), &lower[..]);
}

/// With the domain held fixed, each hit of a cold beam on an x-facing face returns the particle
/// upstream at `e·U`, so `1 − KE_out/KE_in = (1 − e²)·A/A_inlet`: the lost fraction is
/// proportional to the frontal area `A`. Raising the tallest column keeps that law and the
/// emitted mass; a domain that followed the car would enlarge the inlet instead and make the
/// taller car look better in kinetic energy and collision count.
#[test]
fn reserved_domain_keeps_designs_comparable() {
    let model = VoxelModel::preset("f1", 48).unwrap();
    let dx = model.voxel_size();
    let def = TunnelDef {
        particles: 1 << 16,
        ..cold_beam(0.5, 1 << 16)
    };
    let (tallest, top) = model
        .heights()
        .iter()
        .enumerate()
        .fold((0, 0.0f32), |a, (k, &h)| if h > a.1 { (k, h) } else { a });
    let mut raised = model.heights().to_vec();
    raised[tallest] = top + 4.0 * dx;
    let reserve = (top + 4.0 * dx) as f64;

    let mut tunnel = Tunnel::new(&model, &def).unwrap();
    assert!(tunnel.reserve_height(f64::NAN).is_err());
    assert!(tunnel.reserve_height(-1.0).is_err());
    tunnel.reserve_height(reserve).unwrap();
    assert!((tunnel.domain_height() - reserve).abs() < 1e-6);
    let before = *tunnel.run().unwrap();
    tunnel.set_heights(&raised).unwrap();
    let after = *tunnel.run().unwrap();
    assert!((tunnel.domain_height() - reserve).abs() < 1e-6);
    assert_eq!(before.particles_emitted, after.particles_emitted);
    assert!(after.frontal_area > before.frontal_area);
    let lost = |m: &Metrics| 1.0 - m.kinetic_energy_ratio;
    assert_rel(
        "lost energy per frontal area",
        lost(&after) / lost(&before),
        after.frontal_area / before.frontal_area,
        0.02,
    );
    assert!(after.kinetic_energy < before.kinetic_energy);
    // Lowering the car again keeps the domain: the original's numbers come back exactly.
    tunnel.set_heights(model.heights()).unwrap();
    assert_eq!(tunnel.run().unwrap().kinetic_energy, before.kinetic_energy);

    // Without the reservation the domain grows with the raised column and KE jumps.
    let mut growing = Tunnel::new(&model, &def).unwrap();
    let small = *growing.run().unwrap();
    growing.set_heights(&raised).unwrap();
    assert!(growing.domain_height() > top as f64 + 3.5 * dx as f64);
    assert!(growing.run().unwrap().kinetic_energy > 1.1 * small.kinetic_energy);
}

#[test]
fn invalid_definitions_are_rejected_with_the_field_name() {
    let model = plate();
    for (def, field) in [
        (
            TunnelDef {
                air_speed_mph: 5.0,
                ..TunnelDef::default()
            },
            "air_speed_mph",
        ),
        (
            TunnelDef {
                air_speed_mph: 500.0,
                ..TunnelDef::default()
            },
            "air_speed_mph",
        ),
        (
            TunnelDef {
                particle_radius: -1.0,
                ..TunnelDef::default()
            },
            "particle_radius",
        ),
        (
            TunnelDef {
                restitution: f32::NAN,
                ..TunnelDef::default()
            },
            "restitution",
        ),
        (
            TunnelDef {
                particles: 0,
                ..TunnelDef::default()
            },
            "particles",
        ),
    ] {
        let err = Tunnel::new(&model, &def)
            .err()
            .expect("must fail")
            .to_string();
        assert!(err.contains(field), "{err}");
    }
}
