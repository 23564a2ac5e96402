//! The Windows build: `aero.dll` and its import library cross-built for
//! `x86_64-pc-windows-gnu` with mingw-w64, every C example under `examples_c/` built with
//! mingw against them and run under Wine. Each example's output must equal the Linux build's,
//! except for measured times (the `timing` example's `*_ms_*` / `*_ns` fields). Files an example
//! writes must be byte-identical (text files up to Windows' CR LF line ends), except the weights of a policy trained on Windows: those come
//! from `exp`/`ln`/`tanh` of the platform's math library (msvcrt, not glibc), whose last-bit
//! differences training compounds to about 1e-7; they are compared to 1e-6. Also: the Unity
//! package tarball, which carries the Windows plugin next to the Linux one.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

use aero::onnx::inspect::decode_model;
use aero::onnx::proto::TensorProto;
use common::examples::EXAMPLES;
use common::{c_test_source, have_tools, repo_root, scratch_dir, Build, Runner, Sanitizer};

const TARGET: &str = "x86_64-pc-windows-gnu";
const MINGW_CC: &str = "x86_64-w64-mingw32-gcc";

/// Runs `cmd`, panicking with its output unless it succeeds; returns stdout.
fn checked(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} exited with {}:\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Cross-builds the library for Windows (a no-op when it is fresh) and returns the directory
/// with `aero.dll`, `libaero.dll.a` (import library) and `libaero.a`.
fn windows_library() -> PathBuf {
    let target_dir = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("target"));
    checked(
        Command::new(env!("CARGO"))
            .current_dir(repo_root())
            // The CLI too, as `make windows` builds it, so `make dist` later finds both fresh.
            .args([
                "build",
                "--release",
                "--lib",
                "--bin",
                "aero",
                "--target",
                TARGET,
            ])
            .arg("--target-dir")
            .arg(&target_dir),
    );
    let dir = target_dir.join(TARGET).join("release");
    for file in ["aero.dll", "libaero.dll.a", "libaero.a"] {
        assert!(
            dir.join(file).is_file(),
            "{file} missing in {}",
            dir.display()
        );
    }
    dir
}

