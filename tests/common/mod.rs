//! Building and running C and C++ programs against the library for the integration tests.
//!
//! Programs link the `libaero.so` / `libaero.a` that cargo built together with the test
//! binary, and include `include/aero.h`. A missing compiler or tool skips the test with a
//! message, or fails it when `AERO_TEST_ALL=1` (CI). The C examples and their arguments are
//! listed once, in [`examples::EXAMPLES`].

#![allow(dead_code)] // each test binary uses the part of the harness it needs

pub mod bindings;
pub mod design;
pub mod examples;
pub mod onnx;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Root of the repository (the package directory).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `include/`, holding `aero.h`.
pub fn include_dir() -> PathBuf {
    repo_root().join("include")
}

/// Directory with the `libaero.so` and `libaero.a` built in the same cargo run as this test
/// binary (`target/<profile>/deps`, next to the test executable), so programs always link
/// the current code.
pub fn lib_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("path of the test executable");
    let dir = exe
        .parent()
        .expect("test executable has a directory")
        .to_path_buf();
    assert!(
        dir.join("libaero.so").exists(),
        "libaero.so not found next to the test binary in {}",
        dir.display()
    );
    dir
}

/// Scratch directory for build products and program output of this test binary.
pub fn scratch_dir(label: &str) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("c-tests")
        .join(format!("{label}-{}-{n}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("create scratch directory");
    dir
}

/// Runs the `aero` command line built with these tests and collects its output.
pub fn aero(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_aero"))
        .args(args)
        .output()
        .expect("run aero")
}

/// An empty folder `name` in cargo's scratch space for tests (emptied first).
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch folder");
    dir
}

/// True when `AERO_TEST_ALL=1`: a missing tool is then a failure instead of a skip.
pub fn test_all() -> bool {
    std::env::var("AERO_TEST_ALL").is_ok_and(|v| v == "1")
}

/// Whether every tool in `names` can be run (`name --version`). When one is missing, prints
/// why the test is skipped and returns false, or panics under `AERO_TEST_ALL=1`.
pub fn have_tools(test: &str, names: &[&str]) -> bool {
    for name in names {
        let works = Command::new(name)
            .arg("--version")
            .output()
            .is_ok_and(|out| out.status.success());
        if !works {
            assert!(
                !test_all(),
                "{test}: `{name}` is required (AERO_TEST_ALL=1) but not available"
            );
            eprintln!("SKIPPED {test}: `{name}` is not available");
            return false;
        }
    }
    true
}

/// Instrumentation of a build.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sanitizer {
    None,
    /// AddressSanitizer (with leak checking) and UndefinedBehaviorSanitizer, fatal on error.
    AddressUndefined,
    /// ThreadSanitizer.
    Thread,
}

impl Sanitizer {
    fn flags(self) -> &'static [&'static str] {
        match self {
            Sanitizer::None => &[],
            Sanitizer::AddressUndefined => &[
                "-fsanitize=address,undefined",
                "-fno-sanitize-recover=all",
                "-fno-omit-frame-pointer",
            ],
            Sanitizer::Thread => &["-fsanitize=thread", "-fno-omit-frame-pointer"],
        }
    }

    fn env(self) -> Vec<(&'static str, String)> {
        match self {
            Sanitizer::None => Vec::new(),
            Sanitizer::AddressUndefined => vec![
                ("ASAN_OPTIONS", "detect_leaks=1:exitcode=86".into()),
                ("UBSAN_OPTIONS", "print_stacktrace=1:halt_on_error=1".into()),
            ],
            Sanitizer::Thread => {
                let suppressions = c_test_source("tsan.supp");
                vec![(
                    "TSAN_OPTIONS",
                    format!(
                        "halt_on_error=1:exitcode=86:suppressions={}",
                        suppressions.display()
                    ),
                )]
            }
        }
    }

    fn label(self) -> &'static str {
        match self {
            Sanitizer::None => "plain",
            Sanitizer::AddressUndefined => "asan",
            Sanitizer::Thread => "tsan",
        }
    }
}

/// How to compile one program.
#[derive(Debug, Clone)]
pub struct Build {
    /// `gcc` (C) or `g++` (C++).
    pub compiler: &'static str,
    /// Language standard, e.g. `c99` or `c++17`.
    pub std: &'static str,
    pub sanitizer: Sanitizer,
    /// Link `libaero.a` instead of `libaero.so`.
    pub static_link: bool,
    /// Only compile (`-c`), for header checks.
    pub compile_only: bool,
    pub extra_flags: Vec<String>,
}

