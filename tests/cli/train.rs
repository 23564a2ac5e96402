//! `aero train` and `aero reproduce` from the outside: outputs, JSON report, bad input,
//! interruption and resume.

use crate::common::{aero, scratch};

use std::path::{Path, PathBuf};
use std::process::Output;

/// A tiny configuration so that a run takes a second or two.
fn tiny_config(dir: &Path) -> PathBuf {
    let path = dir.join("tiny.toml");
    std::fs::write(
        &path,
        "[env]\ngrid_x = 4\ngrid_y = 2\ntime_horizon = 4\n\
         [tunnel]\nparticles = 1500\nbursts = 1\n\
         [heldout]\nseeds = 3\nbursts = 1\n\
         [ppo]\nenvs = 2\n",
    )
    .unwrap();
    path
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn train_writes_every_output_and_json() {
    let dir = scratch("train_outputs");
    let config = tiny_config(&dir);
    let out = dir.join("out");
    let o = aero(&[
        "train",
        "--car",
        "f1",
        "--nx",
        "32",
        "--method",
        "random",
        "--steps",
        "60",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
    for key in [
        "car",
        "objective",
        "method",
        "env_steps",
        "seconds",
        "seed",
        "original",
        "optimised",
        "improvement_pct",
        "improvement_pct_lattice",
        "selection",
    ] {
        assert!(report.get(key).is_some(), "report lacks {key}");
    }
    assert_eq!(report["car"], "f1");
    assert_eq!(report["solver"], "free");
    assert!(report["lattice_check"]["optimised"]["lattice_steps"].as_u64() > Some(0));
    assert_eq!(report["method"], "random");
    assert_eq!(report["objective"], "ke+df+vcc");
    for key in [
        "drag_force",
        "kinetic_energy",
        "collision_count",
        "heightmap_sum",
    ] {
        assert!(report["improvement_pct"][key].is_number(), "{key}");
    }
    for file in [
        "report.json",
        "report.md",
        "curves.csv",
        "curves.png",
        "best_heights.png",
        "best_model.obj",
        "heatmap_before.png",
        "heatmap_after.png",
        "heights_before.png",
        "heights_after.png",
    ] {
        let meta = std::fs::metadata(out.join(file)).unwrap_or_else(|_| panic!("{file} missing"));
        assert!(meta.len() > 0, "{file} empty");
    }
    let csv = std::fs::read_to_string(out.join("curves.csv")).unwrap();
    assert!(csv.starts_with("method,step,"));
    assert!(csv.lines().count() >= 2);
    // The best height map loads back with the car's size.
    let best = aero::model::heightmap::load_png(&out.join("best_heights.png"), None, None).unwrap();
    let original = aero::model::VoxelModel::preset("f1", 32).unwrap();
    assert_eq!((best.nx(), best.ny()), (original.nx(), original.ny()));
}

#[test]
fn bad_input_gives_clear_messages() {
    let dir = scratch("train_bad_input");
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let o = aero(&["train", "--car", "f2", "--out", out]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("f1"), "{}", stderr(&o));
    let o = aero(&[
        "train",
        "--car",
        "f1",
        "--objective",
        "ke+dff",
        "--out",
        out,
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("ke+df+vcc"), "{}", stderr(&o));
    let o = aero(&["train", "--car", "f1", "--method", "sgd", "--out", out]);
    assert!(stderr(&o).contains("cmaes"), "{}", stderr(&o));
    // A mask of the wrong size.
    let mask = dir.join("mask.png");
    let small = aero::model::VoxelModel::from_heights(3, 2, 0.1, vec![0.1; 6]).unwrap();
    aero::model::heightmap::save_png(&small, &mask).unwrap();
    let o = aero(&[
        "train",
        "--car",
        "f1",
        "--mask",
        mask.to_str().unwrap(),
        "--out",
        out,
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("3"), "{}", stderr(&o));
    // An output folder that cannot be created (its parent is a file).
    let file = dir.join("plain-file");
    std::fs::write(&file, b"x").unwrap();
    let o = aero(&[
        "train",
        "--car",
        "f1",
        "--out",
        file.join("sub").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("plain-file"), "{}", stderr(&o));
    let o = aero(&["train", "--out", out]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--car"), "{}", stderr(&o));
    // A budget below CMA-ES's first generation used to run 0 evaluations and exit 0.
    for args in [
        &["--solver", "lattice", "--evaluations", "8"][..],
        &["--method", "cmaes", "--steps", "3"][..],
    ] {
        let mut full = vec!["train", "--car", "f1", "--out", out];
        full.extend_from_slice(args);
        let o = aero(&full);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        let flag = format!("{} {}", args[2], args[3]);
        let err = stderr(&o);
        assert!(
            err.contains(&flag) && err.contains("or more"),
            "{args:?}: {err}"
        );
    }
}
