//! Colour pictures: heat maps and shaded height pictures.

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
