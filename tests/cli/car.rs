//! `aero car`: a generated car's files and printout, the kinds, the contact sheet, bad input
//! that writes nothing, and generated cars in the other commands.

use std::path::Path;

use crate::common::{aero, scratch};
use aero::model::family::{Family, Kind};
use aero::model::heightmap::load_png;
use aero::model::VoxelModel;

fn run(args: &[&str]) -> (bool, String, String) {
    let out = aero(args);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn generate_writes_the_height_map_and_its_views_and_prints_the_parameters() {
    let dir = scratch("car-generate");
    let out = dir.join("car.png");
    let (ok, stdout, stderr) = run(&[
        "car",
        "--generate",
        "17",
        "--kind",
        "hatchback",
        "--nx",
        "48",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(ok, "{stderr}");
    assert_eq!(files(&dir), ["car.png", "car_side.png", "car_top.png"]);
    let json: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(json["name"], "hatchback-17");
    assert_eq!(json["kind"], "hatchback");
    assert_eq!(json["split"], "training");
    assert_eq!(json["nx"], 48);
    assert!(json["params"]["roof-height"].as_f64().unwrap() > 1.0);
    assert!(json["params"].get("front-wing-chord").is_none());
    // The PNG is the library's car, and reads back without further flags.
    let expected = VoxelModel::generate(17, &Family::of(&[Kind::Hatchback]).unwrap(), 48).unwrap();
    let back = load_png(&out, None, None).unwrap();
    assert_eq!(back.heights(), expected.heights());
    assert_eq!(back.voxel_size(), expected.voxel_size());

    // Readable output, a held-out seed and named view files.
    let side = dir.join("elsewhere_side.png");
    let (ok, stdout, stderr) = run(&[
        "car",
        "--generate",
        "29",
        "--nx",
        "32",
        "--out",
        dir.join("held.png").to_str().unwrap(),
        "--side",
        side.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("from held-out seed 29"), "{stdout}");
    assert!(
        stdout.contains("length") && stdout.contains(" m\n"),
        "{stdout}"
    );
    assert!(side.exists() && dir.join("held_top.png").exists());

    let (ok, stdout, _) = run(&["car", "--list-kinds"]);
    assert!(ok);
    for kind in aero::model::family::kind_names() {
        assert!(stdout.contains(kind), "{kind} in {stdout}");
    }
    let sheet = dir.join("sheet.png");
    let (ok, stdout, stderr) = run(&[
        "car",
        "--sheet",
        sheet.to_str().unwrap(),
        "--count",
        "4",
        "--nx",
        "32",
        "--split",
        "held-out",
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("-9,") && stdout.contains("-39"), "{stdout}");
    assert!(std::fs::metadata(&sheet).unwrap().len() > 200);
    // One row per kind of the family, each from the kind's own first seeds.
    let (ok, stdout, stderr) = run(&[
        "car",
        "--sheet",
        sheet.to_str().unwrap(),
        "--per-kind",
        "--count",
        "2",
        "--kind",
        "van,racer",
        "--nx",
        "32",
    ]);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains("van-0, van-1, racer-0, racer-1 "),
        "{stdout}"
    );
}

#[test]
fn bad_input_gives_a_clear_error_and_writes_nothing() {
    let dir = scratch("car-bad-input");
    let out = dir.join("car.png");
    let out = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &["--generate", "1", "--kind", "boat", "--out", out],
            "--kind",
        ),
        (&["--generate", "1", "--nx", "8", "--out", out], "--nx"),
        (&["--generate", "1", "--nx", "9000", "--out", out], "--nx"),
        (&["--generate", "1"], "--out"),
        (&["--generate=-3", "--out", out], "--generate"),
        (&["--generate", "abc", "--out", out], "--generate"),
        (
            &["--generate", "1", "--range", "length=9..10", "--out", out],
            "--range",
        ),
        (
            &["--generate", "1", "--range", "length:4..5", "--out", out],
            "--range",
        ),
        (
            &["--generate", "1", "--range", "spoiler=1..2", "--out", out],
            "--range",
        ),
        (&["--sheet", out, "--count", "0"], "--count"),
        (&["--out", out], "--generate"),
    ];
    for (args, flag) in cases {
        let mut all = vec!["car"];
        all.extend_from_slice(args);
        let result = aero(&all);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(flag), "{args:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        assert!(files(&dir).is_empty(), "{args:?} wrote {:?}", files(&dir));
    }
}

#[test]
fn a_generated_car_evaluates_from_its_png_and_by_name() {
    let dir = scratch("car-evaluate");
    let png = dir.join("van.png");
    let (ok, _, stderr) = run(&[
        "car",
        "--generate",
        "5",
        "--kind",
        "van",
        "--nx",
        "32",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let drag = |args: &[&str]| -> f64 {
        let out = aero(args);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let drag = v["drag_force"].as_f64().unwrap();
        assert!(drag.is_finite() && drag > 0.0, "{v}");
        drag
    };
    let png = png.to_str().unwrap();
    drag(&[
        "evaluate",
        "--heightmap",
        png,
        "--solver",
        "lattice",
        "--lattice-max-steps",
        "200",
        "--json",
    ]);
    let particles = ["--particles", "3000", "--seed", "4", "--json"];
    let from_png = drag(&[&["evaluate", "--heightmap", png][..], &particles].concat());
    // The same car by name measures the same.
    let by_name = drag(
        &[
            &["evaluate", "--car", "van:5", "--nx", "32"][..],
            &particles,
        ]
        .concat(),
    );
    assert_eq!(from_png, by_name);
    // generated:SEED is the same car whenever the seed gives that kind.
    let kind = Family::all().kind_of(5).name();
    let same = drag(
        &[
            &["evaluate", "--car", "generated:5", "--nx", "32"][..],
            &particles,
        ]
        .concat(),
    );
    if kind == "van" {
        assert_eq!(same, by_name);
    }
    for (car, needle) in [
        ("boat:1", "unknown kind"),
        ("van:x", "seed"),
        ("van:", "seed"),
    ] {
        let out = aero(&["evaluate", "--car", car, "--nx", "32"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{car}: {stderr}");
        assert!(
            stderr.contains("--car") && stderr.contains(needle),
            "{car}: {stderr}"
        );
    }
}
