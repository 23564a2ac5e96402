//! Built-in car presets: sizes, symmetry, orientation, whole-voxel heights, errors.

use aero::model::{VoxelModel, PRESETS};
use aero::Error;

/// (name, length, width, height) targets in metres.
const TARGETS: &[(&str, f32, f32, f32)] = &[
    ("f1", 5.6, 2.0, 0.95),
    ("duesen-bayern", 5.5, 2.1, 1.3),
    ("corvette-c8", 4.63, 1.93, 1.23),
];

/// Extent of the non-empty columns: (first i, last i, first j, last j).
fn occupied(m: &VoxelModel) -> (usize, usize, usize, usize) {
    let (mut i0, mut i1, mut j0, mut j1) = (usize::MAX, 0, usize::MAX, 0);
    for j in 0..m.ny() {
        for i in 0..m.nx() {
            if m.height(i, j) > 0.0 {
                i0 = i0.min(i);
                i1 = i1.max(i);
                j0 = j0.min(j);
                j1 = j1.max(j);
            }
        }
    }
    (i0, i1, j0, j1)
}

#[test]
fn presets_have_realistic_sizes_at_any_resolution() {
    assert_eq!(PRESETS, &["f1", "duesen-bayern", "corvette-c8"]);
    for &(name, length, width, height) in TARGETS {
        for nx in [16, 33, 64, 128, 256, 300] {
            let m = VoxelModel::preset(name, nx).unwrap();
            assert_eq!(m.nx(), nx);
            assert_eq!(m.name(), name);
            let dx = m.voxel_size();
            let (i0, i1, j0, j1) = occupied(&m);
            // One empty column of margin at each end and side; the car fills the rest.
            assert_eq!((i0, i1), (1, nx - 2), "{name} nx={nx}");
            assert_eq!((j0, j1), (1, m.ny() - 2), "{name} nx={nx}");
            let car_length = (i1 - i0 + 1) as f32 * dx;
            let car_width = (j1 - j0 + 1) as f32 * dx;
            let tol = |target: f32| (0.03 * target).max(0.5 * dx + 1e-5);
            assert!(
                (car_length - length).abs() <= 1e-4 * length,
                "{name} nx={nx}: length {car_length}"
            );
            assert!(
                (car_width - width).abs() <= tol(width),
                "{name} nx={nx}: width {car_width}"
            );
            let top = m.max_height();
            assert!(
                (top - height).abs() <= tol(height),
                "{name} nx={nx}: height {top}"
            );
        }
    }
}

#[test]
fn presets_are_symmetric_whole_voxel_and_front_first() {
    for &(name, ..) in TARGETS {
        for nx in [16, 64, 256] {
            let m = VoxelModel::preset(name, nx).unwrap();
            let dx = m.voxel_size();
            for j in 0..m.ny() {
                for i in 0..m.nx() {
                    let h = m.height(i, j);
                    assert_eq!(h, m.height(i, m.ny() - 1 - j), "{name} nx={nx} ({i},{j})");
                    let voxels = (h / dx).round();
                    assert_eq!(h, voxels * dx, "{name}: height not whole voxels");
                    assert!(h >= 0.0);
                }
            }
            assert_eq!(m.heights(), m.voxel_heights().as_slice());
            // The front (low x) is low; the tall cabin / engine / wing sits further back.
            let band = |a: f32, b: f32| {
                let (ia, ib) = ((a * nx as f32) as usize, (b * nx as f32) as usize);
                let mut sum = 0.0;
                let mut count = 0;
                for j in 0..m.ny() {
                    for i in ia..ib.max(ia + 1) {
                        sum += m.height(i, j);
                        count += 1;
                    }
                }
                sum / count as f32
            };
            assert!(
                band(0.0, 0.15) < band(0.3, 0.8),
                "{name} nx={nx}: nose is not at low x"
            );
            let top = m.max_height();
            let tallest: Vec<usize> = (0..m.heights().len())
                .filter(|&k| m.heights()[k] == top)
                .map(|k| k % m.nx())
                .collect();
            let imax = tallest.iter().sum::<usize>() / tallest.len();
            assert!(
                imax as f32 > 0.3 * nx as f32,
                "{name}: tallest column too far forward"
            );
        }
    }
}

#[test]
fn editable_mask_is_bodywork_without_wheels() {
    for &(name, ..) in TARGETS {
        let m = VoxelModel::preset(name, 128).unwrap();
        let editable = m.editable();
        let mut body = 0;
        let mut fixed = 0;
        for (k, &h) in m.heights().iter().enumerate() {
            if editable[k] {
                assert!(h > 0.0, "{name}: empty column marked editable");
                body += 1;
            } else if h > 0.0 {
                fixed += 1;
            }
        }
        assert!(
            body > fixed,
            "{name}: {body} editable vs {fixed} wheel columns"
        );
        if name == "f1" {
            // Exposed wheels: the outermost occupied row is all tyre.
            assert!(fixed > 0);
            let j = 1;
            assert!((0..m.nx()).all(|i| !editable[j * m.nx() + i]));
        }
    }
}

#[test]
fn preset_frontal_area_is_plausible() {
    for &(name, _, width, height) in TARGETS {
        let m = VoxelModel::preset(name, 256).unwrap();
        let area = m.frontal_area();
        assert!(
            area > 0.3 * width * height && area < width * height,
            "{name}: {area} m²"
        );
    }
}

#[test]
fn preset_errors_are_clear() {
    match VoxelModel::preset("beetle", 64) {
        Err(Error::InvalidArgument(msg)) => {
            assert!(msg.message.contains("beetle"));
            for name in PRESETS {
                assert!(msg.message.contains(name), "{msg}");
            }
        }
        other => panic!("expected InvalidArgument, got {other:?}"),
    }
    for nx in [0, 1, 15, 2049, 100_000] {
        match VoxelModel::preset("f1", nx) {
            Err(Error::InvalidArgument(msg)) => assert!(msg.message.contains(&nx.to_string())),
            other => panic!("nx={nx}: expected InvalidArgument, got {other:?}"),
        }
    }
}

#[test]
fn height_limits_and_column_bounds() {
    let m = VoxelModel::from_heights(3, 2, 0.5, vec![0.0, 1.0, 0.5, 0.5, 0.0, 1.5]).unwrap();
    assert!(m.height_limits().is_none());
    assert_eq!(m.column_bounds(2, 1), ([1.0, 0.5, 0.0], [1.5, 1.0, 1.5]));
    let lower = vec![0.0; 6];
    let upper = vec![2.0; 6];
    let limited = m
        .clone()
        .with_height_limits(lower.clone(), upper.clone())
        .unwrap();
    assert_eq!(
        limited.height_limits(),
        Some((lower.as_slice(), upper.as_slice()))
    );
    assert!(m
        .clone()
        .with_height_limits(vec![0.0; 5], upper.clone())
        .is_err());
    assert!(m
        .clone()
        .with_height_limits(vec![3.0; 6], upper.clone())
        .is_err());
    assert!(m.clone().with_height_limits(vec![-1.0; 6], upper).is_err());
    assert!(m.with_height_limits(lower, vec![f32::NAN; 6]).is_err());
}
