//! Unit tests of the lattice tunnel: its geometry, faces, free stream and hints.

use super::*;

/// An empty tunnel (a car of zero height) with the settings `def`, run for
/// `flow_throughs` domain lengths at the inflow speed from the uniform inflow state.
fn empty_tunnel(def: &TunnelDef, flow_throughs: f64) -> (Geometry, Lattice) {
    let (nx, ny, voxel) = (16, 6, 0.25);
    let g = Geometry::new(def, nx, ny, voxel, 1.0).unwrap();
    let domain = g.domain(g.mask(&vec![0.0; nx * ny], voxel).unwrap());
    let relax =
        Relaxation::for_viscosity(g.nu as f32, def.lattice_smagorinsky).with(def.lattice_collision);
    let mut lattice = Lattice::new(def.lattice_velocity_set, &domain, relax, g.inflow).unwrap();
    for _ in 0..(flow_throughs * g.n[0] as f64 / g.u_lat) as usize {
        lattice.step();
    }
    (g, lattice)
}

/// The hint of a diverged run names what can change: lattice_reynolds can be lowered
/// only once set; at the default 0 it is set below the car's own.
#[test]
fn the_divergence_hint_fits_the_reynolds_setting() {
    let set = TunnelDef {
        lattice_reynolds: 2000.0,
        ..TunnelDef::default()
    };
    let hint = divergence_hint(&set, 2000.0);
    assert!(hint.contains("lower lattice_reynolds (now 2000)"), "{hint}");
    let hint = divergence_hint(&TunnelDef::default(), 1.05e7);
    assert!(
        hint.contains("set lattice_reynolds below the car's own 1.050e7")
            && !hint.contains("lower lattice_reynolds"),
        "{hint}"
    );
}

/// Velocities of the fluid cells with `x` in `xs`.
fn velocities_at(g: &Geometry, lattice: &Lattice, xs: std::ops::Range<usize>) -> Vec<[f32; 3]> {
    let mut out = Vec::new();
    for z in 0..g.n[2] {
        for y in 0..g.n[1] {
            for x in xs.clone() {
                out.extend(lattice.moments(x, y, z).map(|(_, u)| u));
            }
        }
    }
    out
}

/// |u − inflow|², cells²/step².
fn deviation2(g: &Geometry, u: &[f32; 3]) -> f64 {
    (0..3).map(|a| ((u[a] - g.inflow[a]) as f64).powi(2)).sum()
}

/// A lattice Reynolds number low enough (ν = 0.01 cells²/step on the 16-cell car) for
/// either collision to be linearly stable at the default lattice speed, so that the
/// checks below see the boundaries alone.
fn stable(yaw_deg: f32) -> TunnelDef {
    TunnelDef {
        solver: super::super::Solver::Lattice,
        lattice_reynolds: 160.0,
        yaw_deg,
        ..TunnelDef::default()
    }
}

/// Under yaw the cross-wind crosses the empty tunnel at its far-field speed: with
/// free-slip sides it would be turned back along x, most of all downstream.
#[test]
fn the_cross_wind_of_a_yawed_tunnel_crosses_it() {
    let (g, lattice) = empty_tunnel(&stable(10.0), 2.0);
    let far = g.inflow[1] as f64;
    assert!((far - 0.1 * 10f64.to_radians().sin()).abs() < 1e-7);
    for x in [g.n[0] / 4, g.n[0] / 2, 3 * g.n[0] / 4] {
        let u = velocities_at(&g, &lattice, x..x + 1);
        let v = u.iter().map(|u| u[1] as f64).sum::<f64>() / u.len() as f64;
        assert!(
            (v - far).abs() < 0.02 * far,
            "cross-wind {v} at x = {x}, far field {far}"
        );
    }
}

/// A uniform stream through the empty tunnel stays uniform with either velocity set:
/// inlet, outlet, sides, top and rolling road add nothing to it.
#[test]
fn an_empty_tunnel_keeps_its_stream_uniform() {
    for velocities in [flow::Velocities::D3Q19, flow::Velocities::D3Q27] {
        let def = TunnelDef {
            lattice_velocity_set: velocities,
            ..stable(0.0)
        };
        let (g, lattice) = empty_tunnel(&def, 3.0);
        let worst = velocities_at(&g, &lattice, 0..g.n[0])
            .iter()
            .map(|u| deviation2(&g, u).sqrt())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-4 * g.u_lat,
            "{velocities:?}: largest deviation {worst} cells/step"
        );
    }
}

/// At the defaults (the car's Reynolds number, ν ≈ 2e-7 cells²/step, lattice speed 0.1)
/// the stream stays quiet too: with TRT its rms deviation grew to 0.31 of the inflow speed
/// within about a thousand steps; the regularised collision keeps it near 3e-4.
#[test]
fn an_empty_tunnel_at_the_defaults_stays_quiet() {
    let def = TunnelDef {
        solver: super::super::Solver::Lattice,
        ..TunnelDef::default()
    };
    let (g, lattice) = empty_tunnel(&def, 5.0);
    let u = velocities_at(&g, &lattice, 1..g.n[0] - 1);
    let rms = (u.iter().map(|u| deviation2(&g, u)).sum::<f64>() / u.len() as f64).sqrt();
    assert!(rms < 0.01 * g.u_lat, "rms deviation {rms} cells/step");
}

/// The freestream of the empty tunnel (BENCHMARKS.md): rms of the velocity's deviation
/// from the inflow over the cells between the first and the last layer, as a fraction of
/// the inflow speed, at the defaults and at lower lattice Reynolds numbers and speeds.
/// `cargo test --release --lib freestream_noise -- --ignored --nocapture`.
#[test]
#[ignore = "a measurement for BENCHMARKS.md"]
fn freestream_noise() {
    // (lattice_reynolds, lattice_speed); 0 is the car's own Reynolds number.
    let settings = [
        (0.0, 0.1),
        (4000.0, 0.1),
        (1000.0, 0.1),
        (400.0, 0.1),
        (160.0, 0.1),
        (0.0, 0.05),
        (1000.0, 0.05),
    ];
    for (lattice_reynolds, lattice_speed) in settings {
        let def = TunnelDef {
            solver: super::super::Solver::Lattice,
            lattice_reynolds,
            lattice_speed,
            ..TunnelDef::default()
        };
        let (g, lattice) = empty_tunnel(&def, 10.0);
        let u = velocities_at(&g, &lattice, 1..g.n[0] - 1);
        let ms = u.iter().map(|u| deviation2(&g, u)).sum::<f64>() / u.len() as f64;
        println!(
            "lattice_reynolds {lattice_reynolds} (0: the car's), lattice_speed \
             {lattice_speed}: nu {:.2e} cells²/step, rms deviation {:.4} of the inflow speed",
            g.nu,
            ms.sqrt() / g.u_lat
        );
    }
}
