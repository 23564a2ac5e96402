//! `aero validate` as a user runs it: the JSON a script reads, the collision choice, and bad
//! flags → exit code 2 with a one-line message.

use crate::common::aero;

fn validate_json(args: &[&str]) -> serde_json::Value {
    let mut full = vec!["validate", "--json", "--threads", "2"];
    full.extend(args);
    let out = aero(&full);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn json_names_the_case_its_reference_and_the_collision() {
    let v = validate_json(&["--case", "shear-wave", "--cells", "16"]);
    for key in [
        "case",
        "quantity",
        "computed",
        "reference",
        "relative_error",
        "source",
        "cells",
        "steps",
        "seconds",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["case"], "shear-wave");
    assert!(v["relative_error"].as_f64().unwrap() < 0.01, "{v}");
    let parameters = v["parameters"].as_str().unwrap();
    assert!(parameters.ends_with("regularised collision"), "{v}");
}

/// `--collision trt` runs the two-relaxation-time collision, whose walls sit exactly
/// half-way: Poiseuille to float precision, where the regularised default is 0.1 % off.
#[test]
fn collision_trt_places_the_channel_walls_exactly() {
    let trt = validate_json(&["--case", "poiseuille", "--collision", "trt"]);
    assert!(trt["parameters"]
        .as_str()
        .unwrap()
        .ends_with("trt collision"));
    let trt_error = trt["relative_error"].as_f64().unwrap();
    let reg = validate_json(&["--case", "poiseuille"]);
    let reg_error = reg["relative_error"].as_f64().unwrap();
    assert!(trt_error < 1e-3 && reg_error < 3e-3, "{trt} {reg}");
    assert!(trt_error < reg_error, "{trt} {reg}");
}

#[test]
fn bad_values_exit_2_naming_the_flag() {
    for (args, flag) in [
        (vec!["--case", "pipe"], "--case"),
        (
            vec!["--case", "poiseuille", "--collision", "mrt"],
            "--collision",
        ),
        (vec!["--case", "poiseuille", "--re", "10"], "--re"),
        (vec!["--case", "sphere", "--cells", "8"], "--cells"),
        (vec!["--case", "sphere", "--box", "1"], "--box"),
        (vec!["--case", "cylinder", "--box", "8"], "--box"),
        (
            vec!["--case", "sphere", "--radius", "32", "--box", "16"],
            "--radius 32 --box 16: a lattice of",
        ),
        (
            vec!["--case", "poiseuille", "--velocity-set", "d2q9"],
            "--velocity-set",
        ),
        (
            vec!["--case", "poiseuille", "--threads", "100000"],
            "--threads",
        ),
        // 20 GB of lattice: refused before anything is allocated, saying what it needs.
        (
            vec!["--case", "sphere", "--radius", "64"],
            "--radius 64: a lattice of 1024 x 512 x 512 cells (D3Q19) needs 21.1 GB",
        ),
    ] {
        let mut full = vec!["validate"];
        full.extend(args.iter());
        let out = aero(&full);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(flag), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "one-line message: {err}");
    }
}
