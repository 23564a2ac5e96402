//! Labelled figures of the tunnels' fields (PNG through plotters' bitmap backend): the
//! lattice tunnel's time-averaged speed on the centre plane, seen from the side, and
//! per-column maps seen from above (the lattice's surface pressure coefficient, the
//! particles' collisions), each with axes in metres and a labelled colour bar.
//!
//! Frames, in metres: x along the tunnel, the flow to the right, 0 at the car's front (the
//! upstream edge of its first column); z up, 0 at the road; y across, 0 on the car's centre
//! line, column `j` centred at `(j + ½) dx − width / 2`, so the view from above is
//! right-handed (+y up the page). Every lattice cell or car column is one flat block of
//! pixels (no smoothing), the field's long side about [`FIELD_PIXELS`] pixels (more for a
//! flat field, so its short side can hold an axis title). Text needs a font
//! ([`super::figures::font_available`]); without one the figures are drawn without it.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::figures::{font_available, plot_error};
use crate::model::image::{save_rgb, viridis};
use crate::model::{round_to_voxels, VoxelModel};
use crate::tunnel::{FlowPlane, Solver};
use crate::{Error, Result};

/// Pixels the longer side of a field's plot spans (whole pixels per cell where that stays
/// within 15 % of it).
pub const FIELD_PIXELS: usize = 960;
/// Shortest side of a field's plot, pixels, room for its axis title, as long as the long side
/// stays within [`MAX_FIELD_PIXELS`].
const MIN_SHORT_SIDE: usize = 200;
/// Longest side of a field's plot, pixels.
const MAX_FIELD_PIXELS: usize = 1536;
/// Speed over the air speed at the top of the flow figure's colour scale; faster air is drawn
/// in the top colour.
pub const FLOW_SPEED_TOP: f32 = 1.5;

/// The car on the centre plane.
const CAR_GREY: [u8; 3] = [128, 128, 128];
/// Columns without car in the views from above.
const BLANK: [u8; 3] = [255, 255, 255];

/// ColorBrewer RdBu (11 classes), from blue (−1) through near-white (0) to red (+1), sRGB.
const RED_BLUE: [[f32; 3]; 11] = [
    [5.0, 48.0, 97.0],
    [33.0, 102.0, 172.0],
    [67.0, 147.0, 195.0],
    [146.0, 197.0, 222.0],
    [209.0, 229.0, 240.0],
    [247.0, 247.0, 247.0],
    [253.0, 219.0, 199.0],
    [244.0, 165.0, 130.0],
    [214.0, 96.0, 77.0],
    [178.0, 24.0, 43.0],
    [103.0, 0.0, 31.0],
];

/// Colour of `t` in [−1, 1] on the diverging red–blue map (clamped), RGB: suction blue,
/// overpressure red, 0 near-white.
pub fn red_blue(t: f32) -> [u8; 3] {
    let t = if t.is_finite() {
        t.clamp(-1.0, 1.0)
    } else {
        0.0
    };
    let pos = (t + 1.0) * 0.5 * (RED_BLUE.len() - 1) as f32;
    let k = (pos.floor() as usize).min(RED_BLUE.len() - 2);
    let f = pos - k as f32;
    std::array::from_fn(|c| {
        let v = RED_BLUE[k][c] + (RED_BLUE[k + 1][c] - RED_BLUE[k][c]) * f;
        v.round().clamp(0.0, 255.0) as u8
    })
}

/// What a per-column map holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnField {
    /// Time-averaged surface pressure coefficient `C_p = (p − p∞) / (½ ρ U²)` over each
    /// column's wetted faces (lattice solver), dimensionless.
    PressureCoefficient,
    /// Particle collisions per column (particle solvers).
    Collisions,
}

impl ColumnField {
    /// The field of a solver's heat map ([`crate::tunnel::Tunnel::heatmap`]).
    pub fn of_solver(solver: Solver) -> Self {
        match solver {
            Solver::Lattice => ColumnField::PressureCoefficient,
            _ => ColumnField::Collisions,
        }
    }

