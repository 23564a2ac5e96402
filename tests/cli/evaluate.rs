//! `aero evaluate` as a user runs it: JSON keys, readable output, bad flags → exit code 2.

use crate::common::aero;

const METRIC_KEYS: [&str; 16] = [
    "drag_force",
    "lift_force",
    "side_force",
    "drag_force_stderr",
    "drag_coefficient",
    "frontal_area",
    "kinetic_energy",
    "kinetic_energy_ratio",
    "collision_count",
    "collisions",
    "particles_emitted",
    "particles_hit",
    "particles_exited",
    "particles_absorbed",
    "heightmap_sum",
    "simulated_time",
];

#[test]
fn json_has_every_metric_and_the_speed() {
    for car in ["f1", "duesen-bayern", "corvette-c8"] {
        let out = aero(&[
            "evaluate",
            "--car",
            car,
            "--nx",
            "64",
            "--particles",
            "5000",
            "--json",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        for key in METRIC_KEYS.iter().chain(["particles_per_second"].iter()) {
            assert!(v.get(*key).is_some(), "{car}: missing {key} in {v}");
        }
        assert!(v["drag_force"].as_f64().unwrap() > 0.0);
        assert_eq!(v["particles_emitted"].as_u64().unwrap(), 5000 * 4);
    }
}

#[test]
fn flags_reach_the_tunnel_and_the_heat_map_is_written() {
    let dir = std::env::temp_dir().join(format!("aero-eval-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let heat = dir.join("heat.png");
    let slow = aero(&[
        "evaluate",
        "--car",
        "f1",
        "--nx",
        "64",
        "--particles",
        "4000",
        "--speed-mph",
        "30",
        "--json",
    ]);
    let fast = aero(&[
        "evaluate",
        "--car",
        "f1",
        "--nx",
        "64",
        "--particles",
        "4000",
        "--speed-mph",
        "60",
        "--surface",
        "smooth",
        "--jitter",
        "0.1",
        "--yaw-deg",
        "-5",
        "--radius",
        "0.01",
        "--heatmap",
        heat.to_str().unwrap(),
        "--json",
    ]);
    let drag = |o: &std::process::Output| {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["drag_force"]
            .as_f64()
            .unwrap()
    };
    assert!(drag(&fast) > 2.0 * drag(&slow));
    assert_eq!(&std::fs::read(&heat).unwrap()[..4], b"\x89PNG");
    let table = aero(&[
        "evaluate",
        "--car",
        "corvette-c8",
        "--nx",
        "48",
        "--particles",
        "2000",
    ]);
    let text = String::from_utf8(table.stdout).unwrap();
    assert!(text.contains("drag_force") && text.contains(" N"), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_values_exit_2_naming_the_flag() {
    for (args, flag) in [
        (vec!["--car", "f1", "--speed-mph", "500"], "--speed-mph"),
        (vec!["--car", "f1", "--speed-mph", "0"], "--speed-mph"),
        (vec!["--car", "f1", "--radius", "-1"], "--radius"),
        (vec!["--car", "f1", "--restitution", "2"], "--restitution"),
        (vec!["--car", "f1", "--surface", "lumpy"], "--surface"),
        (vec!["--car", "f1", "--solver", "magic"], "--solver"),
        (vec!["--car", "f1", "--particles", "0"], "--particles"),
        (vec!["--car", "bus"], "--car"),
        (vec!["--car", "f1", "--nx", "3"], "--nx"),
        // Valid alone, together too little viscosity for the car's 16 cells: once named no flag.
        (
            vec![
                "--car",
                "f1",
                "--nx",
                "16",
                "--solver",
                "lattice",
                "--lattice-speed",
                "0.2",
                "--lattice-reynolds",
                "5e8",
            ],
            "--lattice-reynolds, --lattice-speed:",
        ),
        (vec!["--heightmap", "/nonexistent/car.png"], "car.png"),
        (
            vec!["--car", "f1", "--config", "/nonexistent/x.toml"],
            "x.toml",
        ),
    ] {
        let mut full = vec!["evaluate"];
        full.extend(args.iter());
        let out = aero(&full);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_ne!(out.status.code(), Some(0), "{args:?}");
        assert!(err.contains(flag), "{args:?}: {err}");
        if flag.starts_with("--") {
            assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        }
        assert_eq!(err.trim().lines().count(), 1, "one-line message: {err}");
    }
}

#[test]
fn config_file_sets_fields_and_flags_override_it() {
    let dir = std::env::temp_dir().join(format!("aero-eval-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("tunnel.toml");
    std::fs::write(
        &cfg,
        "[tunnel]\nparticles = 3000\nbursts = 2\nair_speed_mph = 40\n",
    )
    .unwrap();
    let out = aero(&[
        "evaluate",
        "--car",
        "f1",
        "--nx",
        "48",
        "--config",
        cfg.to_str().unwrap(),
        "--bursts",
        "3",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["particles_emitted"].as_u64(), Some(9000));
    std::fs::write(&cfg, "partikles = 3\n").unwrap();
    let out = aero(&["evaluate", "--car", "f1", "--config", cfg.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("partikles"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn lattice_figures_are_written_and_flow_png_needs_the_lattice() {
    let dir = std::env::temp_dir().join(format!("aero-eval-figures-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (flow, cp) = (dir.join("flow.png"), dir.join("cp.png"));
    let out = aero(&[
        "evaluate",
        "--car",
        "f1",
        "--nx",
        "16",
        "--solver",
        "lattice",
        "--lattice-max-steps",
        "100",
        "--flow-png",
        flow.to_str().unwrap(),
        "--heatmap",
        cp.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for path in [&flow, &cp] {
        let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
        let info = decoder.read_info().unwrap();
        // Figures, not one pixel per cell: the 16-column car spans hundreds of pixels.
        assert!(
            info.info().width >= 900,
            "{}: {:?}",
            path.display(),
            info.info()
        );
    }
    let out = aero(&[
        "evaluate",
        "--car",
        "f1",
        "--flow-png",
        flow.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--solver lattice"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_lattice_too_large_for_memory_is_out_of_memory_not_a_bad_flag() {
    // 1.3 GB of populations under a 400 MB address-space limit.
    let o = std::process::Command::new("sh")
        .args([
            "-c",
            "ulimit -v 400000 && exec \"$0\" evaluate --car f1 --nx 64 --solver lattice \
             --lattice-cells-per-voxel 4",
            env!("CARGO_BIN_EXE_aero"),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("out of memory") && err.contains("MB"), "{err}");
}

#[test]
fn lattice_case_describes_the_lattice_that_ran() {
    let dir = crate::common::scratch("eval-lattice-case");
    let case = dir.join("lattice.json");
    let out = aero(&[
        "evaluate",
        "--car",
        "f1",
        "--nx",
        "16",
        "--solver",
        "lattice",
        "--lattice-cells-per-voxel",
        "2",
        "--lattice-max-steps",
        "200",
        "--lattice-case",
        case.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let metrics: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let lattice: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&case).unwrap()).unwrap();
    let cells: Vec<usize> = serde_json::from_value(lattice["cells"].clone()).unwrap();
    let columns: Vec<Vec<usize>> = serde_json::from_value(lattice["solid_height"].clone()).unwrap();
    assert_eq!(columns.len(), cells[1]);
    assert!(columns.iter().all(|row| row.len() == cells[0]));
    // Every voxel of the model is 2 x 2 x 2 solid cells.
    let solid: usize = columns.iter().flatten().sum();
    let voxels = metrics["heightmap_sum"].as_f64().unwrap();
    assert_eq!(solid as f64, 8.0 * voxels, "{lattice}");
    assert_eq!(lattice["solid_cells"].as_u64(), Some(solid as u64));
    assert_eq!(lattice["cells_per_voxel"].as_u64(), Some(2));
    assert_eq!(lattice["drag_force"], metrics["drag_force"]);
    assert_eq!(lattice["simulated_time"], metrics["simulated_time"]);
    assert_eq!(lattice["faces"]["x_min"]["rule"], "inlet");
    assert_eq!(lattice["faces"]["x_max"]["rule"], "outlet");
    assert_eq!(lattice["faces"]["z_min"]["rule"], "wall");
    let averaged = lattice["averaging_time"].as_f64().unwrap();
    assert!(averaged > 0.0 && averaged <= lattice["simulated_time"].as_f64().unwrap());
    let dx = lattice["dx"].as_f64().unwrap();
    assert!((dx - 0.5 * lattice["reference_length"].as_f64().unwrap() / 16.0).abs() < 1e-6);
    let particles = aero(&[
        "evaluate",
        "--car",
        "f1",
        "--lattice-case",
        case.to_str().unwrap(),
    ]);
    assert_eq!(particles.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&particles.stderr).contains("--lattice-case"));
}
