//! Colour pictures of per-column fields, for reports and figures (not data files: the 16-bit
//! height map of [`super::heightmap`] is the data format).
//!
//! Image column = i (flow from left to right), image row = j, row 0 at the top. Small grids are
//! scaled up by a whole factor so the long side is at least [`MIN_LONG_SIDE`] pixels (at most
//! [`MAX_UPSCALE`] times), each column a square block of pixels.

use std::path::Path;

use super::{VoxelModel, MAX_GRID_SIDE};
use crate::{Error, Result};

/// Target length of the longer image side, pixels, for small grids.
pub const MIN_LONG_SIDE: usize = 512;
/// Largest upscale factor.
pub const MAX_UPSCALE: usize = 16;

/// Viridis, sampled at 9 evenly spaced points (sRGB, 0–255); perceptually uniform and
/// readable in grayscale and by colour-blind readers.
const VIRIDIS: [[f32; 3]; 9] = [
    [68.0, 1.0, 84.0],
    [71.0, 44.0, 122.0],
    [59.0, 81.0, 139.0],
    [44.0, 113.0, 142.0],
    [33.0, 144.0, 141.0],
    [39.0, 173.0, 129.0],
    [92.0, 200.0, 99.0],
    [170.0, 220.0, 50.0],
    [253.0, 231.0, 37.0],
];

/// Colour of `t` in [0, 1] on the viridis map (clamped), RGB.
pub fn viridis(t: f32) -> [u8; 3] {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let pos = t * (VIRIDIS.len() - 1) as f32;
    let k = (pos.floor() as usize).min(VIRIDIS.len() - 2);
    let f = pos - k as f32;
    let mut rgb = [0u8; 3];
    for (c, out) in rgb.iter_mut().enumerate() {
        let v = VIRIDIS[k][c] + (VIRIDIS[k + 1][c] - VIRIDIS[k][c]) * f;
        *out = v.round().clamp(0.0, 255.0) as u8;
    }
    rgb
}

/// How field values map onto the colour map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HeatScale {
    /// Linear from 0 (or the minimum, if negative) to the maximum.
    #[default]
    Linear,
    /// `ln(1 + v − low)` over `ln(1 + max − low)`: shows the faint tail of skewed fields
    /// such as collision counts next to a few hot columns.
    Log,
}

/// Saves a per-column field (`[ny][nx]`, e.g. collisions per column) as a colour PNG on a
/// linear scale (see [`save_heatmap_png_with`]).
pub fn save_heatmap_png(path: &Path, nx: usize, ny: usize, values: &[f32]) -> Result<()> {
    save_heatmap_png_with(path, nx, ny, values, HeatScale::Linear)
}

/// Saves a per-column field as a colour PNG on the chosen scale.
///
/// The low end (0, or the minimum if negative) is dark purple, the maximum bright yellow;
/// an all-zero field is drawn in the low colour. Values must be finite.
pub fn save_heatmap_png_with(
    path: &Path,
    nx: usize,
    ny: usize,
    values: &[f32],
    scale: HeatScale,
) -> Result<()> {
    check_grid(nx, ny, values.len())?;
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(format!(
            "heat-map value at column (i={}, j={}) is {}; values must be finite",
            k % nx,
            k / nx,
            values[k]
        )));
    }
    let low = values.iter().copied().fold(0.0f32, f32::min);
    let high = values.iter().copied().fold(low, f32::max);
    let map = |v: f32| -> f32 {
        match scale {
            HeatScale::Linear => v - low,
            HeatScale::Log => (v - low).ln_1p(),
        }
    };
    let span = map(high);
    let colours: Vec<[u8; 3]> = values
        .iter()
        .map(|&v| viridis(if span > 0.0 { map(v) / span } else { 0.0 }))
        .collect();
    write_rgb(path, nx, ny, &colours)
}