    /// The colour bar's label.
    pub fn label(self) -> &'static str {
        match self {
            ColumnField::PressureCoefficient => "pressure coefficient Cₚ",
            ColumnField::Collisions => "collisions per column",
        }
    }

    /// A colour-scale end that holds every finite value of `maps`, rounded up to a round
    /// number, so maps drawn with it share one scale: `C_p` from −scale to +scale,
    /// collisions from 0 to scale.
    pub fn scale(self, maps: &[&[f32]]) -> f32 {
        let values = maps.iter().flat_map(|m| m.iter()).filter(|v| v.is_finite());
        let largest = match self {
            ColumnField::PressureCoefficient => values.fold(0.0f32, |a, v| a.max(v.abs())),
            ColumnField::Collisions => values.fold(0.0f32, |a, &v| a.max(v)),
        };
        round_up(largest)
    }

    fn range(self, scale: f32) -> [f64; 2] {
        match self {
            ColumnField::PressureCoefficient => [-scale as f64, scale as f64],
            ColumnField::Collisions => [0.0, scale as f64],
        }
    }

    fn colour(self, scale: f32, v: f32) -> [u8; 3] {
        match self {
            ColumnField::PressureCoefficient => red_blue(v / scale),
            ColumnField::Collisions => viridis(v / scale),
        }
    }
}

/// The smallest of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 times a power of ten that is at least `v`
/// (1 for 0).
fn round_up(v: f32) -> f32 {
    if !v.is_finite() || v <= 0.0 {
        return 1.0;
    }
    let decade = 10f32.powf(v.log10().floor());
    let m = [1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0]
        .into_iter()
        .find(|&m| m * decade >= v * (1.0 - 1e-6))
        .unwrap_or(10.0);
    m * decade
}

/// Draws the time-averaged speed on the lattice tunnel's centre plane (side view) as a PNG:
/// speed over the air speed on viridis from 0 to [`FLOW_SPEED_TOP`], the car in grey, x from
/// the car's front and z above the road in metres.
pub fn plot_flow_plane(path: &Path, title: &str, plane: &FlowPlane) -> Result<()> {
    let (nx, nz, dx) = (plane.nx, plane.nz, plane.cell_size);
    if nx == 0 || nz == 0 {
        return Err(Error::invalid(format!(
            "flow plane: {nx} x {nz} cells; it needs at least one"
        )));
    }
    for (what, len) in [
        ("speeds", plane.speed.len()),
        ("solid flags", plane.solid.len()),
    ] {
        if len != nx * nz {
            return Err(Error::invalid(format!(
                "flow plane: {len} {what} for {nx} x {nz} cells (expected {})",
                nx * nz
            )));
        }
    }
    if !(dx.is_finite() && dx > 0.0) || plane.car_start >= nx {
        return Err(Error::invalid(format!(
            "flow plane: cell size {dx} m must be positive and the car's first cell {} within 0..{nx}",
            plane.car_start
        )));
    }
    if let Some(k) = plane.speed.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(format!(
            "flow plane: speed at cell (x={}, z={}) is {}; speeds must be finite",
            k % nx,
            k / nx,
            plane.speed[k]
        )));
    }
    let colours = plane
        .speed
        .iter()
        .zip(&plane.solid)
        .map(|(&v, &solid)| {
            if solid {
                CAR_GREY
            } else {
                viridis(v / FLOW_SPEED_TOP)
            }
        })
        .collect();
    let raster = Raster {
        cols: nx,
        rows: nz,
        cell: dx,
        origin: [-(plane.car_start as f64) * dx, 0.0],
        colours,
    };
    let bar = ColourBar {
        label: "speed / air speed",
        range: [0.0, FLOW_SPEED_TOP as f64],
        colour: &|v| viridis(v as f32 / FLOW_SPEED_TOP),
    };
    let axes = ["x (m) from the car's front", "z (m) above the road"];
    draw(path, title, axes, &raster, &bar, &[])
}

