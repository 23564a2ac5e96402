//! Hostile and careless input, as regression tests: each case once aborted the process,
//! hung, allocated gigabytes or returned nonsense with success. Now each is a clear error
//! (exit code 2 for a bad value, 1 for a file that cannot be written), checked before any
//! large allocation.

use crate::common::aero;

use std::path::{Path, PathBuf};
use std::process::Output;

use aero::design::{ControlGrid, DesignConfig};
use aero::model::{heightmap, VoxelModel};
use aero::tunnel::{Solver, Tunnel, TunnelDef};

fn scratch(label: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aero-hardening-{label}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Asserts exit code `code` and a stderr that mentions `needle`.
fn assert_fails(out: &Output, code: i32, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "stderr: {stderr}");
    assert!(stderr.contains(needle), "expected {needle:?} in: {stderr}");
}

fn evaluate_f1(extra: &[&str]) -> Output {
    let mut args = vec!["evaluate", "--car", "f1", "--nx", "16", "--json"];
    args.extend_from_slice(extra);
    aero(&args)
}

#[test]
fn absurd_particle_counts_are_refused_before_allocating() {
    // Used to abort with a 343 GB allocation.
    let out = evaluate_f1(&["--particles", "1", "--bursts", "4294967295"]);
    assert_fails(&out, 2, "bursts");
    let car = VoxelModel::preset("f1", 16).unwrap();
    // Used to abort in aero_tunnel_step.
    let def = TunnelDef {
        solver: Solver::Collisional,
        particles: u32::MAX,
        ..TunnelDef::default()
    };
    let err = Tunnel::new(&car, &def).err().expect("refused").to_string();
    assert!(err.contains("particles must be within"), "{err}");
    let def = TunnelDef {
        particles: aero::tunnel::MAX_PARTICLES,
        bursts: aero::tunnel::MAX_BURSTS,
        ..TunnelDef::default()
    };
    let err = def.validate().unwrap_err().to_string();
    assert!(err.contains("particle flights"), "{err}");
}

#[test]
fn huge_or_tiny_radii_are_refused() {
    // 1e6 m ran for over a minute; 10 m gave drag 0 with every particle "hit".
    for radius in ["1e6", "10"] {
        let out = evaluate_f1(&["--radius", radius]);
        assert_fails(&out, 2, "particle_radius");
    }
    // Four voxels is still accepted.
    let car = VoxelModel::preset("f1", 16).unwrap();
    let def = TunnelDef {
        particle_radius: 3.9 * car.voxel_size(),
        particles: 256,
        bursts: 1,
        ..TunnelDef::default()
    };
    Tunnel::new(&car, &def).unwrap().run().unwrap();
}

#[test]
fn physical_ranges_of_voxel_size_and_heights() {
    let dir = scratch("ranges");
    let png = dir.join("car.png");
    let car = VoxelModel::preset("f1", 16).unwrap();
    heightmap::save_png(&car, &png).unwrap();
    // 1e30 m voxels gave 4e65 N.
    let out = aero(&[
        "evaluate",
        "--heightmap",
        png.to_str().unwrap(),
        "--voxel-size",
        "1e30",
    ]);
    assert_fails(&out, 2, "voxel");
    // NaN was refused by evaluate but accepted by train.
    let out = aero(&[
        "train",
        "--heightmap",
        png.to_str().unwrap(),
        "--voxel-size",
        "nan",
        "--steps",
        "8",
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    assert_fails(&out, 2, "voxel");
    // Heights of 3e38 m and a reserved height of 1e300 m returned infinite metrics.
    let err = VoxelModel::from_heights(2, 2, 0.1, vec![3e38; 4]).unwrap_err();
    assert!(err.to_string().contains("heights must be within"), "{err}");
    let mut tunnel = Tunnel::new(&car, &TunnelDef::default()).unwrap();
    let mut tall = car.heights().to_vec();
    tall[0] = 3e38;
    assert!(tunnel.set_heights(&tall).is_err());
    assert!(tunnel.reserve_height(1e300).is_err());
    assert!(tunnel.reserve_height(900.0).is_ok());
}

/// A PNG of `width` × `height` whose header is valid and whose pixel data is one empty
/// IDAT chunk: tiny on disk, huge when decoded.
fn header_only_png(path: &Path, width: u32, height: u32, colour: u8, depth: u8) {
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let start = out.len();
        out.extend_from_slice(kind);
        out.extend_from_slice(data);
        let crc = crc32(&out[start..]);
        out.extend_from_slice(&crc.to_be_bytes());
    }
    let mut png = heightmap::PNG_SIGNATURE.to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[depth, colour, 0, 0, 0]);
    chunk(&mut png, b"IHDR", &ihdr);
    chunk(
        &mut png,
        b"IDAT",
        &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01],
    );
    chunk(&mut png, b"IEND", &[]);
    std::fs::write(path, png).unwrap();
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

