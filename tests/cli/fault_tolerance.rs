//! Faults a long run must survive: SIGKILL or SIGTERM at a random point of `aero train`,
//! then `--resume`, must finish with the report of an uninterrupted run; a full disk while
//! checkpointing is a clear error that leaves the previous checkpoint intact; a damaged or
//! mixed checkpoint, and a flipped byte in a policy, are clear errors; a fresh run refuses
//! to overwrite one.

use crate::common::{aero, scratch};

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A small PPO run: several updates of 64 steps, a few seconds in all.
fn config(dir: &Path) -> PathBuf {
    let path = dir.join("small.toml");
    std::fs::write(
        &path,
        "[env]\ngrid_x = 4\ngrid_y = 2\ntime_horizon = 8\n\
         [tunnel]\nparticles = 1024\nbursts = 1\n\
         [heldout]\nseeds = 2\nbursts = 1\n\
         [ppo]\nenvs = 2\n\
         [ppo.trainer]\nbatch_size = 32\nbuffer_size = 64\nhidden_units = 16\ntime_horizon = 8\nmax_steps = 1536\n",
    )
    .unwrap();
    path
}

fn train_args<'a>(config: &'a str, out: &'a str) -> Vec<&'a str> {
    vec![
        "train",
        "--car",
        "f1",
        "--nx",
        "24",
        "--steps",
        "1536",
        "--config",
        config,
        "--out",
        out,
        "--json",
        "--no-lattice-check",
    ]
}

/// report.json without its wall-clock fields.
fn report_without_times(out: &Path) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(map) => {
                map.retain(|k, _| !k.contains("second"));
                map.values_mut().for_each(strip);
            }
            serde_json::Value::Array(items) => items.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let text = std::fs::read_to_string(out.join("report.json")).unwrap();
    let mut value: serde_json::Value = serde_json::from_str(&text).unwrap();
    strip(&mut value);
    value
}

/// A pseudo-random fraction in 0.2..0.8 (test processes differ in time and pid).
fn random_fraction() -> f64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos() as u64;
    let mix = (nanos ^ ((std::process::id() as u64) << 32)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    0.2 + 0.6 * ((mix >> 11) as f64 / (1u64 << 53) as f64)
}

/// Runs the small training to the end once, uninterrupted; returns its report and duration.
fn reference(dir: &Path, config: &str) -> (serde_json::Value, Duration) {
    let out = dir.join("reference");
    let started = Instant::now();
    let o = aero(&train_args(config, out.to_str().unwrap()));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (report_without_times(&out), started.elapsed())
}