/// Draws a per-column map of `model`'s grid with the columns `heights` (m, `[ny][nx]`: the
/// model's own or a design's) seen from above as a PNG: `values` (`[ny][nx]`) coloured on
/// `scale` (see [`ColumnField::scale`]), columns of height 0 with no value blank and the
/// car's footprint outlined, x along the car and y across it in metres.
pub fn plot_column_map(
    path: &Path,
    title: &str,
    model: &VoxelModel,
    heights: &[f32],
    field: ColumnField,
    values: &[f32],
    scale: f32,
) -> Result<()> {
    let (nx, ny, vs) = (model.nx(), model.ny(), model.voxel_size());
    let name = field.label();
    for (what, len) in [("values", values.len()), ("heights", heights.len())] {
        if len != nx * ny {
            return Err(Error::invalid(format!(
                "{name} map: {len} {what} for {nx} x {ny} columns (expected {})",
                nx * ny
            )));
        }
    }
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(format!(
            "{name} map: value at column (i={}, j={}) is {}; values must be finite",
            k % nx,
            k / nx,
            values[k]
        )));
    }
    if !(scale.is_finite() && scale > 0.0) {
        return Err(Error::invalid(format!(
            "{name} map: colour scale {scale} must be positive and finite"
        )));
    }
    let car: Vec<bool> = heights
        .iter()
        .map(|&h| round_to_voxels(h, vs) > 0.0)
        .collect();
    let colours = values
        .iter()
        .zip(&car)
        .map(|(&v, &car)| {
            if car || v != 0.0 {
                field.colour(scale, v)
            } else {
                BLANK
            }
        })
        .collect();
    let dx = vs as f64;
    let raster = Raster {
        cols: nx,
        rows: ny,
        cell: dx,
        origin: [0.0, -(ny as f64) * dx / 2.0],
        colours,
    };
    let outline = footprint_outline(&raster, &car);
    let [low, high] = field.range(scale);
    let bar = ColourBar {
        label: name,
        range: [low, high],
        colour: &|v| field.colour(scale, v as f32),
    };
    let axes = ["x (m) from the car's front", "y (m) from the centre line"];
    draw(path, title, axes, &raster, &bar, &outline)
}

/// A field on a regular grid: `cols` cells along the figure's x axis, `rows` up it, each
/// `cell` m wide, the lower-left corner at `origin` (m); `colours` is `[row][col]` with row 0
/// at the bottom.
struct Raster {
    cols: usize,
    rows: usize,
    cell: f64,
    origin: [f64; 2],
    colours: Vec<[u8; 3]>,
}

impl Raster {
    fn x_range(&self) -> std::ops::Range<f64> {
        self.origin[0]..self.origin[0] + self.cols as f64 * self.cell
    }

    fn y_range(&self) -> std::ops::Range<f64> {
        self.origin[1]..self.origin[1] + self.rows as f64 * self.cell
    }

    /// Pixels per cell: the long side [`FIELD_PIXELS`] long, or longer (up to
    /// [`MAX_FIELD_PIXELS`]) where the short side would be under [`MIN_SHORT_SIDE`]; whole
    /// pixels per cell where that stays within 15 % of it.
    fn pixels_per_cell(&self) -> f64 {
        let long = self.cols.max(self.rows) as f64;
        let short = self.cols.min(self.rows) as f64;
        let cap = MAX_FIELD_PIXELS as f64 / long;
        let exact = (FIELD_PIXELS as f64 / long).max((MIN_SHORT_SIDE as f64 / short).min(cap));
        let whole = if exact.ceil() <= cap {
            exact.ceil()
        } else {
            exact.floor()
        };
        if whole >= 1.0 && (whole - exact).abs() <= 0.15 * exact {
            whole
        } else {
            exact
        }
    }

