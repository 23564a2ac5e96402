//! Height maps as grayscale PNG files.
//!
//! Pixel `(i, j)` (image column i, image row j; row 0 is j = 0) times the height scale is the
//! height of column `(i, j)` in metres. The text chunks `aero:voxel_size` and
//! `aero:height_scale` carry the column width and the height scale in metres, so a saved map
//! loads without further arguments. 8- and 16-bit grayscale images are accepted.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use super::{file_stem, VoxelModel, MAX_COLUMNS, MAX_GRID_SIDE};
use crate::{Error, Result};

/// Text chunk holding the column width, m.
pub const VOXEL_SIZE_KEY: &str = "aero:voxel_size";
/// Text chunk holding the height of one pixel unit, m.
pub const HEIGHT_SCALE_KEY: &str = "aero:height_scale";
/// The eight bytes every PNG file starts with.
pub const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

/// A decoded grayscale image: samples row-major, widened to 16 bits' range of `u16`.
struct GrayImage {
    width: usize,
    height: usize,
    samples: Vec<u16>,
    voxel_size: Option<String>,
    height_scale: Option<String>,
}

/// Loads a height-map PNG.
///
/// The voxel size (m) is `voxel_size` if given, else the `aero:voxel_size` chunk, else an
/// error. The height scale (m per pixel unit) is `height_scale` if given, else the
/// `aero:height_scale` chunk, else the voxel size (pixel = height in voxels). The model is
/// named after the file stem.
pub fn load_png(
    path: &Path,
    voxel_size: Option<f32>,
    height_scale: Option<f32>,
) -> Result<VoxelModel> {
    let image = read_gray(path, false, None)?;
    let chunk = |text: &Option<String>, key: &str| -> Result<Option<f32>> {
        match text {
            None => Ok(None),
            Some(t) => match t.trim().parse::<f32>() {
                Ok(v) if v.is_finite() && v > 0.0 => Ok(Some(v)),
                _ => Err(Error::format(
                    path,
                    format!("text chunk {key} = {t:?} is not a positive number of metres"),
                )),
            },
        }
    };
    let voxel_size = match voxel_size {
        Some(v) => positive(v, "voxel size")?,
        None => chunk(&image.voxel_size, VOXEL_SIZE_KEY)?.ok_or_else(|| {
            Error::format(
                path,
                format!(
                    "no voxel size: pass one (--voxel-size) or add a {VOXEL_SIZE_KEY} text chunk"
                ),
            )
        })?,
    };
    let height_scale = match height_scale {
        Some(s) => positive(s, "height scale")?,
        None => chunk(&image.height_scale, HEIGHT_SCALE_KEY)?.unwrap_or(voxel_size),
    };
    let heights = image
        .samples
        .iter()
        .map(|&p| p as f32 * height_scale)
        .collect();
    VoxelModel::from_heights(image.width, image.height, voxel_size, heights)
        .map_err(|e| Error::format(path, e.to_string()))
        .map(|m| m.with_name(file_stem(path)))
}

/// Saves `model` as a 16-bit grayscale PNG with both text chunks.
///
/// When every height is a whole number of voxels (within 1e-4 voxel, and the tallest fits in
/// 16 bits) the height scale is the voxel size and pixels count voxels, so such heights load
/// back as exactly `k · voxel_size`; otherwise the scale spreads the tallest column over the
/// full 16-bit range (resolution `max height / 65535`).
pub fn save_png(model: &VoxelModel, path: &Path) -> Result<()> {
    let dx = model.voxel_size();
    // Whole voxels up to float noise (heights edited in steps of dx may be off by an ulp).
    let whole = model.heights().iter().all(|&h| {
        let v = h / dx;
        v.round() <= u16::MAX as f32 && (v - v.round()).abs() <= 1e-4
    });
    let scale = if whole || model.max_height() == 0.0 {
        dx
    } else {
        model.max_height() / u16::MAX as f32
    };
    let samples: Vec<u16> = model
        .heights()
        .iter()
        .map(|&h| (h / scale).round().clamp(0.0, u16::MAX as f32) as u16)
        .collect();
    let mut bytes = Vec::with_capacity(samples.len() * 2);
    for s in &samples {
        bytes.extend_from_slice(&s.to_be_bytes());
    }
    let mut png_bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut png_bytes, model.nx() as u32, model.ny() as u32);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Sixteen);
    let write_err = |e: png::EncodingError| Error::io(path, e);
    encoder
        .add_text_chunk(VOXEL_SIZE_KEY.to_string(), format!("{dx:?}"))
        .map_err(write_err)?;
    encoder
        .add_text_chunk(HEIGHT_SCALE_KEY.to_string(), format!("{scale:?}"))
        .map_err(write_err)?;
    let mut writer = encoder.write_header().map_err(write_err)?;
    writer.write_image_data(&bytes).map_err(write_err)?;
    writer.finish().map_err(write_err)?;
    crate::safe_file::write(path, &png_bytes)
}