/// Starts the training, sends `signal` at a random point after the first checkpoint, then
/// resumes and checks the report against the uninterrupted run.
fn interrupted_run_resumes_to_the_same_report(name: &str, signal: &str) {
    let dir = scratch(name);
    let config = config(&dir);
    let config = config.to_str().unwrap();
    let (expected, duration) = reference(&dir, config);
    let out = dir.join("interrupted");
    let out_str = out.to_str().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_aero"))
        .args(train_args(config, out_str))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let manifest = out.join("checkpoint/manifest.json");
    while !manifest.exists() && started.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(manifest.exists(), "no checkpoint right after setup");
    std::thread::sleep(duration.mul_f64(random_fraction()));
    let killed = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    if signal == "-TERM" && !out.join("report.json").exists() {
        // SIGTERM stops like Ctrl-C: a checkpoint, then exit code 130.
        assert_eq!(status.code(), Some(130), "{status:?}");
    }
    let mut args = train_args(config, out_str);
    args.push("--resume");
    let o = aero(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(report_without_times(&out), expected);
}

#[test]
fn sigkill_then_resume_equals_an_uninterrupted_run() {
    interrupted_run_resumes_to_the_same_report("fault_sigkill", "-KILL");
}

#[test]
fn sigterm_then_resume_equals_an_uninterrupted_run() {
    interrupted_run_resumes_to_the_same_report("fault_sigterm", "-TERM");
}

/// CMA-ES and random search checkpoint right after setup, as PPO does (they used to write
/// their first checkpoint after 30 s, so a run killed sooner could not resume); SIGKILL then
/// and `--resume` end with the uninterrupted run's report.
#[test]
fn baselines_killed_right_after_setup_resume_to_the_same_report() {
    for method in ["cmaes", "random"] {
        let dir = scratch(&format!("fault_setup_{method}"));
        let config = config(&dir);
        let config = config.to_str().unwrap();
        let reference_out = dir.join("reference");
        let out = dir.join("interrupted");
        let args = |out: &Path| {
            let mut args: Vec<String> = train_args(config, out.to_str().unwrap())
                .into_iter()
                .map(String::from)
                .collect();
            let steps = args.iter().position(|a| a == "--steps").unwrap();
            args.splice(steps..steps + 2, ["--evaluations".into(), "1000".into()]);
            args.extend(["--method", method].map(String::from));
            args
        };
        let run = |args: &[String]| aero(&args.iter().map(String::as_str).collect::<Vec<_>>());
        let o = run(&args(&reference_out));
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut child = Command::new(env!("CARGO_BIN_EXE_aero"))
            .args(args(&out))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let started = Instant::now();
        let manifest = out.join("checkpoint/manifest.json");
        while !manifest.exists() && started.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(2));
        }
        let text = std::fs::read_to_string(&manifest).expect("a checkpoint");
        child.kill().unwrap();
        child.wait().unwrap();
        let first: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(first["update"], 0, "{method}: first checkpoint {text}");
        let mut resume = args(&out);
        resume.push("--resume".into());
        let o = run(&resume);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(
            report_without_times(&out),
            report_without_times(&reference_out),
            "{method}"
        );
    }
}

#[test]
fn a_fresh_run_refuses_to_replace_one_and_a_mixed_checkpoint_is_refused() {
    let dir = scratch("fault_refuse");
    let config = config(&dir);
    let config = config.to_str().unwrap();
    let out = dir.join("run");
    let out_str = out.to_str().unwrap();
    let o = aero(&train_args(config, out_str));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // A second fresh run used to overwrite the checkpoint silently.
    let o = aero(&train_args(config, out_str));
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    let mut forced = train_args(config, out_str);
    forced.push("--force");
    assert!(aero(&forced).status.success());

    // A part of another update under the manifest's name: used to give a wrong report.
    let checkpoint = out.join("checkpoint");
    let part = std::fs::read_dir(&checkpoint)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "json") && !p.ends_with("manifest.json"))
        .unwrap();
    let mut text = std::fs::read_to_string(&part).unwrap();
    text = text.replacen("\"evaluations_before\":", "\"evaluations_before\":1", 1);
    std::fs::write(&part, text).unwrap();
    let mut resume = train_args(config, out_str);
    resume.push("--resume");
    let o = aero(&resume);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("does not match the manifest"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn flipped_bytes_in_policy_and_checkpoint_files_are_errors() {
    let dir = scratch("fault_flips");
    let config = config(&dir);
    let out = dir.join("run");
    let o = aero(&train_args(config.to_str().unwrap(), out.to_str().unwrap()));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let policy = out.join("policy.safetensors");
    let bytes = std::fs::read(&policy).unwrap();
    let header = 8 + u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    // 20 bytes flipped in the weights (the header, when damaged, fails to parse anyway).
    let mut damaged = bytes.clone();
    for k in 0..20 {
        let at = header + (k * 7919) % (bytes.len() - header);
        damaged[at] ^= 0x5a;
    }
    std::fs::write(&policy, &damaged).unwrap();
    let err = aero::rl::Policy::load(&policy)
        .map(|_| ())
        .expect_err("refused")
        .to_string();
    assert!(err.contains("checksum mismatch"), "{err}");
    let onnx = dir.join("policy.onnx");
    let o = aero(&[
        "export-onnx",
        policy.to_str().unwrap(),
        onnx.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));

    // The same in the trainer checkpoint: the manifest catches it first.
    let ckpt = std::fs::read_dir(out.join("checkpoint"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "ckpt"))
        .unwrap();
    let bytes = std::fs::read(&ckpt).unwrap();
    let mut damaged = bytes.clone();
    let len = damaged.len();
    damaged[len - 5] ^= 1;
    std::fs::write(&ckpt, &damaged).unwrap();
    let mut resume = train_args(config.to_str().unwrap(), out.to_str().unwrap());
    resume.push("--resume");
    let o = aero(&resume);
    assert_eq!(o.status.code(), Some(1));
    // And the file on its own (as aero_trainer_load_checkpoint reads it) fails its checksum.
    let reader_err = {
        let model = aero::model::VoxelModel::preset("f1", 24).unwrap();
        let spec = aero::design::RunSpec {
            method: aero::design::Method::Ppo,
            steps: 1536,
            seed: 1,
            config: aero::design::DesignConfig::load(&config).unwrap(),
            checkpoint_dir: None,
            resume: false,
            cancel: None,
            evaluations: None,
            lattice_check: false,
        };
        let mut trainer = aero::design::design_trainer(&model, &spec, &spec.config.ppo).unwrap();
        trainer
            .load_checkpoint(&ckpt)
            .expect_err("refused")
            .to_string()
    };
    assert!(reader_err.contains("checksum mismatch"), "{reader_err}");

    // A part that became a device is refused before it is read.
    std::fs::remove_file(&ckpt).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &ckpt).unwrap();
    let o = aero(&resume);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not a regular file"), "{err}");
}