    /// The field as `w × h` RGB pixels, top row first, each pixel the colour of the cell under
    /// its centre.
    fn pixels(&self, w: usize, h: usize) -> Vec<u8> {
        let mut out = Vec::with_capacity(w * h * 3);
        for py in 0..h {
            let row = self.rows - 1 - ((py as f64 + 0.5) * self.rows as f64 / h as f64) as usize;
            for px in 0..w {
                let col =
                    (((px as f64 + 0.5) * self.cols as f64 / w as f64) as usize).min(self.cols - 1);
                out.extend_from_slice(&self.colours[row.min(self.rows - 1) * self.cols + col]);
            }
        }
        out
    }
}

/// The edges between car columns and the rest (or the grid's edge), as segments in metres.
fn footprint_outline(r: &Raster, car: &[bool]) -> Vec<[(f64, f64); 2]> {
    let at = |i: isize, j: isize| -> bool {
        (0..r.cols as isize).contains(&i)
            && (0..r.rows as isize).contains(&j)
            && car[j as usize * r.cols + i as usize]
    };
    let x = |i: isize| r.origin[0] + i as f64 * r.cell;
    let y = |j: isize| r.origin[1] + j as f64 * r.cell;
    let mut segments = Vec::new();
    for j in 0..r.rows as isize {
        for i in 0..r.cols as isize {
            if !at(i, j) {
                continue;
            }
            if !at(i - 1, j) {
                segments.push([(x(i), y(j)), (x(i), y(j + 1))]);
            }
            if !at(i + 1, j) {
                segments.push([(x(i + 1), y(j)), (x(i + 1), y(j + 1))]);
            }
            if !at(i, j - 1) {
                segments.push([(x(i), y(j)), (x(i + 1), y(j))]);
            }
            if !at(i, j + 1) {
                segments.push([(x(i), y(j + 1)), (x(i + 1), y(j + 1))]);
            }
        }
    }
    segments
}

/// A colour bar: `label`, the values from `range[0]` (bottom) to `range[1]` (top) and their
/// colour.
struct ColourBar<'a> {
    label: &'a str,
    range: [f64; 2],
    colour: &'a dyn Fn(f64) -> [u8; 3],
}

// Layout, pixels.
const MARGIN: u32 = 16;
const TITLE: u32 = 44;
const X_AXIS: u32 = 50;
const Y_AXIS: u32 = 62;
const BAR_GAP: u32 = 24;
const BAR_WIDTH: u32 = 22;
const BAR_AXIS: u32 = 66;