/// Loads an editable mask: a PNG of exactly `nx` × `ny` pixels, non-zero = editable.
///
/// Grayscale, RGB and palette images are accepted (any non-zero colour channel counts;
/// alpha is ignored). A different size is an error naming both sizes.
pub fn load_mask_png(path: &Path, nx: usize, ny: usize) -> Result<Vec<bool>> {
    let image = read_gray(path, true, Some((nx, ny)))?;
    Ok(image.samples.iter().map(|&s| s != 0).collect())
}

fn positive(v: f32, what: &str) -> Result<f32> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(format!(
            "{what} must be a positive number of metres, got {v}"
        )))
    }
}

/// Decodes a PNG into one sample per pixel. Height maps (`any_colour = false`) must be 8- or
/// 16-bit grayscale; masks take any colour type, reduced to the largest colour channel.
/// The size in the header is checked (against [`MAX_COLUMNS`], and against `expected` when
/// given) before any pixel is decoded, so a small file cannot make aero allocate much.
fn read_gray(path: &Path, any_colour: bool, expected: Option<(usize, usize)>) -> Result<GrayImage> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut decoder = png::Decoder::new(BufReader::new(file));
    decoder.set_transformations(if any_colour {
        png::Transformations::EXPAND
    } else {
        png::Transformations::IDENTITY
    });
    let mut reader = decoder
        .read_info()
        .map_err(|e| Error::format(path, format!("not a readable PNG ({e})")))?;
    let info = reader.info();
    let (width, height) = (info.width as usize, info.height as usize);
    if width == 0 || height == 0 {
        return Err(Error::format(
            path,
            format!("image is empty ({width} x {height})"),
        ));
    }
    if width > MAX_GRID_SIDE || height > MAX_GRID_SIDE || width * height > MAX_COLUMNS {
        return Err(Error::format(
            path,
            format!(
                "image {width} x {height} exceeds the limits of {MAX_GRID_SIDE} pixels per side and {MAX_COLUMNS} pixels in all"
            ),
        ));
    }
    if let Some((nx, ny)) = expected {
        if (width, height) != (nx, ny) {
            return Err(Error::format(
                path,
                format!("mask is {width} x {height} pixels but the model is {nx} x {ny} columns"),
            ));
        }
    }
    let (colour, depth) = (info.color_type, info.bit_depth);
    let gray_8_or_16 = colour == png::ColorType::Grayscale
        && matches!(depth, png::BitDepth::Eight | png::BitDepth::Sixteen);
    if !any_colour && !gray_8_or_16 {
        return Err(Error::format(
            path,
            format!(
                "height maps must be 8- or 16-bit grayscale PNGs; this one is {colour:?} with {} bits per sample",
                depth as u8
            ),
        ));
    }
    let text = |key: &str| {
        info.uncompressed_latin1_text
            .iter()
            .find(|c| c.keyword == key)
            .map(|c| c.text.clone())
            .or_else(|| {
                info.utf8_text
                    .iter()
                    .find(|c| c.keyword == key)
                    .and_then(|c| c.get_text().ok())
            })
    };
    let voxel_size = text(VOXEL_SIZE_KEY);
    let height_scale = text(HEIGHT_SCALE_KEY);

    let mut buffer = crate::memory::zeroed_vec::<u8>(reader.output_buffer_size(), "PNG pixels")?;
    let frame = reader
        .next_frame(&mut buffer)
        .map_err(|e| Error::format(path, format!("image data is damaged or truncated ({e})")))?;
    let (out_colour, out_depth) = reader.output_color_type();
    let channels = out_colour.samples();
    let colour_channels = match out_colour {
        png::ColorType::GrayscaleAlpha | png::ColorType::Rgba => channels - 1,
        _ => channels,
    };
    let bytes_per_sample = if out_depth == png::BitDepth::Sixteen {
        2
    } else {
        1
    };
    if !matches!(out_depth, png::BitDepth::Eight | png::BitDepth::Sixteen) {
        return Err(Error::format(
            path,
            format!("unsupported bit depth {}", out_depth as u8),
        ));
    }
    let line = frame.line_size;
    let mut samples = Vec::with_capacity(width * height);
    for row in buffer.chunks(line).take(height) {
        for px in 0..width {
            let mut value = 0u16;
            for c in 0..colour_channels {
                let at = (px * channels + c) * bytes_per_sample;
                let s = if bytes_per_sample == 2 {
                    u16::from_be_bytes([row[at], row[at + 1]])
                } else {
                    row[at] as u16
                };
                value = value.max(s);
            }
            samples.push(value);
        }
    }
    Ok(GrayImage {
        width,
        height,
        samples,
        voxel_size,
        height_scale,
    })
}