#[test]
fn devices_given_as_input_files_are_refused() {
    let dir = scratch("fault_devices");
    let zero = dir.join("zero.toml");
    let _ = std::fs::remove_file(&zero);
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let zero = zero.to_str().unwrap();
    let out = dir.join("out");
    let train = aero(&train_args(zero, out.to_str().unwrap()));
    let export = aero(&["export-onnx", zero, dir.join("p.onnx").to_str().unwrap()]);
    let evaluate = aero(&["evaluate", "--car", "f1", "--nx", "16", "--config", zero]);
    for (what, o) in [
        ("train", train),
        ("export-onnx", export),
        ("evaluate", evaluate),
    ] {
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{what}");
        assert!(err.contains("not a regular file"), "{what}: {err}");
    }
}

/// Mounts a small tmpfs at `dir`; false when this machine does not allow it.
fn mount_tmpfs(dir: &Path, size: &str) -> bool {
    std::fs::create_dir_all(dir).unwrap();
    Command::new("mount")
        .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
        .arg(dir)
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn a_full_disk_is_a_clear_error_and_keeps_the_previous_checkpoint() {
    use aero::design::manifest;
    let dir = scratch("fault_disk_full");
    let mount = dir.join("small");
    if !mount_tmpfs(&mount, "256k") {
        // The same failure path is covered without a mount by safe_file's bounded-writer
        // unit test (a_failed_fill_keeps_the_old_file).
        eprintln!("fault_disk_full: skipped, mounting a tmpfs is not permitted here");
        return;
    }
    let result = std::panic::catch_unwind(|| {
        let checkpoint = mount.join("checkpoint");
        let first = vec![1u8; 40_000];
        manifest::save(&checkpoint, 1, &[("trainer", "ckpt", &first)]).unwrap();
        // Fill most of the disk, then try a checkpoint that no longer fits.
        std::fs::write(mount.join("filler"), vec![0u8; 180_000]).unwrap();
        let second = vec![2u8; 60_000];
        let err = manifest::save(&checkpoint, 2, &[("trainer", "ckpt", &second)])
            .unwrap_err()
            .to_string();
        assert!(err.contains("no space left"), "{err}");
        let loaded = manifest::load(&checkpoint).unwrap();
        assert_eq!(loaded.update, 1);
        assert_eq!(loaded.part(&checkpoint, "trainer").unwrap().1, first);
        // No temporary file is left behind.
        let names: Vec<String> = std::fs::read_dir(&checkpoint)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
    });
    let _ = Command::new("umount").arg(&mount).status();
    if let Err(panic) = result {
        std::panic::resume_unwind(panic);
    }
}