/// Saves a shaded colour picture of the model's heights: viridis by height (0 to the tallest
/// column), lit from the upper left so steps and slopes show; non-editable columns (the
/// presets' tyres) dark gray, empty columns light gray.
pub fn save_heights_png(model: &VoxelModel, path: &Path) -> Result<()> {
    let (nx, ny) = (model.nx(), model.ny());
    let heights = model.heights();
    let top = model.max_height();
    let dx = model.voxel_size();
    let at = |i: isize, j: isize| -> f32 {
        let i = i.clamp(0, nx as isize - 1) as usize;
        let j = j.clamp(0, ny as isize - 1) as usize;
        heights[j * nx + i]
    };
    let mut colours = Vec::with_capacity(nx * ny);
    for j in 0..ny as isize {
        for i in 0..nx as isize {
            let h = at(i, j);
            if h <= 0.0 {
                colours.push([225, 225, 225]);
                continue;
            }
            // Surface normal from central differences; light from (−x, −y, +z).
            let gx = (at(i + 1, j) - at(i - 1, j)) / (2.0 * dx);
            let gy = (at(i, j + 1) - at(i, j - 1)) / (2.0 * dx);
            let n = [-gx, -gy, 1.0];
            let norm = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            let light = [-0.5f32, -0.5, 0.707];
            let lambert = ((n[0] * light[0] + n[1] * light[1] + n[2] * light[2]) / norm).max(0.0);
            let shade = 0.45 + 0.55 * lambert / 0.707f32.max(1e-6);
            // Fixed (non-editable) parts such as the presets' tyres in dark gray.
            let fixed = !model.editable()[j as usize * nx + i as usize];
            let base = if fixed {
                [70, 70, 74]
            } else {
                viridis(if top > 0.0 { h / top } else { 0.0 })
            };
            colours
                .push(base.map(|c| (c as f32 * shade.min(1.15)).round().clamp(0.0, 255.0) as u8));
        }
    }
    write_rgb(path, nx, ny, &colours)
}

/// Saves a side view of the model as a PNG: the car seen from its side at `j = 0`, each
/// voxel of each column a square block, flow from left to right. A pixel shows the nearest
/// column that reaches it, coloured by height (viridis) and darker the deeper across the car
/// it lies, so the near side's outline and the centre's roof both show; tyres (non-editable
/// columns) dark gray, the floor a gray line, the sky white.
pub fn save_side_png(model: &VoxelModel, path: &Path) -> Result<()> {
    save_side_sheet_png(std::slice::from_ref(model), 1, path)
}

/// Saves the side views of several models (see [`save_side_png`]) as one contact sheet,
/// `columns` views per row in the given order, each view at the same scale (whole pixels per
/// voxel) and with a thin margin. Errors on no models or `columns` = 0.
pub fn save_side_sheet_png(models: &[VoxelModel], columns: usize, path: &Path) -> Result<()> {
    if models.is_empty() || columns == 0 {
        return Err(Error::invalid(format!(
            "a contact sheet needs at least one model and one column, got {} and {columns}",
            models.len()
        )));
    }
    let views: Vec<SideView> = models.iter().map(side_view).collect();
    let cell_w = views.iter().map(|v| v.width).max().unwrap_or(1);
    let cell_h = views.iter().map(|v| v.height).max().unwrap_or(1);
    let columns = columns.min(views.len());
    let rows = views.len().div_ceil(columns);
    // One view alone is scaled like the other pictures; a sheet's views to about 256 pixels.
    let scale = if views.len() == 1 {
        upscale_factor(cell_w, cell_h)
    } else {
        256usize.div_ceil(cell_w).clamp(1, MAX_UPSCALE)
    };
    let pad = if views.len() == 1 {
        0
    } else {
        2 * scale.max(2)
    };
    let (cw, ch) = (cell_w * scale + 2 * pad, cell_h * scale + 2 * pad);
    let (w, h) = (columns * cw, rows * ch);
    if w > 4 * MAX_GRID_SIDE || h > 4 * MAX_GRID_SIDE {
        return Err(Error::invalid(format!(
            "contact sheet of {} views would be {w} x {h} pixels",
            views.len()
        )));
    }
    let mut pixels = vec![255u8; w * h * 3];
    for (n, view) in views.iter().enumerate() {
        // Views stand on the cell's floor, left-aligned.
        let x0 = (n % columns) * cw + pad;
        let y0 = (n / columns) * ch + pad + (cell_h - view.height) * scale;
        for (k, colour) in view.colours.iter().enumerate() {
            let (px, py) = (x0 + (k % view.width) * scale, y0 + (k / view.width) * scale);
            for dy in 0..scale {
                let row = ((py + dy) * w + px) * 3;
                for dx in 0..scale {
                    pixels[row + dx * 3..row + dx * 3 + 3].copy_from_slice(colour);
                }
            }
        }
    }
    save_rgb(path, w, h, &pixels)
}

