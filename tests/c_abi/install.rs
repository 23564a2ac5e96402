//! `make install` into a scratch prefix, then a consumer project from outside the tree
//! (`tests/consumer/`) built against that prefix three ways — CMake's `find_package`,
//! `pkg-config --cflags --libs` and `pkg-config --static` — and run. The C examples also
//! build with `examples_c/CMakeLists.txt` against the prefix.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use common::examples::EXAMPLES;
use common::{have_tools, lib_dir, repo_root, run, scratch_dir, Runner, Sanitizer};

const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Runs a tool and returns its stdout, panicking with its output on failure.
fn tool(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The prefix `make install-files` wrote, with the libraries built with these tests (once per
/// test binary).
fn prefix() -> &'static Path {
    static PREFIX: OnceLock<PathBuf> = OnceLock::new();
    PREFIX.get_or_init(|| {
        let prefix = scratch_dir("prefix").join("usr");
        tool(
            Command::new("make")
                .current_dir(repo_root())
                .args(["-s", "install-files"])
                .arg(format!("PREFIX={}", prefix.display()))
                .arg(format!("LIBSRC={}", lib_dir().display())),
        );
        prefix
    })
}

/// A copy of `tests/consumer/` in a scratch directory: a project outside the source tree.
fn consumer_project(label: &str) -> PathBuf {
    let dir = scratch_dir(label);
    for file in ["consumer.c", "CMakeLists.txt"] {
        std::fs::copy(
            repo_root().join("tests/consumer").join(file),
            dir.join(file),
        )
        .unwrap();
    }
    dir
}

/// Runs a built consumer and checks what it printed.
fn run_consumer(exe: &Path) {
    let out = run(
        exe,
        &[],
        exe.parent().unwrap(),
        Runner::Direct(Sanitizer::None),
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.starts_with(&format!("aero {VERSION}: drag ")),
        "unexpected output: {text}"
    );
}

/// The `NEEDED` entries of an ELF file.
fn needed(file: &Path) -> Vec<String> {
    tool(Command::new("readelf").arg("-d").arg(file))
        .lines()
        .filter(|l| l.contains("(NEEDED)"))
        .filter_map(|l| l.split('[').nth(1)?.split(']').next().map(str::to_string))
        .collect()
}

/// True when `haystack` holds `needle` anywhere.
fn holds(haystack: &[u8], needle: &str) -> bool {
    haystack
        .windows(needle.len())
        .any(|w| w == needle.as_bytes())
}

/// The command line's crates (argument parsing, progress bars, signal handling) are linked into
/// the `aero` binary only, never into the library that hosts load. Each crate leaves its name in
/// the code that uses it (symbols and panic locations), which the binary shows as the control.
#[test]
fn the_library_links_no_command_line_crate() {
    let library = std::fs::read(lib_dir().join("libaero.so")).unwrap();
    let cli = std::fs::read(env!("CARGO_BIN_EXE_aero")).unwrap();
    for name in ["clap_builder", "indicatif", "ctrlc"] {
        assert!(
            holds(&cli, name),
            "control: the aero binary should use {name}"
        );
        assert!(!holds(&library, name), "libaero.so links {name}");
    }
}

#[test]
fn install_lays_out_the_prefix_with_a_soname() {
    if !have_tools(
        "install_lays_out_the_prefix",
        &["make", "patchelf", "readelf"],
    ) {
        return;
    }
    let prefix = prefix();
    let lib = prefix.join("lib");
    for file in [
        "include/aero.h".to_string(),
        format!("lib/libaero.so.{VERSION}"),
        "lib/libaero.a".into(),
        "lib/pkgconfig/aero.pc".into(),
        "lib/cmake/aero/aeroConfig.cmake".into(),
        "lib/cmake/aero/aeroConfigVersion.cmake".into(),
    ] {
        assert!(prefix.join(&file).is_file(), "{file} not installed");
    }
    let major = VERSION.split('.').next().unwrap();
    let soname = format!("libaero.so.{major}");
    assert_eq!(
        std::fs::read_link(lib.join(&soname)).unwrap(),
        PathBuf::from(format!("libaero.so.{VERSION}"))
    );
    assert_eq!(
        std::fs::read_link(lib.join("libaero.so")).unwrap(),
        PathBuf::from(&soname)
    );
    let dynamic = tool(
        Command::new("readelf")
            .arg("-d")
            .arg(lib.join(format!("libaero.so.{VERSION}"))),
    );
    assert!(
        dynamic.contains(&format!("Library soname: [{soname}]")),
        "no SONAME {soname}:\n{dynamic}"
    );
    let header = std::fs::read(prefix.join("include/aero.h")).unwrap();
    assert_eq!(
        header,
        std::fs::read(repo_root().join("include/aero.h")).unwrap()
    );
}

#[test]
fn cmake_find_package_consumer_runs_shared_and_static() {
    if !have_tools(
        "cmake_find_package_consumer",
        &["make", "patchelf", "cmake", "cc"],
    ) {
        return;
    }
    let project = consumer_project("consumer_cmake");
    let build = project.join("build");
    let major_minor: Vec<&str> = VERSION.split('.').take(2).collect();
    tool(
        Command::new("cmake")
            .arg("-S")
            .arg(&project)
            .arg("-B")
            .arg(&build)
            .arg(format!("-DCMAKE_PREFIX_PATH={}", prefix().display()))
            .arg(format!("-DAERO_WANT={}", major_minor.join("."))),
    );
    tool(Command::new("cmake").arg("--build").arg(&build));
    let shared = build.join("consumer_shared");
    let static_exe = build.join("consumer_static");
    assert!(needed(&shared).contains(&format!(
        "libaero.so.{}",
        VERSION.split('.').next().unwrap()
    )));
    assert!(
        !needed(&static_exe).iter().any(|n| n.starts_with("libaero")),
        "consumer_static links libaero dynamically"
    );
    run_consumer(&shared);
    run_consumer(&static_exe);

    // A newer version than the installed one is refused by aeroConfigVersion.cmake.
    let out = Command::new("cmake")
        .arg("-S")
        .arg(&project)
        .arg("-B")
        .arg(project.join("build-too-new"))
        .arg(format!("-DCMAKE_PREFIX_PATH={}", prefix().display()))
        .arg("-DAERO_WANT=99.0")
        .output()
        .expect("cmake");
    assert!(!out.status.success(), "find_package(aero 99.0) succeeded");
}

/// `pkg-config ARGS aero` against the installed prefix.
fn pkg_config(args: &[&str]) -> Vec<String> {
    let pc_dir = prefix().join("lib/pkgconfig");
    tool(
        Command::new("pkg-config")
            .args(args)
            .arg("aero")
            .env("PKG_CONFIG_PATH", pc_dir),
    )
    .split_whitespace()
    .map(str::to_string)
    .collect()
}

#[test]
fn pkg_config_consumer_runs_shared() {
    if !have_tools(
        "pkg_config_consumer_shared",
        &["make", "patchelf", "pkg-config", "cc"],
    ) {
        return;
    }
    let project = consumer_project("consumer_pkgconfig");
    let exe = project.join("consumer");
    let libdir = pkg_config(&["--variable=libdir"]).join("");
    tool(
        Command::new("cc")
            .args(["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"])
            .arg(project.join("consumer.c"))
            .arg("-o")
            .arg(&exe)
            .args(pkg_config(&["--cflags", "--libs"]))
            .arg(format!("-Wl,-rpath,{libdir}")),
    );
    assert!(needed(&exe).iter().any(|n| n.starts_with("libaero.so.")));
    run_consumer(&exe);
}

#[test]
fn pkg_config_static_consumer_runs() {
    if !have_tools(
        "pkg_config_consumer_static",
        &["make", "patchelf", "pkg-config", "cc"],
    ) {
        return;
    }
    let project = consumer_project("consumer_pkgconfig_static");
    let exe = project.join("consumer");
    let mut libs = pkg_config(&["--static", "--libs"]);
    assert!(
        libs.iter().any(|f| f == "-ldl"),
        "{libs:?} lacks Libs.private"
    );
    // libaero.so sits beside libaero.a, and -laero would take it: name the archive (the
    // README's recipe). The system libraries stay shared.
    for flag in &mut libs {
        if flag == "-laero" {
            *flag = "-l:libaero.a".into();
        }
    }
    tool(
        Command::new("cc")
            .args(["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"])
            .arg(project.join("consumer.c"))
            .arg("-o")
            .arg(&exe)
            .args(pkg_config(&["--static", "--cflags"]))
            .args(&libs),
    );
    assert!(!needed(&exe).iter().any(|n| n.starts_with("libaero")));
    run_consumer(&exe);
}

#[test]
fn examples_cmake_project_builds_against_the_prefix() {
    if !have_tools(
        "examples_cmake_against_prefix",
        &["make", "patchelf", "cmake", "cc"],
    ) {
        return;
    }
    for (label, static_flag) in [("examples_cmake", "OFF"), ("examples_cmake_static", "ON")] {
        let build = scratch_dir(label);
        tool(
            Command::new("cmake")
                .arg("-S")
                .arg(repo_root().join("examples_c"))
                .arg("-B")
                .arg(&build)
                .arg(format!("-DCMAKE_PREFIX_PATH={}", prefix().display()))
                .arg(format!("-DAERO_STATIC={static_flag}")),
        );
        tool(Command::new("cmake").arg("--build").arg(&build));
        for example in EXAMPLES {
            let exe = build.join(example.name);
            run(
                &exe,
                &example.args_in(&build),
                &build,
                Runner::Direct(Sanitizer::None),
            );
        }
    }
}
