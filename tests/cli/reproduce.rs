//! `aero reproduce` as cells and an assembly: the cells run one by one (`--cell`, in another
//! folder and order) and assembled (`--assemble`) give the tables of the whole command.

use crate::common::{aero, scratch};

use std::path::Path;
use std::process::Output;

/// Settings small enough for every cell to take a fraction of a second.
fn tiny_flags(dir: &Path) -> Vec<String> {
    let config = dir.join("tiny.toml");
    std::fs::write(
        &config,
        "[env]\ngrid_x = 4\ngrid_y = 2\ntime_horizon = 4\n\
         [tunnel]\nparticles = 1500\nbursts = 1\n\
         [heldout]\nseeds = 3\nbursts = 1\n\
         [ppo]\nenvs = 2\n",
    )
    .unwrap();
    [
        "--config",
        config.to_str().unwrap(),
        "--steps",
        // 15 evaluations: the original and a CMA-ES generation of 10 for 8 cells fit.
        "12",
        "--nx",
        "32",
        "--no-lattice-check",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn run(args: &[&str], flags: &[String]) -> Output {
    let mut all: Vec<&str> = args.to_vec();
    all.extend(flags.iter().map(String::as_str));
    aero(&all)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `results.json` without the wall times.
fn numbers(dir: &Path) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.remove("seconds");
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let text = std::fs::read_to_string(dir.join("results.json")).expect("results.json");
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    strip(&mut v);
    v
}

#[test]
fn cells_run_apart_and_assembled_give_the_whole_commands_tables() {
    let dir = scratch("reproduce_cells");
    let flags = tiny_flags(&dir);
    let whole = dir.join("whole");
    let o = run(&["reproduce", "--out", whole.to_str().unwrap()], &flags);
    assert!(o.status.success(), "{}", stderr(&o));

    let parts = dir.join("parts");
    let parts_s = parts.to_str().unwrap();
    let o = aero(&["reproduce", "--plan", "--out", parts_s]);
    assert!(o.status.success(), "{}", stderr(&o));
    let plan: Vec<serde_json::Value> = serde_json::from_slice(&o.stdout).expect("JSON plan");
    assert_eq!(plan.len(), 17);
    let transfer = plan
        .iter()
        .find(|c| c["needs"].is_string())
        .expect("a transfer cell");
    // A transfer before the F1 policy exists says which cell to run first.
    let o = run(
        &[
            "reproduce",
            "--cell",
            transfer["cell"].as_str().unwrap(),
            "--out",
            parts_s,
        ],
        &flags,
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("f1/ke+df+vcc/ppo"), "{}", stderr(&o));
    // Assembling before every cell ran names a missing one.
    let o = run(&["reproduce", "--assemble", "--out", parts_s], &flags);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("has not run"), "{}", stderr(&o));
    // Every cell, the runs in reverse order (they do not depend on each other).
    let (transfers, runs): (Vec<_>, Vec<_>) = plan.iter().partition(|c| c["needs"].is_string());
    for cell in runs.iter().rev().chain(transfers.iter()) {
        let name = cell["cell"].as_str().unwrap();
        let o = run(&["reproduce", "--cell", name, "--out", parts_s], &flags);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let folder = parts.join(cell["dir"].as_str().unwrap());
        assert!(folder.join("report.json").is_file(), "{name}");
    }
    let o = run(
        &[
            "reproduce",
            "--assemble",
            "--out",
            parts_s,
            "--wall-time",
            "12",
        ],
        &flags,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(numbers(&parts), numbers(&whole));
    for file in ["table_drag", "table_ke", "table_vcc"] {
        for ext in ["md", "csv"] {
            let name = format!("{file}.{ext}");
            let a = std::fs::read(whole.join(&name)).unwrap();
            let b = std::fs::read(parts.join(&name)).unwrap();
            assert_eq!(a, b, "{name}");
        }
    }
    for car in ["f1", "duesen-bayern", "corvette-c8"] {
        assert!(parts.join(format!("curves_{car}.png")).is_file());
    }
    let summary = std::fs::read_to_string(parts.join("summary.md")).unwrap();
    assert!(summary.contains("Total wall time: 12 s."), "{summary}");
    // The transfer rows hold a NaN training improvement (written as null) and read back.
    let rows = numbers(&parts);
    let t = rows.as_array().unwrap().last().unwrap();
    assert_eq!(t["method"], "ppo-transfer");
    assert!(t["report"]["best_training_improvement"].is_null());

    // Other settings than the cells had are refused, naming the flag.
    let mut other = flags.clone();
    other[3] = "16".into(); // --steps
    let o = run(&["reproduce", "--assemble", "--out", parts_s], &other);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--steps 12 instead of 16"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn bad_cells_and_flags_are_refused() {
    let dir = scratch("reproduce_bad_cells");
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let o = aero(&["reproduce", "--cell", "f1/ke/cmaes", "--out", out]);
    assert!(!o.status.success());
    // The message lists the cells there are.
    assert!(stderr(&o).contains("f1/ke+df+vcc/cmaes"), "{}", stderr(&o));
    let o = aero(&[
        "reproduce",
        "--cell",
        "f1/ke/ppo",
        "--assemble",
        "--out",
        out,
    ]);
    assert!(!o.status.success());
    let o = aero(&["reproduce", "--assemble", "--wall-time=-3", "--out", out]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--wall-time"), "{}", stderr(&o));
    let o = aero(&["reproduce", "--wall-time", "3", "--out", out]);
    assert!(!o.status.success(), "--wall-time needs --assemble");
}
