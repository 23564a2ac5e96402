//! Height-map PNG import/export: round trips, text chunks, overrides, masks, bad input.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use aero::model::heightmap::{load_mask_png, load_png, save_png, HEIGHT_SCALE_KEY, VOXEL_SIZE_KEY};
use aero::model::VoxelModel;
use aero::Error;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aero-model-heightmap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Writes a grayscale PNG by hand: `samples` row-major, 8 or 16 bits, optional text chunks.
fn write_gray(
    path: &Path,
    w: u32,
    h: u32,
    depth: png::BitDepth,
    samples: &[u16],
    text: &[(&str, &str)],
) {
    let mut enc = png::Encoder::new(BufWriter::new(File::create(path).unwrap()), w, h);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(depth);
    for (k, v) in text {
        enc.add_text_chunk(k.to_string(), v.to_string()).unwrap();
    }
    let mut writer = enc.write_header().unwrap();
    let bytes: Vec<u8> = match depth {
        png::BitDepth::Sixteen => samples.iter().flat_map(|s| s.to_be_bytes()).collect(),
        _ => samples.iter().map(|&s| s as u8).collect(),
    };
    writer.write_image_data(&bytes).unwrap();
    writer.finish().unwrap();
}

fn expect_format(result: aero::Result<VoxelModel>, path: &Path, needle: &str) {
    match result {
        Err(Error::Format { path: p, message }) => {
            assert_eq!(p, path.display().to_string());
            assert!(
                message.contains(needle),
                "message {message:?} lacks {needle:?}"
            );
        }
        other => panic!("expected a format error mentioning {needle:?}, got {other:?}"),
    }
}

#[test]
fn sixteen_bit_round_trip_is_exact_with_chunks() {
    for name in aero::model::PRESETS {
        let model = VoxelModel::preset(name, 96).unwrap();
        let path = temp(&format!("{name}.png"));
        save_png(&model, &path).unwrap();
        let back = load_png(&path, None, None).unwrap();
        assert_eq!(back.nx(), model.nx());
        assert_eq!(back.ny(), model.ny());
        assert_eq!(back.voxel_size(), model.voxel_size());
        assert_eq!(back.heights(), model.heights());
        assert_eq!(back.name(), *name);
        // The file really is 16-bit grayscale with both chunks.
        let decoder = png::Decoder::new(File::open(&path).unwrap());
        let reader = decoder.read_info().unwrap();
        let info = reader.info();
        assert_eq!(info.bit_depth, png::BitDepth::Sixteen);
        assert_eq!(info.color_type, png::ColorType::Grayscale);
        let keys: Vec<&str> = info
            .uncompressed_latin1_text
            .iter()
            .map(|c| c.keyword.as_str())
            .collect();
        assert!(
            keys.contains(&VOXEL_SIZE_KEY) && keys.contains(&HEIGHT_SCALE_KEY),
            "{keys:?}"
        );
    }
}

#[test]
fn nearly_whole_heights_are_stored_as_voxel_counts() {
    let dx = 0.1f32;
    // Heights reached by repeated steps carry float noise; they still store as whole voxels.
    let mut h = 0.0f32;
    let heights: Vec<f32> = (0..6)
        .map(|_| {
            h += dx;
            h
        })
        .collect();
    let model = VoxelModel::from_heights(3, 2, dx, heights.clone()).unwrap();
    let path = temp("nearly-whole.png");
    save_png(&model, &path).unwrap();
    let back = load_png(&path, None, None).unwrap();
    for (k, (&a, &b)) in back.heights().iter().zip(&heights).enumerate() {
        assert_eq!(a, (k + 1) as f32 * dx);
        assert!((a - b).abs() < 1e-5);
    }
}

#[test]
fn fractional_heights_round_trip_within_the_16_bit_step() {
    let heights: Vec<f32> = (0..40).map(|k| 0.0137 * k as f32).collect();
    let model = VoxelModel::from_heights(8, 5, 0.05, heights).unwrap();
    let path = temp("fractional.png");
    save_png(&model, &path).unwrap();
    let back = load_png(&path, None, None).unwrap();
    let step = model.max_height() / 65535.0;
    for (a, b) in model.heights().iter().zip(back.heights()) {
        assert!((a - b).abs() <= step, "{a} vs {b}");
    }
}

#[test]
fn eight_bit_png_and_overrides() {
    let path = temp("eight.png");
    let samples: Vec<u16> = (0..12).map(|k| (k * 20) as u16).collect();
    write_gray(
        &path,
        4,
        3,
        png::BitDepth::Eight,
        &samples,
        &[(VOXEL_SIZE_KEY, "0.1")],
    );
    // Height scale defaults to the voxel size: pixel = height in voxels.
    let m = load_png(&path, None, None).unwrap();
    assert_eq!((m.nx(), m.ny(), m.voxel_size()), (4, 3, 0.1));
    assert_eq!(m.height(1, 0), 20.0 * 0.1);
    assert_eq!(m.height(3, 2), 220.0 * 0.1);
    // Arguments win over chunks.
    let m = load_png(&path, Some(0.25), Some(0.01)).unwrap();
    assert_eq!(m.voxel_size(), 0.25);
    assert_eq!(m.height(1, 0), 20.0 * 0.01);
    // A height-scale chunk is used when no argument is given; the voxel size still from the chunk.
    let path2 = temp("eight-scale.png");
    write_gray(
        &path2,
        4,
        3,
        png::BitDepth::Eight,
        &samples,
        &[(VOXEL_SIZE_KEY, "0.1"), (HEIGHT_SCALE_KEY, "0.002")],
    );
    let m = load_png(&path2, None, None).unwrap();
    assert_eq!(m.height(1, 0), 20.0 * 0.002);
    let m = load_png(&path2, None, Some(0.5)).unwrap();
    assert_eq!(m.height(1, 0), 20.0 * 0.5);
    // Image row 0 is j = 0.
    assert_eq!(m.height(0, 1), 80.0 * 0.5);
}

