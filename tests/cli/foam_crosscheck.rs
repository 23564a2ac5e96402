//! `scripts/foam_crosscheck.py`: aero's lattice and OpenFOAM on the same cells, end to end on
//! a box of a few thousand cells (about 4 s), and its refusal of bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common::{have_tools, repo_root, scratch, test_all};

fn crosscheck(args: &[&str]) -> Output {
    Command::new("python3")
        .arg(repo_root().join("scripts/foam_crosscheck.py"))
        .args(["--aero", env!("CARGO_BIN_EXE_aero")])
        .args(args)
        .output()
        .expect("run python3")
}

/// OpenFOAM's environment script, or None (with a skip message) when OpenFOAM is missing.
fn foam_bashrc(test: &str) -> Option<PathBuf> {
    let path = std::env::var_os("FOAM_BASHRC")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/share/openfoam/etc/bashrc"));
    if path.is_file() {
        return Some(path);
    }
    assert!(
        !test_all(),
        "{test}: OpenFOAM is required (AERO_TEST_ALL=1) but {} is missing",
        path.display()
    );
    eprintln!(
        "SKIPPED {test}: OpenFOAM is not installed ({} is missing)",
        path.display()
    );
    None
}

#[test]
fn a_small_box_runs_in_both_solvers() {
    let test = "a_small_box_runs_in_both_solvers";
    if !have_tools(test, &["python3"]) {
        return;
    }
    let Some(bashrc) = foam_bashrc(test) else {
        return;
    };
    let out_dir = scratch("foam-crosscheck");
    let out = crosscheck(&[
        "--box",
        "8x4x3",
        "--out",
        out_dir.to_str().unwrap(),
        "--foam-bashrc",
        bashrc.to_str().unwrap(),
        "--",
        "--lattice-reynolds",
        "100",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("results.json")).unwrap()).unwrap();
    let row = &rows[0];
    let cells: Vec<usize> = row["cells"]
        .as_str()
        .unwrap()
        .split('x')
        .map(|n| n.parse().unwrap())
        .collect();
    // The OpenFOAM mesh is the lattice without the box's 8 x 4 x 3 solid cells.
    let fluid = cells.iter().product::<usize>() - 8 * 4 * 3;
    assert_eq!(row["foam_cells"].as_u64(), Some(fluid as u64), "{row}");
    // A pipeline check, not a physics one: the drags are of the same size (BENCHMARKS.md
    // has the measured agreement).
    let ratio = row["ratio"].as_f64().unwrap();
    assert!((0.5..2.0).contains(&ratio), "{row}");
    assert!(row["foam_drag_viscous_N"].as_f64().unwrap() > 0.0, "{row}");
    // The faces across the stream carry all of OpenFOAM's pressure drag (the sides and the
    // top push across it), so summing them face by face must give its forces' figure.
    let num = |k: &str| row[k].as_f64().unwrap_or_else(|| panic!("{k} in {row}"));
    let faces = num("foam_front_face_pressure_N") - num("foam_rear_face_pressure_N");
    let pressure = num("foam_drag_pressure_N");
    assert!((faces - pressure).abs() <= 0.01 * pressure.abs(), "{row}");
    let aero_faces = num("aero_front_face_pressure_N") - num("aero_rear_face_pressure_N");
    assert!(
        (aero_faces - num("aero_face_pressure_drag_N")).abs() <= 1e-9 * aero_faces.abs(),
        "{row}"
    );
    assert!((0.5..2.0).contains(&(aero_faces / pressure)), "{row}");
    // aero's drag is the momentum exchange; the faces' pressure and friction come beside it.
    let aero_drag = num("aero_drag_N");
    assert!(
        (aero_drag - num("aero_momentum_exchange_N")).abs() <= 1e-9 * aero_drag.abs(),
        "{row}"
    );
    assert!(num("aero_face_friction_N") > 0.0, "{row}");
    let table = std::fs::read_to_string(out_dir.join("results.md")).unwrap();
    assert!(table.contains("| box-8x4x3 |"), "{table}");
    assert!(Path::new(&out_dir.join("results.csv")).is_file());
}

#[test]
fn bad_input_names_the_flag() {
    if !have_tools("bad_input_names_the_flag", &["python3"]) {
        return;
    }
    for (args, flag) in [
        (vec!["--box", "8x4"], "--box"),
        (vec!["--car", "f1", "--", "--solver", "free"], "--solver"),
        (vec!["--car", "f1", "--nx", "2"], "--nx"),
        (vec!["--car-heightmap", "/nonexistent/car.png"], "car.png"),
        (
            vec!["--car", "f1", "--foam-bashrc", "/nonexistent/bashrc"],
            "--foam-bashrc",
        ),
    ] {
        let out = crosscheck(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_ne!(out.status.code(), Some(0), "{args:?}");
        assert!(err.contains(flag), "{args:?}: {err}");
    }
}
