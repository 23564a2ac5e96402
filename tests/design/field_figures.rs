//! The labelled field figures: the centre-plane flow and the per-column maps from above.

use std::path::PathBuf;

use aero::design::{plot_column_map, plot_flow_plane, red_blue, ColumnField, FIELD_PIXELS};
use aero::model::image::viridis;
use aero::model::VoxelModel;
use aero::tunnel::FlowPlane;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aero-field-figures-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Width, height and RGB pixels of an 8-bit RGB PNG.
fn read_rgb(path: &std::path::Path) -> (usize, usize, Vec<[u8; 3]>) {
    let (w, h, bytes) = crate::common::read_rgb_png(path);
    (w, h, bytes.chunks(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// A 40 x 12 centre plane: a 16 x 4 car from cell 10, speed rising with height.
fn plane() -> FlowPlane {
    let (nx, nz) = (40, 12);
    let solid: Vec<bool> = (0..nx * nz)
        .map(|k| (10..26).contains(&(k % nx)) && k / nx < 4)
        .collect();
    let speed = (0..nx * nz)
        .map(|k| if solid[k] { 0.0 } else { (k / nx) as f32 / 8.0 })
        .collect();
    FlowPlane {
        nx,
        nz,
        cell_size: 0.05,
        car_start: 10,
        speed,
        solid,
    }
}

#[test]
fn flow_figure_scales_cells_up_and_draws_the_car_in_grey() {
    let path = temp("flow.png");
    let p = plane();
    plot_flow_plane(&path, "test car: speed on the centre plane", &p).unwrap();
    let (w, h, px) = read_rgb(&path);
    // Whole pixels per cell: 960 / 40 = 24.
    let s = FIELD_PIXELS / p.nx;
    assert!(w >= p.nx * s && h >= p.nz * s, "{w} x {h}");
    let count = |c: [u8; 3]| px.iter().filter(|&&q| q == c).count();
    // The car's 64 cells and the two lowest rows' 24 air cells each cover a block of s x s
    // pixels (less the plot's frame, plus a few pixels of the same colour in text).
    let block = (s - 1) * (s - 1);
    assert!(count([128, 128, 128]) >= 64 * block);
    assert!(count(viridis(0.0)) >= 24 * block);
    assert!(count(viridis(1.0 / 12.0)) >= 24 * block);
}

#[test]
fn flow_figure_refuses_bad_planes_with_the_reason() {
    let path = temp("bad-flow.png");
    let mut p = plane();
    p.speed[45] = f32::NAN;
    let e = plot_flow_plane(&path, "", &p).unwrap_err().to_string();
    assert!(e.contains("(x=5, z=1)") && e.contains("finite"), "{e}");
    let mut p = plane();
    p.solid.pop();
    let e = plot_flow_plane(&path, "", &p).unwrap_err().to_string();
    assert!(e.contains("solid flags"), "{e}");
    let mut p = plane();
    p.car_start = 40;
    assert!(plot_flow_plane(&path, "", &p).is_err());
    assert!(!path.exists());
}

/// An 8 x 4 grid with a 6 x 2 car in the middle.
fn small_car() -> VoxelModel {
    let heights = (0..32)
        .map(|k| {
            let (i, j) = (k % 8, k / 8);
            if (1..7).contains(&i) && (1..3).contains(&j) {
                0.2
            } else {
                0.0
            }
        })
        .collect();
    VoxelModel::from_heights(8, 4, 0.1, heights).unwrap()
}

#[test]
fn pressure_map_is_diverging_on_the_car_and_blank_elsewhere() {
    let model = small_car();
    // Overpressure at the front columns, suction behind, 0 where there is no car.
    let cp: Vec<f32> = model
        .heights()
        .iter()
        .enumerate()
        .map(|(k, &h)| match (h > 0.0, k % 8) {
            (false, _) => 0.0,
            (true, 1) => 0.8,
            (true, _) => -0.4,
        })
        .collect();
    let field = ColumnField::PressureCoefficient;
    let scale = field.scale(&[&cp]);
    assert!((scale - 0.8).abs() < 1e-6, "{scale}");
    let path = temp("cp.png");
    let heights = model.heights();
    plot_column_map(&path, "test car: Cp", &model, heights, field, &cp, scale).unwrap();
    let (w, h, px) = read_rgb(&path);
    let s = FIELD_PIXELS / 8;
    assert!(w >= 8 * s && h >= 4 * s, "{w} x {h}");
    let count = |c: [u8; 3]| px.iter().filter(|&&q| q == c).count();
    // Two front columns in the top red, ten behind half-way to blue; the outline covers the
    // footprint's edge pixels.
    assert!(count(red_blue(1.0)) >= 2 * (s - 4) * (s - 4));
    assert!(count(red_blue(-0.5)) >= 10 * (s - 4) * (s - 4));
    assert_eq!(red_blue(0.0), [247, 247, 247]);
    assert!(red_blue(-1.0)[2] > red_blue(-1.0)[0] && red_blue(1.0)[0] > red_blue(1.0)[2]);
}

#[test]
fn collision_map_shares_the_frame_and_refuses_nan() {
    let model = small_car();
    let hits: Vec<f32> = model.heights().iter().map(|&h| h * 50.0).collect();
    let field = ColumnField::Collisions;
    let path = temp("hits.png");
    let scale = field.scale(&[&hits]);
    assert!((scale - 10.0).abs() < 1e-5, "{scale}");
    plot_column_map(&path, "hits", &model, model.heights(), field, &hits, scale).unwrap();
    let (_, _, px) = read_rgb(&path);
    assert!(px.iter().filter(|&&q| q == viridis(1.0)).count() > 12 * 100);

    let mut bad = hits.clone();
    bad[9] = f32::NAN;
    let e = plot_column_map(&path, "", &model, model.heights(), field, &bad, scale)
        .unwrap_err()
        .to_string();
    assert!(e.contains("(i=1, j=1)") && e.contains("finite"), "{e}");
    let e = plot_column_map(&path, "", &model, model.heights(), field, &hits[1..], scale)
        .unwrap_err()
        .to_string();
    assert!(e.contains("31 values"), "{e}");
    assert!(plot_column_map(&path, "", &model, model.heights(), field, &hits, f32::NAN).is_err());
}

#[test]
fn lattice_flow_plane_places_the_car_for_the_metre_axes() {
    use aero::tunnel::{Solver, Tunnel, TunnelDef};
    let model = small_car();
    let def = TunnelDef {
        solver: Solver::Lattice,
        lattice_max_steps: 64,
        ..TunnelDef::default()
    };
    let mut tunnel = Tunnel::new(&model, &def).unwrap();
    tunnel.run().unwrap();
    let plane = tunnel.flow_plane().unwrap();
    assert!((plane.cell_size - 0.1).abs() < 1e-6);
    // The centre row's car starts at column 1 and is two voxels tall.
    let first_solid = (0..plane.nx).find(|&x| plane.solid[x]).unwrap();
    assert_eq!(first_solid, plane.car_start + 1);
    assert!(!plane.solid[2 * plane.nx + first_solid]);
    assert!(plane.solid[plane.nx + first_solid]);
    plot_flow_plane(&temp("lattice-flow.png"), "small car", plane).unwrap();
}
