//! OBJ export: a closed mesh whose volume is the sum of the column volumes.

use std::collections::HashMap;
use std::path::PathBuf;

use aero::model::obj::{save_obj, save_obj_with, ObjUp};
use aero::model::VoxelModel;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aero-model-obj-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Vertices and polygon faces (0-based) of an OBJ file.
fn parse(path: &PathBuf) -> (Vec<[f64; 3]>, Vec<Vec<usize>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut v = Vec::new();
    let mut f = Vec::new();
    for line in text.lines() {
        let mut parts = line.split_whitespace();
        match parts.next() {
            Some("v") => {
                let c: Vec<f64> = parts.map(|p| p.parse().unwrap()).collect();
                v.push([c[0], c[1], c[2]]);
            }
            Some("f") => f.push(parts.map(|p| p.parse::<usize>().unwrap() - 1).collect()),
            _ => {}
        }
    }
    (v, f)
}

/// Checks the mesh is closed and consistently oriented; returns the enclosed volume.
fn closed_volume(v: &[[f64; 3]], faces: &[Vec<usize>]) -> f64 {
    let mut directed: HashMap<(usize, usize), usize> = HashMap::new();
    for face in faces {
        for k in 0..face.len() {
            *directed
                .entry((face[k], face[(k + 1) % face.len()]))
                .or_default() += 1;
        }
    }
    for (&(a, b), &n) in &directed {
        assert_eq!(n, 1, "edge {a}-{b} used {n} times in one direction");
        assert_eq!(directed.get(&(b, a)), Some(&1), "edge {a}-{b} is open");
    }
    // Divergence theorem over a fan triangulation of each polygon.
    let mut volume = 0.0;
    for face in faces {
        let a = v[face[0]];
        for k in 1..face.len() - 1 {
            let (b, c) = (v[face[k]], v[face[k + 1]]);
            volume += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]);
        }
    }
    volume / 6.0
}

#[test]
fn exported_presets_are_closed_with_the_right_volume() {
    for name in aero::model::PRESETS {
        let model = VoxelModel::preset(name, 48).unwrap();
        let dx = model.voxel_size() as f64;
        let expected: f64 = model
            .voxel_heights()
            .iter()
            .map(|&h| h as f64 * dx * dx)
            .sum();
        for up in [ObjUp::Y, ObjUp::Z] {
            let path = temp(&format!("{name}-{up:?}.obj"));
            save_obj_with(&model, &path, up).unwrap();
            let (v, f) = parse(&path);
            let columns = model.heights().iter().filter(|&&h| h > 0.0).count();
            assert_eq!(f.len(), 6 * columns);
            let volume = closed_volume(&v, &f);
            assert!(
                (volume - expected).abs() <= 1e-4 * expected,
                "{name} {up:?}: {volume} vs {expected}"
            );
            // Up axis: the tallest point is the model's tallest column.
            let up_axis = if up == ObjUp::Y { 1 } else { 2 };
            let top = v.iter().map(|p| p[up_axis]).fold(0.0, f64::max);
            assert!((top - model.max_height() as f64).abs() < 1e-5);
        }
    }
}

#[test]
fn default_export_is_y_up_with_a_documented_header() {
    let model = VoxelModel::from_heights(2, 1, 0.5, vec![1.0, 0.5]).unwrap();
    let path = temp("small.obj");
    save_obj(&model, &path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("Y-up") && text.contains("Blender"), "{text}");
    let (v, f) = parse(&path);
    assert_eq!((v.len(), f.len()), (16, 12));
    // Y-up: (X, Y, Z) = (x, z, -y); the model lies at y in [0, 0.5], so Z in [-0.5, 0].
    assert!(v
        .iter()
        .all(|p| p[2] <= 0.0 && p[2] >= -0.5 && p[1] >= 0.0 && p[1] <= 1.0));
    assert!((closed_volume(&v, &f) - (1.0 + 0.5) * 0.25).abs() < 1e-9);
}

#[test]
fn export_to_an_unwritable_path_names_it() {
    let model = VoxelModel::preset("f1", 16).unwrap();
    let path = temp("no-such-dir").join("car.obj");
    match save_obj(&model, &path) {
        Err(aero::Error::Io { path: p, .. }) => assert!(p.contains("no-such-dir")),
        other => panic!("expected an I/O error, got {other:?}"),
    }
}
