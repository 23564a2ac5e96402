//! Shared helpers of the binding tests: locating the built library, the venv's Python and
//! external tools, and the skip-or-fail rule for missing tools (`AERO_TEST_ALL=1` → fail).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub use super::repo_root as repo;

pub use super::test_all as require_all;

/// Reports a missing prerequisite: panics under `AERO_TEST_ALL=1`, else prints a skip line.
/// Returns so the caller can `return` (skip).
pub fn missing(what: &str) {
    if require_all() {
        panic!("AERO_TEST_ALL=1 and {what}");
    }
    eprintln!("SKIPPED: {what} (set AERO_TEST_ALL=1 to make this a failure)");
}

/// Directory holding the library built with this test binary's profile (`target/<profile>`):
/// the test executable lives in `target/<profile>/deps`.
pub fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps layout")
        .to_path_buf()
}

/// The cdylib built in the same cargo run as this test binary: cargo leaves it next to the
/// test executable in `target/<profile>/deps` (the copy in `target/<profile>` is only
/// refreshed by `cargo build`), so the bindings always test the current code.
pub fn library() -> PathBuf {
    let name = format!(
        "{}aero{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    let exe = std::env::current_exe().expect("test executable path");
    let lib = exe.parent().expect("test executable directory").join(&name);
    assert!(
        lib.is_file(),
        "{} is missing: cargo builds the cdylib together with the tests",
        lib.display()
    );
    lib
}

/// The Python interpreter of the test venv: `AERO_PYTHON`, else `.venv/bin/python`.
pub fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("AERO_PYTHON") {
        return Some(PathBuf::from(p));
    }
    let venv = repo().join(".venv/bin/python");
    venv.is_file().then_some(venv)
}

/// The Python of the Blender test venv (`make venv-blender`): `AERO_BLENDER_PYTHON`, else
/// `.venv-blender/bin/python`. Separate from the main venv because bpy 4.5 needs numpy < 2.
pub fn blender_python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("AERO_BLENDER_PYTHON") {
        return Some(PathBuf::from(p));
    }
    let venv = repo().join(".venv-blender/bin/python");
    venv.is_file().then_some(venv)
}

/// True when `python -c "import MODULE"` succeeds for every module.
pub fn python_has(python: &Path, modules: &[&str]) -> bool {
    let code = modules
        .iter()
        .map(|m| format!("import {m}"))
        .collect::<Vec<_>>()
        .join("; ");
    Command::new(python)
        .args(["-c", &code])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// True when `tool` runs (`tool --version` or similar exits at all).
pub fn tool_runs(tool: &str, arg: &str) -> bool {
    Command::new(tool).arg(arg).output().is_ok()
}

/// Scratch directory for one test under `target/<profile>/bindings-tests/NAME`, emptied first.
pub fn scratch(name: &str) -> PathBuf {
    let dir = profile_dir().join("bindings-tests").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// Runs a command, echoes its output (visible with --nocapture / on failure) and returns it.
pub fn run(cmd: &mut Command) -> Output {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    print!("{}", String::from_utf8_lossy(&out.stdout));
    eprint!("{}", String::from_utf8_lossy(&out.stderr));
    out
}

/// Names of the functions declared in `include/aero.h`, in header order.
pub fn header_functions() -> Vec<String> {
    let text = std::fs::read_to_string(repo().join("include/aero.h")).expect("include/aero.h");
    let mut names = Vec::new();
    let mut in_comment = false;
    for line in text.lines() {
        let mut code = line.trim().to_string();
        if in_comment {
            match code.find("*/") {
                Some(k) => {
                    code = code[k + 2..].to_string();
                    in_comment = false;
                }
                None => continue,
            }
        }
        if let Some(k) = code.find("/*") {
            if !code[k..].contains("*/") {
                in_comment = true;
            }
            code.truncate(k);
        }
        if code.starts_with('#') || code.starts_with("typedef") || code.starts_with("//") {
            continue;
        }
        if let Some(open) = code.find('(') {
            let head = &code[..open];
            if let Some(name) = head
                .split(|c: char| !(c.is_alphanumeric() || c == '_'))
                .next_back()
            {
                if name.starts_with("aero_") && !names.iter().any(|n| n == name) {
                    names.push(name.to_string());
                }
            }
        }
    }
    names
}

/// The ONNX Runtime library of the venv (for the policy tests), if any.
pub fn ort_library(python: &Path) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH") {
        return Some(PathBuf::from(p));
    }
    let out = Command::new(python)
        .arg(repo().join("tests/ort_path.py"))
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()))
}