/// Output with the run's directory replaced by `{out}` and measured times dropped.
fn comparable(stdout: &str, out_dir: &Path) -> Vec<String> {
    let dir = out_dir.display().to_string();
    stdout
        .replace(&dir, "{out}")
        .lines()
        .map(|line| {
            line.split(' ')
                .filter(|token| {
                    let key = token.split('=').next().unwrap_or("");
                    !(token.contains('=') && (key.contains("_ms_") || key.ends_with("_ns")))
                })
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect()
}

/// A Wine command with its own prefix under the target directory and no debug chatter.
fn wine(exe: &Path, args: &[String], cwd: &Path, prefix: &Path) -> Command {
    let mut cmd = Command::new("wine");
    cmd.arg(exe)
        .args(args)
        .current_dir(cwd)
        .env("WINEPREFIX", prefix)
        .env("WINEARCH", "win64")
        .env("WINEDEBUG", "-all")
        .env("WINEDLLOVERRIDES", "mscoree,mshtml=");
    cmd
}

#[test]
fn c_examples_built_with_mingw_run_under_wine_like_on_linux() {
    if !have_tools("c_examples_under_wine", &[MINGW_CC, "wine"]) {
        return;
    }
    let windows = windows_library();
    let dir = scratch_dir("wine");
    std::fs::copy(windows.join("aero.dll"), dir.join("aero.dll")).unwrap();
    // Wine 8 (Debian 12) lacks bcryptprimitives.dll, which Rust's std imports for ProcessPrng;
    // Windows 10+ has it. A stand-in next to the programs fills that gap for the test run.
    checked(
        Command::new(MINGW_CC)
            .args(["-shared", "-O2", "-Wall", "-Wextra", "-Werror"])
            .arg(c_test_source("bcryptprimitives.c"))
            .arg("-o")
            .arg(dir.join("bcryptprimitives.dll"))
            .arg("-ladvapi32"),
    );
    let prefix = dir.join("wineprefix");
    for example in EXAMPLES {
        let exe = dir.join(format!("{}.exe", example.name));
        checked(
            Command::new(MINGW_CC)
                .args([
                    "-std=c99",
                    "-O2",
                    "-Wall",
                    "-Wextra",
                    "-Wpedantic",
                    "-Werror",
                ])
                .arg("-I")
                .arg(repo_root().join("include"))
                .arg(example.source())
                .arg("-o")
                .arg(&exe)
                .arg(windows.join("libaero.dll.a"))
                // clock_gettime (timing.c) is in winpthreads; -static keeps it and the
                // mingw runtime inside the program, so only aero.dll sits beside it.
                .args(["-static", "-lpthread"]),
        );

        let linux_dir = scratch_dir(&format!("linux-{}", example.name));
        let linux =
            example.build_and_run(&Build::c99(), &linux_dir, Runner::Direct(Sanitizer::None));
        let wine_dir = scratch_dir(&format!("wine-{}", example.name));
        let windows_out = checked(&mut wine(
            &exe,
            &example.args_in(&wine_dir),
            &wine_dir,
            &prefix,
        ));
        assert_eq!(
            comparable(&windows_out, &wine_dir),
            comparable(&String::from_utf8_lossy(&linux.stdout), &linux_dir),
            "{}: Windows (Wine) and Linux print different results",
            example.name
        );
        for file in std::fs::read_dir(&wine_dir).unwrap() {
            let file = file.unwrap().path();
            let name = file.file_name().unwrap().to_string_lossy().into_owned();
            let (windows_bytes, linux_bytes) = (
                std::fs::read(&file).unwrap(),
                std::fs::read(linux_dir.join(&name)).unwrap_or_default(),
            );
            let label = format!("{}: {name}", example.name);
            if name.ends_with(".onnx") && example.name == "train" {
                assert_same_policy_model(&windows_bytes, &linux_bytes, &label);
            } else if name.ends_with(".csv") {
                // Written in text mode: Windows ends its lines with CR LF.
                let windows_text = String::from_utf8(windows_bytes).unwrap();
                assert!(
                    windows_text.replace("\r\n", "\n").as_bytes() == linux_bytes,
                    "{label} differs between Windows and Linux"
                );
            } else {
                assert!(
                    windows_bytes == linux_bytes,
                    "{label} differs between Windows and Linux"
                );
            }
        }
    }
}

/// The float values of a tensor (raw little-endian data or `float_data`).
fn tensor_floats(tensor: &TensorProto) -> Vec<f32> {
    if tensor.raw_data.is_empty() {
        return tensor.float_data.clone();
    }
    tensor
        .raw_data
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

/// Two ONNX policies with the same graph and attributes whose weights agree to 1e-6.
fn assert_same_policy_model(windows: &[u8], linux: &[u8], label: &str) {
    let mut windows = decode_model(windows, label).expect("Windows ONNX file");
    let mut linux = decode_model(linux, label).expect("Linux ONNX file");
    let (wg, lg) = (
        windows.graph.as_mut().expect("graph"),
        linux.graph.as_mut().expect("graph"),
    );
    assert_eq!(wg.initializer.len(), lg.initializer.len(), "{label}");
    for (w, l) in wg.initializer.iter_mut().zip(&mut lg.initializer) {
        let (wv, lv) = (tensor_floats(w), tensor_floats(l));
        assert_eq!(wv.len(), lv.len(), "{label}: {}", w.name);
        for (a, b) in wv.iter().zip(&lv) {
            assert!(
                (a - b).abs() <= 1e-6 * a.abs().max(1.0),
                "{label}: {} differs beyond 1e-6: {a} vs {b}",
                w.name
            );
        }
        for t in [&mut *w, &mut *l] {
            t.raw_data.clear();
            t.float_data.clear();
        }
    }
    assert!(windows == linux, "{label}: graphs or metadata differ");
}

/// `make unity-files` with the Linux library built with these tests and the cross-built
/// aero.dll: the UPM tarball has both plugins, with their importer settings, and a `.meta`
/// beside every asset Unity imports.
#[test]
fn unity_package_tarball_carries_both_plugins_and_every_meta() {
    if !have_tools(
        "unity_package_tarball",
        &["make", "tar", "x86_64-w64-mingw32-strip"],
    ) {
        return;
    }
    let windows = windows_library();
    let out = scratch_dir("unity");
    checked(
        Command::new("make")
            .current_dir(repo_root())
            .args(["-s", "unity-files"])
            .arg(format!("UNITY_OUT={}", out.display()))
            .arg(format!(
                "UNITY_LINUX_LIB={}",
                common::lib_dir().join("libaero.so").display()
            ))
            .arg(format!(
                "UNITY_WINDOWS_LIB={}",
                windows.join("aero.dll").display()
            )),
    );
    let tarball = out.join(format!(
        "com.aero.bindings-{}.tgz",
        env!("CARGO_PKG_VERSION")
    ));
    let listing = checked(Command::new("tar").arg("-tzf").arg(&tarball));
    let entries: Vec<&str> = listing.lines().map(|l| l.trim_end_matches('/')).collect();
    for needed in [
        "package/package.json",
        "package/Runtime/Aero.cs",
        "package/LICENSE.md",
        "package/Plugins/x86_64/libaero.so",
        "package/Plugins/x86_64/aero.dll",
        "package/Samples~/DesignAgent/AeroDesignAgent.cs",
    ] {
        assert!(entries.contains(&needed), "{needed} not in the tarball");
    }
    for entry in &entries {
        let imported = *entry != "package" && !entry.contains("~") && !entry.ends_with(".meta");
        if imported {
            let meta = format!("{entry}.meta");
            assert!(
                entries.contains(&meta.as_str()),
                "{entry} has no .meta in the tarball"
            );
        }
    }
    let plugins = out.join("com.aero.bindings/Plugins/x86_64");
    let so = std::fs::read(plugins.join("libaero.so")).unwrap();
    let dll = std::fs::read(plugins.join("aero.dll")).unwrap();
    assert_eq!(&so[..4], b"\x7fELF", "libaero.so is not an ELF file");
    assert_eq!(&dll[..2], b"MZ", "aero.dll is not a PE file");
}

/// `make wheel-windows-files` packs the cross-built aero.dll and aero.exe into a
/// `py3-none-win_amd64` wheel beside the Python package (installing it needs Windows).
#[test]
fn windows_wheel_carries_the_dll_and_the_cli() {
    let python = std::env::var_os("AERO_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".venv/bin/python"));
    let has_build = Command::new(&python)
        .args(["-c", "import build"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_build {
        assert!(
            !common::test_all(),
            "AERO_TEST_ALL=1 and {} lacks `build` (make venv-dist)",
            python.display()
        );
        eprintln!("SKIPPED windows_wheel: no test venv with `build` (make venv-dist)");
        return;
    }
    if !have_tools("windows_wheel", &["make", "x86_64-w64-mingw32-strip"]) {
        return;
    }
    let windows = windows_library();
    let out = scratch_dir("windows-wheel");
    checked(
        Command::new("make")
            .current_dir(repo_root())
            .args(["-s", "wheel-windows-files"])
            .arg(format!("PY={}", python.display()))
            .arg(format!("WINDOWS_DIR={}", windows.display()))
            .arg(format!("WHEEL_WORK={}", out.join("work").display()))
            .arg(format!("WHEEL_OUT={}", out.display())),
    );
    let wheel = out.join(format!(
        "aero-{}-py3-none-win_amd64.whl",
        env!("CARGO_PKG_VERSION")
    ));
    let listing = checked(
        Command::new(&python)
            .args(["-m", "zipfile", "-l"])
            .arg(&wheel),
    );
    for file in [
        "aero/aero.dll",
        "aero/aero.exe",
        "aero/__init__.py",
        "aero/py.typed",
    ] {
        assert!(
            listing.contains(file),
            "{file} not in {}:\n{listing}",
            wheel.display()
        );
    }
    assert!(
        !listing.contains("libaero.so"),
        "a Linux library in the Windows wheel"
    );
}