#[test]
fn image_sizes_are_checked_from_the_header_before_decoding() {
    let dir = scratch("images");
    // 8192² 16-bit grayscale: used to take 2.2 GB and 11 s.
    let big = dir.join("big16.png");
    header_only_png(&big, 8192, 8192, 0, 16);
    let err = heightmap::load_png(&big, Some(0.02), None)
        .unwrap_err()
        .to_string();
    assert!(err.contains("pixels in all"), "{err}");
    // 8192² RGBA16 mask for a 16-column car: used to decode 660 MB first.
    let mask = dir.join("mask.png");
    header_only_png(&mask, 8192, 8192, 6, 16);
    let err = heightmap::load_mask_png(&mask, 16, 8)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("exceeds the limits") || err.contains("mask is 8192 x 8192"),
        "{err}"
    );
    let mask = dir.join("mask-wrong.png");
    header_only_png(&mask, 2048, 2048, 6, 16);
    let err = heightmap::load_mask_png(&mask, 16, 8)
        .unwrap_err()
        .to_string();
    assert!(err.contains("mask is 2048 x 2048 pixels"), "{err}");
}

#[test]
fn control_grid_must_fit_the_car() {
    // 256 × 256 cells on a 16-column car took 35 s and 1.5 GB.
    let car = VoxelModel::preset("f1", 16).unwrap();
    let err = ControlGrid::new(&car, 256, 256).unwrap_err().to_string();
    assert!(err.contains("more cells per side"), "{err}");
    ControlGrid::new(&car, 4, 2).unwrap();
}

#[test]
fn config_files_are_strict() {
    let dir = scratch("config");
    // [heldout] seeds = 1e9 grew to 6 GB.
    let err = DesignConfig::from_toml_str("[heldout]\nseeds = 1000000000\n").unwrap_err();
    assert!(err.to_string().contains("heldout.seeds"), "{err}");
    // A top-level key beside [tunnel] was silently ignored.
    let tunnel = dir.join("tunnel.toml");
    std::fs::write(&tunnel, "particles = 5\n[tunnel]\nbursts = 1\n").unwrap();
    let out = evaluate_f1(&["--config", tunnel.to_str().unwrap()]);
    assert_fails(&out, 2, "outside the [tunnel] table");
    // A design config's own tables are fine beside it.
    std::fs::write(
        &tunnel,
        "[env]\ngrid_x = 4\n[tunnel]\nbursts = 1\nparticles = 64\n",
    )
    .unwrap();
    let out = evaluate_f1(&["--config", tunnel.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Unknown [ppo] keys exited 1, not the documented 2.
    let design = dir.join("design.toml");
    std::fs::write(&design, "[ppo]\nlearning_rat = 0.1\n").unwrap();
    let out = aero(&[
        "train",
        "--car",
        "f1",
        "--nx",
        "16",
        "--steps",
        "8",
        "--config",
        design.to_str().unwrap(),
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    assert_fails(&out, 2, "learning_rat");
}

fn saved_policy(dir: &Path) -> PathBuf {
    let out = dir.join("policy.safetensors");
    let run = aero(&[
        "rl-check",
        "--env",
        "cartpole",
        "--steps",
        "2048",
        "--save-policy",
        out.to_str().unwrap(),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    out
}

#[cfg(unix)]
#[test]
fn writers_refuse_devices_inputs_and_write_through_links() {
    use std::os::unix::fs::FileTypeExt;
    let dir = scratch("writers");
    let policy = saved_policy(&dir);
    let original = std::fs::read(&policy).unwrap();
    // Its own input: used to overwrite the policy.
    let out = aero(&[
        "export-onnx",
        policy.to_str().unwrap(),
        policy.to_str().unwrap(),
    ]);
    assert_fails(&out, 2, "same file as the input");
    assert_eq!(std::fs::read(&policy).unwrap(), original);
    // A device node: used to be replaced by a regular file, as root.
    let null = Path::new("/dev/null");
    let out = aero(&["export-onnx", policy.to_str().unwrap(), "/dev/null"]);
    assert_fails(&out, 1, "not a regular file");
    assert!(std::fs::metadata(null)
        .unwrap()
        .file_type()
        .is_char_device());
    // A symbolic link: the file it points to is written, the link stays.
    let target = dir.join("real.onnx");
    std::fs::write(&target, b"old").unwrap();
    let link = dir.join("link.onnx");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let out = aero(&[
        "export-onnx",
        policy.to_str().unwrap(),
        link.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(std::fs::read(&target).unwrap().len() > 100);
}