/// A side view at one pixel per voxel, top row first.
struct SideView {
    width: usize,
    height: usize,
    colours: Vec<[u8; 3]>,
}

fn side_view(model: &VoxelModel) -> SideView {
    let (nx, ny, dx) = (model.nx(), model.ny(), model.voxel_size());
    let voxels: Vec<usize> = model
        .heights()
        .iter()
        .map(|&h| (h / dx).round().max(0.0) as usize)
        .collect();
    let top = voxels.iter().copied().max().unwrap_or(0);
    // One row of sky above the roof and the floor line below.
    let height = top + 2;
    let mut colours = vec![[255u8; 3]; nx * height];
    for i in 0..nx {
        colours[(height - 1) * nx + i] = [120, 120, 120];
        for level in 0..top {
            let Some(j) = (0..ny).find(|&j| voxels[j * nx + i] > level) else {
                continue;
            };
            let depth = (j as f32 / (0.5 * ny as f32)).min(1.0);
            let shade = 1.0 - 0.55 * depth;
            let base = if model.editable()[j * nx + i] {
                viridis((level as f32 + 0.5) / top.max(1) as f32)
            } else {
                [70, 70, 74]
            };
            let row = height - 2 - level;
            colours[row * nx + i] = base.map(|c| (c as f32 * shade).round() as u8);
        }
    }
    SideView {
        width: nx,
        height,
        colours,
    }
}

fn check_grid(nx: usize, ny: usize, len: usize) -> Result<()> {
    if nx == 0 || ny == 0 || nx > MAX_GRID_SIDE || ny > MAX_GRID_SIDE {
        return Err(Error::invalid(format!(
            "image grid {nx} x {ny} must be 1..={MAX_GRID_SIDE} per side"
        )));
    }
    if len != nx * ny {
        return Err(Error::invalid(format!(
            "{len} values for a {nx} x {ny} grid (expected {})",
            nx * ny
        )));
    }
    Ok(())
}

/// Upscale factor for a grid.
pub fn upscale_factor(nx: usize, ny: usize) -> usize {
    let long = nx.max(ny).max(1);
    MIN_LONG_SIDE.div_ceil(long).clamp(1, MAX_UPSCALE)
}

/// Writes per-column colours as an 8-bit RGB PNG, each column a square block.
fn write_rgb(path: &Path, nx: usize, ny: usize, colours: &[[u8; 3]]) -> Result<()> {
    let s = upscale_factor(nx, ny);
    let (w, h) = (nx * s, ny * s);
    let mut pixels = Vec::with_capacity(w * h * 3);
    for j in 0..ny {
        let mut row = Vec::with_capacity(w * 3);
        for colour in &colours[j * nx..(j + 1) * nx] {
            for _ in 0..s {
                row.extend_from_slice(colour);
            }
        }
        for _ in 0..s {
            pixels.extend_from_slice(&row);
        }
    }
    save_rgb(path, w, h, &pixels)
}

/// Writes `w × h` 8-bit RGB pixels (row-major, top row first) as a PNG.
pub(crate) fn save_rgb(path: &Path, w: usize, h: usize, pixels: &[u8]) -> Result<()> {
    let mut png_bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut png_bytes, w as u32, h as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let write_err = |e: png::EncodingError| Error::io(path, e);
    let mut writer = encoder.write_header().map_err(write_err)?;
    writer.write_image_data(pixels).map_err(write_err)?;
    writer.finish().map_err(write_err)?;
    crate::safe_file::write(path, &png_bytes)
}
