//! Colour pictures: heat maps, shaded height pictures and side views.

use crate::common::read_rgb_png as read_rgb;
use std::path::PathBuf;

use aero::model::image::{
    save_heatmap_png, save_heatmap_png_with, save_heights_png, upscale_factor, viridis, HeatScale,
};
use aero::model::VoxelModel;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aero-model-image-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn heatmap_is_upscaled_and_uses_the_colour_map() {
    let (nx, ny) = (8, 4);
    let values: Vec<f32> = (0..nx * ny).map(|k| k as f32).collect();
    let path = temp("heat.png");
    save_heatmap_png(&path, nx, ny, &values).unwrap();
    let (w, h, px) = read_rgb(&path);
    let s = upscale_factor(nx, ny);
    assert!(s > 1);
    assert_eq!((w, h), (nx * s, ny * s));
    let at = |x: usize, y: usize| {
        [
            px[(y * w + x) * 3],
            px[(y * w + x) * 3 + 1],
            px[(y * w + x) * 3 + 2],
        ]
    };
    assert_eq!(at(0, 0), viridis(0.0));
    assert_eq!(at(w - 1, h - 1), viridis(1.0));
    // Column (i=3, j=1) covers an s x s block.
    let mid = viridis(11.0 / 31.0);
    assert_eq!(at(3 * s, s), mid);
    assert_eq!(at(4 * s - 1, 2 * s - 1), mid);
    // The map's ends differ, and it brightens monotonically in green.
    assert_ne!(viridis(0.0), viridis(1.0));
    assert!((0..10).all(|k| viridis(k as f32 / 10.0)[1] < viridis((k + 1) as f32 / 10.0)[1]));
}

#[test]
fn heatmap_rejects_bad_input() {
    let path = temp("bad.png");
    assert!(save_heatmap_png(&path, 4, 4, &[0.0; 15]).is_err());
    assert!(save_heatmap_png(&path, 0, 4, &[]).is_err());
    let mut values = vec![1.0; 16];
    values[5] = f32::NAN;
    assert!(save_heatmap_png(&path, 4, 4, &values).is_err());
    // The scale starts at 0: a constant positive field is all top colour, all-zero all low.
    save_heatmap_png(&path, 4, 4, &[3.0; 16]).unwrap();
    let (_, _, px) = read_rgb(&path);
    assert!(px.chunks(3).all(|c| c == viridis(1.0)));
    save_heatmap_png(&path, 4, 4, &[0.0; 16]).unwrap();
    let (_, _, px) = read_rgb(&path);
    assert!(px.chunks(3).all(|c| c == viridis(0.0)));
}

#[test]
fn heights_picture_writes_for_every_preset() {
    for name in aero::model::PRESETS {
        let model = VoxelModel::preset(name, 64).unwrap();
        let path = temp(&format!("{name}.png"));
        save_heights_png(&model, &path).unwrap();
        let (w, h, px) = read_rgb(&path);
        let s = upscale_factor(model.nx(), model.ny());
        assert_eq!((w, h), (model.nx() * s, model.ny() * s));
        // Margin columns are light gray; the car is coloured.
        assert_eq!(&px[..3], &[225, 225, 225]);
        let centre = ((h / 2) * w + w / 2) * 3;
        assert_ne!(&px[centre..centre + 3], &[225, 225, 225]);
    }
}

#[test]
fn log_scale_lifts_the_faint_tail() {
    let values = [0.0, 1.0, 10.0, 1000.0];
    let (lin, log) = (temp("lin.png"), temp("log.png"));
    save_heatmap_png_with(&lin, 4, 1, &values, HeatScale::Linear).unwrap();
    save_heatmap_png_with(&log, 4, 1, &values, HeatScale::Log).unwrap();
    let (w, _, a) = read_rgb(&lin);
    let (_, _, b) = read_rgb(&log);
    let s = w / 4;
    let px = |p: &[u8], i: usize| [p[i * s * 3], p[i * s * 3 + 1], p[i * s * 3 + 2]];
    assert_eq!(px(&a, 2), viridis(10.0 / 1000.0));
    assert_eq!(px(&b, 2), viridis(11.0f32.ln() / 1001.0f32.ln()));
    assert_eq!(px(&b, 0), viridis(0.0));
    assert_eq!(px(&b, 3), viridis(1.0));
}

#[test]
fn side_views_show_the_silhouette_and_sheets_tile_them() {
    use aero::model::image::{save_side_png, save_side_sheet_png};
    // A 4 x 3 car: a step from 1 to 3 voxels along it, and a fixed (tyre) column.
    let dx = 0.5;
    let heights = vec![
        0.5, 0.5, 1.5, 1.5, //
        0.5, 0.0, 1.5, 0.0, //
        0.0, 0.0, 0.0, 1.0,
    ];
    let mut editable: Vec<bool> = heights.iter().map(|&h| h > 0.0).collect();
    editable[11] = false;
    let model = VoxelModel::from_heights(4, 3, dx, heights)
        .unwrap()
        .with_editable(editable)
        .unwrap();
    let path = temp("side.png");
    save_side_png(&model, &path).unwrap();
    let (w, h, px) = read_rgb(&path);
    // 3 voxels tall, one row of sky and the floor line: 5 rows of s pixels.
    let s = upscale_factor(4, 5);
    assert_eq!((w, h), (4 * s, 5 * s));
    let at = |i: usize, row: usize| {
        let k = ((row * s) * w + i * s) * 3;
        [px[k], px[k + 1], px[k + 2]]
    };
    let white = [255, 255, 255];
    assert!((0..4).all(|i| at(i, 0) == white), "sky above the roof");
    assert!((0..4).all(|i| at(i, 4) == [120, 120, 120]), "floor line");
    // Columns 0 and 1 are one voxel tall, columns 2 and 3 three.
    assert!(at(0, 3) != white && at(0, 2) == white && at(1, 2) == white);
    assert!(at(2, 1) != white && at(3, 1) != white);
    // Nearest-column colours: the near row's height colour at full shade.
    assert_eq!(at(0, 3), viridis(0.5 / 3.0));
    // Column 3 is seen at its near row (3 voxels); nothing fixed shows in front of it.
    assert_eq!(at(3, 1), viridis(2.5 / 3.0));

    let sheet = temp("sheet.png");
    let cars = [model.clone(), model.clone(), model];
    save_side_sheet_png(&cars, 2, &sheet).unwrap();
    let (sw, sh, _) = read_rgb(&sheet);
    assert!(sw > w && sh > h, "{sw} x {sh}");
    assert!(save_side_sheet_png(&[], 2, &sheet).is_err());
    assert!(save_side_sheet_png(&cars, 0, &sheet).is_err());
}
