//! The lattice-Boltzmann solver against closed forms and published benchmarks, at small
//! resolution (BENCHMARKS.md has the same cases at the resolution the figures quote).

use aero::flow::cases::{run, CaseOptions};
use aero::flow::Velocities;

fn case(name: &str, o: CaseOptions) -> aero::flow::cases::Validation {
    let v = run(name, &o).unwrap();
    eprintln!("{v:?}");
    v
}

#[test]
fn poiseuille_profile_is_exact_with_the_magic_trt_parameter() {
    let v = case("poiseuille", CaseOptions::default());
    assert!(v.relative_error < 1e-3, "{v:?}");
    let v = case(
        "poiseuille",
        CaseOptions {
            velocities: Velocities::D3Q27,
            cells: Some(8),
            ..Default::default()
        },
    );
    assert!(v.relative_error < 1e-3, "{v:?}");
}

#[test]
fn shear_wave_decays_at_the_configured_viscosity() {
    let v = case("shear-wave", CaseOptions::default());
    assert!(v.relative_error < 0.01, "{v:?}");
}

// At radius 4 cells in a box 8 diameters across, the staircase surface and the confinement
// raise C_d by 20-30 %; BENCHMARKS.md has the resolution study. The bound catches a broken
// solver (wrong viscosity, force or boundary), which is off by far more.
const SPHERE_TOLERANCE: f64 = 0.35;

#[test]
fn sphere_drag_follows_schiller_naumann_at_re_10() {
    let v = case(
        "sphere",
        CaseOptions {
            reynolds: Some(10.0),
            ..Default::default()
        },
    );
    assert!(v.relative_error < SPHERE_TOLERANCE, "{v:?}");
}

#[test]
fn sphere_drag_follows_schiller_naumann_at_re_100() {
    let v = case(
        "sphere",
        CaseOptions {
            reynolds: Some(100.0),
            ..Default::default()
        },
    );
    assert!(v.relative_error < SPHERE_TOLERANCE, "{v:?}");
}