#[test]
fn sixteen_bit_without_chunks_needs_a_voxel_size() {
    let path = temp("bare16.png");
    write_gray(
        &path,
        3,
        2,
        png::BitDepth::Sixteen,
        &[0, 1, 2, 1000, 40000, 65535],
        &[],
    );
    expect_format(load_png(&path, None, None), &path, "voxel size");
    let m = load_png(&path, Some(0.01), None).unwrap();
    assert_eq!(m.height(2, 1), 65535.0 * 0.01);
    assert!(matches!(
        load_png(&path, Some(-1.0), None),
        Err(Error::InvalidArgument(_))
    ));
    assert!(matches!(
        load_png(&path, Some(f32::NAN), None),
        Err(Error::InvalidArgument(_))
    ));
    assert!(matches!(
        load_png(&path, Some(0.01), Some(0.0)),
        Err(Error::InvalidArgument(_))
    ));
    let bad_chunk = temp("badchunk.png");
    write_gray(
        &bad_chunk,
        3,
        2,
        png::BitDepth::Sixteen,
        &[0; 6],
        &[(VOXEL_SIZE_KEY, "wide")],
    );
    expect_format(load_png(&bad_chunk, None, None), &bad_chunk, VOXEL_SIZE_KEY);
}

#[test]
fn bad_files_give_clear_errors() {
    let missing = temp("does-not-exist.png");
    match load_png(&missing, Some(0.1), None) {
        Err(Error::Io { path, .. }) => assert!(path.contains("does-not-exist.png")),
        other => panic!("expected an I/O error, got {other:?}"),
    }

    let text = temp("text.png");
    std::fs::write(&text, "this is not an image\n").unwrap();
    expect_format(load_png(&text, Some(0.1), None), &text, "PNG");

    let empty = temp("empty.png");
    std::fs::write(&empty, b"").unwrap();
    expect_format(load_png(&empty, Some(0.1), None), &empty, "PNG");

    // Truncated: a valid file cut in the middle of its image data.
    let whole = temp("whole.png");
    let model = VoxelModel::preset("f1", 64).unwrap();
    save_png(&model, &whole).unwrap();
    let bytes = std::fs::read(&whole).unwrap();
    let cut = temp("truncated.png");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    assert!(matches!(
        load_png(&cut, None, None),
        Err(Error::Format { .. })
    ));

    // Colour image.
    let rgb = temp("rgb.png");
    let mut enc = png::Encoder::new(BufWriter::new(File::create(&rgb).unwrap()), 2, 2);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().unwrap();
    w.write_image_data(&[10; 12]).unwrap();
    w.finish().unwrap();
    expect_format(load_png(&rgb, Some(0.1), None), &rgb, "grayscale");

    // Zero-sized and absurdly large images, by editing the IHDR of a valid file.
    for (w, h, needle) in [
        (0u32, 4u32, "dimensions"),
        (4, 0, "dimensions"),
        (100_000, 100_000, "exceeds"),
    ] {
        let path = temp(&format!("ihdr-{w}x{h}.png"));
        let mut b = bytes.clone();
        // IHDR data starts at byte 16: width, height (big-endian), then the CRC at 29..33.
        b[16..20].copy_from_slice(&w.to_be_bytes());
        b[20..24].copy_from_slice(&h.to_be_bytes());
        let crc = crc32(&b[12..29]);
        b[29..33].copy_from_slice(&crc.to_be_bytes());
        std::fs::write(&path, &b).unwrap();
        expect_format(load_png(&path, None, None), &path, needle);
    }
}

#[test]
fn masks_load_and_check_their_size() {
    let path = temp("mask.png");
    write_gray(
        &path,
        3,
        2,
        png::BitDepth::Eight,
        &[0, 255, 1, 0, 0, 7],
        &[],
    );
    assert_eq!(
        load_mask_png(&path, 3, 2).unwrap(),
        vec![false, true, true, false, false, true]
    );
    match load_mask_png(&path, 5, 4) {
        Err(Error::Format { message, .. }) => {
            assert!(
                message.contains("3 x 2") && message.contains("5 x 4"),
                "{message}"
            );
        }
        other => panic!("expected a size error, got {other:?}"),
    }
}

/// CRC-32 (IEEE) as PNG chunks use it.
fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &byte in data {
        crc ^= byte as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xedb8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}