impl Build {
    /// Strict C99: `-std=c99 -Wall -Wextra -Wpedantic -Werror`, linked to `libaero.so`.
    pub fn c99() -> Self {
        Build {
            compiler: "gcc",
            std: "c99",
            sanitizer: Sanitizer::None,
            static_link: false,
            compile_only: false,
            extra_flags: Vec::new(),
        }
    }

    /// Strict C++17 with g++.
    pub fn cxx17() -> Self {
        Build {
            compiler: "g++",
            std: "c++17",
            ..Build::c99()
        }
    }

    /// The same build with `sanitizer`.
    pub fn sanitized(mut self, sanitizer: Sanitizer) -> Self {
        self.sanitizer = sanitizer;
        self
    }

    /// Compiles `sources` into `dir/name` (an executable, or an object with `compile_only`)
    /// and returns its path; panics with the compiler's output on failure.
    pub fn compile(&self, sources: &[PathBuf], dir: &Path, name: &str) -> PathBuf {
        let output = dir.join(format!("{name}-{}", self.sanitizer.label()));
        let mut cmd = Command::new(self.compiler);
        cmd.arg(format!("-std={}", self.std))
            .args(["-Wall", "-Wextra", "-Wpedantic", "-Werror", "-g", "-O1"])
            .args(self.sanitizer.flags())
            .args(&self.extra_flags)
            .arg("-I")
            .arg(include_dir())
            .args(sources)
            .arg("-o")
            .arg(&output);
        if self.compile_only {
            cmd.arg("-c");
        } else {
            let lib = lib_dir();
            if self.static_link {
                cmd.arg(lib.join("libaero.a"))
                    .args(["-lpthread", "-ldl", "-lm"]);
            } else {
                cmd.arg("-L")
                    .arg(&lib)
                    .arg("-laero")
                    .arg(format!("-Wl,-rpath,{}", lib.display()))
                    .arg("-lpthread")
                    .arg("-lm");
            }
        }
        let out = cmd
            .output()
            .unwrap_or_else(|e| panic!("run {}: {e}", self.compiler));
        assert!(
            out.status.success(),
            "{} failed for {name}:\n{:?}\n{}{}",
            self.compiler,
            cmd,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        output
    }
}

/// How to run a program.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Runner {
    /// Directly (with the sanitizer options of its build, if any).
    Direct(Sanitizer),
    /// Under valgrind memcheck: any error or definite/indirect leak fails the run.
    Valgrind,
}

/// Runs `exe` with `args` in `cwd`, and panics with its output unless it exits with 0.
/// Returns the output (stdout is usually what the test checks).
pub fn run(exe: &Path, args: &[String], cwd: &Path, runner: Runner) -> Output {
    let mut cmd = match runner {
        Runner::Direct(sanitizer) => {
            let mut cmd = Command::new(exe);
            cmd.envs(sanitizer.env());
            cmd
        }
        Runner::Valgrind => {
            let mut cmd = Command::new("valgrind");
            cmd.args([
                "--quiet",
                "--error-exitcode=86",
                "--leak-check=full",
                "--show-leak-kinds=definite,indirect",
                "--errors-for-leak-kinds=definite,indirect",
            ])
            .arg(exe);
            cmd
        }
    };
    // cargo puts target/<profile> on LD_LIBRARY_PATH for tests, and a library there can be
    // older than the one built with this test binary; point the loader at the current one.
    cmd.args(args)
        .current_dir(cwd)
        .env("LD_LIBRARY_PATH", lib_dir());
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("run {}: {e}", exe.display()));
    assert!(
        out.status.success(),
        "{:?} ({runner:?}) exited with {}:\n--- stdout\n{}\n--- stderr\n{}",
        cmd,
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Standard output of a finished program as text.
pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Path of a C test program under `tests/common/c/`.
pub fn c_test_source(file: &str) -> PathBuf {
    repo_root().join("tests/common/c").join(file)
}

/// Width, height and RGB bytes of an 8-bit RGB PNG (the figures and heat maps aero writes).
pub fn read_rgb_png(path: &Path) -> (usize, usize, Vec<u8>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buf).unwrap();
    assert_eq!(frame.color_type, png::ColorType::Rgb);
    buf.truncate(frame.buffer_size());
    (frame.width as usize, frame.height as usize, buf)
}
