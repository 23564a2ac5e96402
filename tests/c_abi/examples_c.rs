//! The C examples under `examples_c/` (listed in `tests/common/examples.rs`): each compiles
//! as strict C99 and runs, also under AddressSanitizer+UBSan and valgrind; the examples'
//! Makefile (shared and static) and the build-tree pkg-config file build them too; the
//! CMakeLists.txt builds them against an installed prefix in `tests/c_install.rs`.

use crate::common;

use std::path::Path;
use std::process::Command;

use common::examples::EXAMPLES;
use common::{have_tools, lib_dir, repo_root, run, scratch_dir, Build, Runner, Sanitizer};

#[test]
fn every_example_source_is_listed() {
    let mut sources: Vec<String> = std::fs::read_dir(repo_root().join("examples_c"))
        .expect("examples_c/")
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.strip_suffix(".c").map(str::to_string)
        })
        .collect();
    sources.sort();
    let mut listed: Vec<String> = EXAMPLES.iter().map(|e| e.name.to_string()).collect();
    listed.sort();
    assert_eq!(sources, listed, "examples_c/*.c and EXAMPLES differ");
}

fn run_all(test: &str, sanitizer: Sanitizer, runner: Runner, tools: &[&str]) {
    if !have_tools(test, tools) {
        return;
    }
    let dir = scratch_dir(test);
    let build = Build::c99().sanitized(sanitizer);
    // Examples are independent; running them side by side hides valgrind's start-up time.
    std::thread::scope(|scope| {
        let runs: Vec<_> = EXAMPLES
            .iter()
            .map(|example| scope.spawn(|| example.build_and_run(&build, &dir, runner)))
            .collect();
        for run in runs {
            if let Err(panic) = run.join() {
                std::panic::resume_unwind(panic);
            }
        }
    });
}

#[test]
fn examples_compile_strictly_and_run() {
    run_all(
        "examples",
        Sanitizer::None,
        Runner::Direct(Sanitizer::None),
        &["gcc"],
    );
}

#[test]
fn examples_are_clean_under_asan_and_ubsan() {
    let asan = Sanitizer::AddressUndefined;
    run_all("examples_asan", asan, Runner::Direct(asan), &["gcc"]);
}

#[test]
fn examples_are_clean_under_valgrind() {
    run_all(
        "examples_valgrind",
        Sanitizer::None,
        Runner::Valgrind,
        &["gcc", "valgrind"],
    );
}

#[test]
fn examples_compile_as_cxx17() {
    if !have_tools("examples_compile_as_cxx17", &["g++"]) {
        return;
    }
    let dir = scratch_dir("examples_cxx");
    let build = Build {
        extra_flags: vec!["-x".into(), "c++".into()],
        ..Build::cxx17()
    };
    for example in EXAMPLES {
        build.compile(&[example.source()], &dir, example.name);
    }
}

#[test]
fn stream_writes_a_csv_of_positions() {
    if !have_tools("stream_writes_a_csv_of_positions", &["gcc"]) {
        return;
    }
    let dir = scratch_dir("stream_csv");
    let stream = EXAMPLES.iter().find(|e| e.name == "stream").unwrap();
    stream.build_and_run(&Build::c99(), &dir, Runner::Direct(Sanitizer::None));
    let csv = std::fs::read_to_string(dir.join("particles.csv")).expect("particles.csv");
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("frame,time_s,x_m,y_m,z_m"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() > 100, "only {} rows", rows.len());
    assert!(rows
        .iter()
        .all(|r| r.len() == 5 && r.iter().all(|v| v.is_finite())));
    // Particles are above the floor and move downstream over the frames.
    assert!(rows.iter().all(|r| r[4] >= 0.0));
    let mean_x = |frame: f64| {
        let xs: Vec<f64> = rows
            .iter()
            .filter(|r| r[0] == frame)
            .map(|r| r[2])
            .collect();
        xs.iter().sum::<f64>() / xs.len() as f64
    };
    assert!(mean_x(5.0) > mean_x(0.0));
}

/// Runs a build tool, panicking with its output on failure.
fn tool(program: &str, args: &[&str], cwd: &Path) {
    let out = Command::new(program)
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap_or_else(|e| panic!("{program}: {e}"));
    assert!(
        out.status.success(),
        "{program} {args:?} failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn run_built(dir: &Path) {
    for example in EXAMPLES {
        let exe = dir.join(example.name);
        run(
            &exe,
            &example.args_in(dir),
            dir,
            Runner::Direct(Sanitizer::None),
        );
    }
}

#[test]
fn examples_makefile_builds_shared_and_static() {
    if !have_tools(
        "examples_makefile_builds_shared_and_static",
        &["make", "cc"],
    ) {
        return;
    }
    let lib = lib_dir();
    for (label, static_flag) in [("make_shared", "STATIC=0"), ("make_static", "STATIC=1")] {
        let dir = scratch_dir(label);
        let examples = repo_root().join("examples_c");
        tool(
            "make",
            &[
                "-s",
                "-B",
                &format!("OUT={}", dir.display()),
                &format!("LIBDIR={}", lib.display()),
                static_flag,
            ],
            &examples,
        );
        run_built(&dir);
    }
}

#[test]
fn pkg_config_file_links_an_example() {
    if !have_tools("pkg_config_file_links_an_example", &["pkg-config", "cc"]) {
        return;
    }
    let dir = scratch_dir("pkgconfig");
    // The same substitution as the Makefile's target/release/aero.pc rule.
    let template = std::fs::read_to_string(repo_root().join("aero.pc.in")).unwrap();
    let pc = template
        .replace("@PREFIX@", &repo_root().display().to_string())
        .replace("@LIBDIR@", "${prefix}/target/release")
        .replace("@RPATH@", "-Wl,-rpath,${libdir} ")
        .replace("@VERSION@", env!("CARGO_PKG_VERSION"));
    std::fs::write(dir.join("aero.pc"), pc).unwrap();
    let flags = Command::new("pkg-config")
        .args(["--cflags", "--libs", "aero"])
        .arg(format!("--define-variable=libdir={}", lib_dir().display()))
        .env("PKG_CONFIG_PATH", &dir)
        .output()
        .expect("pkg-config");
    assert!(
        flags.status.success(),
        "{}",
        String::from_utf8_lossy(&flags.stderr)
    );
    let flags = String::from_utf8(flags.stdout).unwrap();
    let example = &EXAMPLES[0];
    let exe = dir.join(example.name);
    let mut cc = Command::new("cc");
    cc.args(["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"])
        .arg(example.source())
        .arg("-o")
        .arg(&exe)
        .args(flags.split_whitespace())
        .arg("-lm");
    let out = cc.output().expect("cc");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    run(
        &exe,
        &example.args_in(&dir),
        &dir,
        Runner::Direct(Sanitizer::None),
    );
}