/// Draws `raster` with metre axes labelled `axes` (x, y), `bar` to its right, `outline`
/// segments (m) in black and `title` above, and writes the PNG.
fn draw(
    path: &Path,
    title: &str,
    axes: [&str; 2],
    raster: &Raster,
    bar: &ColourBar,
    outline: &[[(f64, f64); 2]],
) -> Result<()> {
    let text = font_available();
    let s = raster.pixels_per_cell();
    let plot_w = ((raster.cols as f64 * s).round() as u32).max(1);
    let plot_h = ((raster.rows as f64 * s).round() as u32).max(1);
    let (title_h, x_axis, y_axis, bar_axis) = if text {
        (TITLE, X_AXIS, Y_AXIS, BAR_AXIS)
    } else {
        (MARGIN, 0, 0, 0)
    };
    let main_w = MARGIN + y_axis + plot_w;
    let w = main_w + BAR_GAP + BAR_WIDTH + bar_axis + MARGIN;
    let h = title_h + plot_h + x_axis + MARGIN;
    let mut buffer = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        let err = |e| plot_error(path, e);
        if text {
            let style = ("sans-serif", 19)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center));
            root.draw_text(title, &style, (w as i32 / 2, title_h as i32 / 2))
                .map_err(err)?;
        }
        let (main, side) = root.split_horizontally(main_w);

        let mut builder = ChartBuilder::on(&main);
        builder
            .margin_left(MARGIN)
            .margin_top(title_h)
            .margin_bottom(MARGIN)
            .x_label_area_size(x_axis)
            .y_label_area_size(y_axis);
        let mut chart = builder
            .build_cartesian_2d(raster.x_range(), raster.y_range())
            .map_err(err)?;
        configure_axes(
            &mut chart.configure_mesh(),
            text,
            axes,
            [plot_w / 64, plot_h / 40],
        )
        .draw()
        .map_err(err)?;
        let pixels = raster.pixels(plot_w as usize, plot_h as usize);
        blit(&root, (MARGIN + y_axis, title_h), (plot_w, plot_h), pixels).map_err(err)?;
        let grey = RGBColor(30, 30, 30);
        chart
            .draw_series(
                outline
                    .iter()
                    .map(|seg| PathElement::new(seg.to_vec(), grey.stroke_width(2))),
            )
            .map_err(err)?;
        let (xs, ys) = (raster.x_range(), raster.y_range());
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(xs.start, ys.start), (xs.end, ys.end)],
                BLACK.stroke_width(1),
            )))
            .map_err(err)?;

        let [low, high] = bar.range;
        let mut builder = ChartBuilder::on(&side);
        builder
            .margin_left(BAR_GAP)
            .margin_top(title_h)
            .margin_bottom(MARGIN + x_axis)
            .margin_right(MARGIN)
            .right_y_label_area_size(bar_axis);
        let mut chart = builder
            .build_cartesian_2d(0.0..1.0, low..high)
            .map_err(err)?;
        configure_axes(
            &mut chart.configure_mesh(),
            text,
            ["", bar.label],
            [0, plot_h / 40],
        )
        .disable_x_axis()
        .draw()
        .map_err(err)?;
        let bar_pixels: Vec<u8> = (0..plot_h)
            .flat_map(|py| {
                let v = high - (py as f64 + 0.5) / plot_h as f64 * (high - low);
                let colour = (bar.colour)(v);
                (0..BAR_WIDTH).flat_map(move |_| colour)
            })
            .collect();
        blit(
            &root,
            (main_w + BAR_GAP, title_h),
            (BAR_WIDTH, plot_h),
            bar_pixels,
        )
        .map_err(err)?;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(0.0, low), (1.0, high)],
                BLACK.stroke_width(1),
            )))
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    save_rgb(path, w as usize, h as usize, &buffer)
}

/// Tick labels and axis titles (`axes`: x, y; empty for none) with about `ticks` (x, y)
/// labels, or no text at all without a font; no grid lines over the field.
fn configure_axes<'a, 'b, X, Y, DB>(
    mesh: &'b mut plotters::chart::MeshStyle<'a, 'b, X, Y, DB>,
    text: bool,
    axes: [&str; 2],
    ticks: [u32; 2],
) -> &'b mut plotters::chart::MeshStyle<'a, 'b, X, Y, DB>
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>
        + plotters::coord::ranged1d::ValueFormatter<f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>
        + plotters::coord::ranged1d::ValueFormatter<f64>,
    DB: DrawingBackend,
{
    mesh.disable_mesh();
    if !text {
        return mesh.x_labels(0).y_labels(0);
    }
    mesh.x_labels(ticks[0].max(3) as usize)
        .y_labels(ticks[1].max(5) as usize)
        .set_all_tick_mark_size(6)
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17));
    if !axes[0].is_empty() {
        mesh.x_desc(axes[0]);
    }
    if !axes[1].is_empty() {
        mesh.y_desc(axes[1]);
    }
    mesh
}

/// A tick label: at most two decimals, trailing zeros dropped, no "-0".
fn tick(v: &f64) -> String {
    let s = format!("{v:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// Copies `pixels` (RGB, `size`, top row first) onto `root` with its upper-left corner at
/// `at` (pixels).
fn blit<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    at: (u32, u32),
    size: (u32, u32),
    pixels: Vec<u8>,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let element = BitMapElement::with_owned_buffer((at.0 as i32, at.1 as i32), size, pixels)
        .expect("the buffer holds size.0 x size.1 RGB pixels");
    root.draw(&element)
}
