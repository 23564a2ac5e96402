//! `aero voxelize`: output files, JSON fields, flag errors.

use std::path::{Path, PathBuf};
use std::process::Command;

use aero::model::heightmap::load_png;
use aero::model::mesh::{load_mesh, voxelize, MeshOptions, Orientation};

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aero-voxelize-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A Blender-oriented (Z up, front towards −Y) car-like block: a box with a cabin, as an
/// ASCII OBJ in centimetres.
fn write_blender_car(path: &Path) {
    let boxes = [
        ([-90.0, -230.0, 0.0], [90.0, 230.0, 70.0]),
        ([-70.0, -40.0, 70.0], [70.0, 120.0, 130.0]),
    ];
    let mut text = String::from("# car\no car\n");
    let mut faces = String::new();
    for (b, (lo, hi)) in boxes.iter().enumerate() {
        for k in 0..8 {
            let x = if k & 1 == 0 { lo[0] } else { hi[0] };
            let y = if k & 2 == 0 { lo[1] } else { hi[1] };
            let z = if k & 4 == 0 { lo[2] } else { hi[2] };
            text += &format!("v {x} {y} {z}\n");
        }
        let o = b * 8 + 1;
        for q in [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ] {
            faces += &format!("f {} {} {} {}\n", o + q[0], o + q[1], o + q[2], o + q[3]);
        }
    }
    std::fs::write(path, text + &faces).unwrap();
}

fn aero() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aero"))
}

#[test]
fn voxelize_writes_a_self_describing_height_map_and_json() {
    let mesh = temp("car.obj");
    write_blender_car(&mesh);
    let out = temp("car.png");
    let obj = temp("car-voxels.obj");
    let result = aero()
        .arg("voxelize")
        .arg(&mesh)
        .args([
            "--nx",
            "64",
            "--from",
            "blender",
            "--unit",
            "cm",
            "--supersample",
            "2",
            "--json",
        ])
        .arg("--out")
        .arg(&out)
        .arg("--obj")
        .arg(&obj)
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let stdout = String::from_utf8(result.stdout).unwrap();
    let json: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let mut keys: Vec<&str> = json
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    keys.sort();
    assert_eq!(
        keys,
        [
            "degenerate_triangles",
            "duplicate_triangles",
            "height",
            "length",
            "nx",
            "ny",
            "seconds",
            "triangles",
            "voxel_size",
            "width"
        ]
    );
    assert_eq!(json["nx"], 64);
    assert_eq!(json["triangles"], 24);
    assert!((json["length"].as_f64().unwrap() - 4.6).abs() < 1e-4);
    assert!((json["width"].as_f64().unwrap() - 1.8).abs() < 1e-4);
    assert!((json["height"].as_f64().unwrap() - 1.3).abs() < 1e-4);

    // The PNG needs no further flags and matches the library on the same input.
    let model = load_png(&out, None, None).unwrap();
    let options = MeshOptions {
        nx: 64,
        orientation: Orientation::BLENDER,
        unit: aero::model::mesh::Unit::Centimetre,
        supersample: 2,
        ..MeshOptions::default()
    };
    let (expected, _) = voxelize(&load_mesh(&mesh).unwrap(), &options).unwrap();
    assert_eq!((model.nx(), model.ny()), (expected.nx(), expected.ny()));
    assert_eq!(model.voxel_size(), expected.voxel_size());
    let step = expected.max_height() / 65535.0;
    for (a, b) in model.heights().iter().zip(expected.heights()) {
        assert!((a - b).abs() <= step, "{a} vs {b}");
    }
    // Cabin (taller) towards the rear of the car: Blender's +Y is aero's +x.
    let j = model.ny() / 2;
    assert!(model.height(10, j) < 0.8 && model.height(40, j) > 1.2);
    // The voxel OBJ was written and loads as a mesh.
    assert!(!load_mesh(&obj).unwrap().indices.is_empty());

    // Text output without --json.
    let text = aero()
        .arg("voxelize")
        .arg(&mesh)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(text.status.success());
    assert!(String::from_utf8_lossy(&text.stdout).contains("columns"));
}

#[test]
fn bad_flags_exit_2_naming_the_flag() {
    let mesh = temp("flags.obj");
    write_blender_car(&mesh);
    let out = temp("flags.png");
    for (args, flag) in [
        (vec!["--nx", "2"], "--nx"),
        (vec!["--unit", "km"], "--unit"),
        (vec!["--from", "maya"], "--from"),
        (vec!["--forward", "+q", "--up", "+z"], "--forward"),
        (vec!["--forward", "+x", "--up", "-x"], "--up"),
        (vec!["--forward", "+x"], "--up"),
        (vec!["--supersample", "9"], "--supersample"),
        (vec!["--scale", "-1"], "--scale"),
        (vec!["--reduce", "median"], "--reduce"),
    ] {
        let result = aero()
            .arg("voxelize")
            .arg(&mesh)
            .arg("--out")
            .arg(&out)
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(result.status.code(), Some(2), "{args:?}");
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(stderr.contains(flag), "{args:?}: {stderr}");
    }
    let missing = temp("missing.stl");
    let result = aero()
        .arg("voxelize")
        .arg(&missing)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(result.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&result.stderr).contains("missing.stl"));
}
