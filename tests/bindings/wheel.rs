//! The Python wheel as users get it: `make wheel-files` packs the library and the CLI built
//! with these tests into a manylinux wheel, which is installed into a fresh venv and used there
//! with no environment variables: `aero.evaluate`, `python -m aero`, the `aero` script and
//! `gymnasium.make("aero/Design-v0")`. Also: mypy --strict on the package.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::bindings as support;

/// Runs `cmd`, panicking with its output unless it succeeds; returns stdout.
fn checked(cmd: &mut Command) -> String {
    let out = support::run(cmd);
    assert!(out.status.success(), "{cmd:?} failed ({})", out.status);
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The test venv's Python with the packaging tools, or None (skip) when it lacks them.
fn dist_python() -> Option<PathBuf> {
    let Some(python) = support::python() else {
        support::missing("no test Python (run `make venv` or set AERO_PYTHON)");
        return None;
    };
    let modules = ["build", "auditwheel", "mypy"];
    if !support::python_has(&python, &modules) {
        support::missing(&format!(
            "{} lacks one of {modules:?} (make venv-dist)",
            python.display()
        ));
        return None;
    }
    Some(python)
}

/// Builds the wheel into `out` and returns its path.
fn build_wheel(python: &Path, work: &Path) -> PathBuf {
    let out = work.join("dist");
    checked(
        Command::new("make")
            .current_dir(support::repo())
            .args(["-s", "wheel-files"])
            .arg(format!("PY={}", python.display()))
            .arg(format!(
                "LIBSRC={}",
                support::library().parent().unwrap().display()
            ))
            .arg(format!(
                "BINSRC={}",
                Path::new(env!("CARGO_BIN_EXE_aero"))
                    .parent()
                    .unwrap()
                    .display()
            ))
            .arg(format!("WHEEL_WORK={}", work.join("build").display()))
            .arg(format!("WHEEL_OUT={}", out.display())),
    );
    let wheels: Vec<PathBuf> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "whl"))
        .collect();
    assert_eq!(
        wheels.len(),
        1,
        "expected one wheel in {}: {wheels:?}",
        out.display()
    );
    wheels.into_iter().next().unwrap()
}

/// A command in the fresh venv with an empty environment (only a system PATH).
fn bare(program: &Path) -> Command {
    let mut cmd = Command::new(program);
    cmd.env_clear().env("PATH", "/usr/bin:/bin");
    cmd
}

#[test]
fn wheel_installs_into_a_fresh_venv_and_runs_without_environment() {
    let Some(python) = dist_python() else { return };
    let work = support::scratch("wheel");
    let wheel = build_wheel(&python, &work);
    let name = wheel.file_name().unwrap().to_string_lossy().into_owned();
    let version = env!("CARGO_PKG_VERSION");
    assert!(
        name.starts_with(&format!("aero-{version}-py3-none-manylinux_"))
            && name.ends_with("_x86_64.whl"),
        "wheel name {name}"
    );

    let venv = work.join("venv");
    checked(Command::new(&python).args(["-m", "venv"]).arg(&venv));
    let venv_python = venv.join("bin/python");
    checked(
        Command::new(&venv_python)
            .args(["-m", "pip", "install", "--quiet"])
            .arg(format!("{}[gym]", wheel.display())),
    );

    let site = checked(bare(&venv_python).args([
        "-c",
        "import aero, os; m = aero.evaluate('f1', nx=32, particles=2000, threads=1); \
         print(os.path.dirname(aero.library_path())); print(m.drag_force > 0, aero.version())",
    ]));
    let mut lines = site.lines();
    let lib_dir = lines.next().unwrap();
    assert!(
        Path::new(lib_dir).starts_with(&venv),
        "library loaded from {lib_dir}, not from the venv"
    );
    assert_eq!(lines.next(), Some(format!("True {version}").as_str()));

    let cli = format!("aero {version}");
    let module = checked(bare(&venv_python).args(["-m", "aero", "--version"]));
    assert_eq!(module.trim(), cli);
    let script = checked(bare(&venv.join("bin/aero")).arg("--version"));
    assert_eq!(script.trim(), cli);
    // A bad flag reaches the CLI, whose exit code comes back.
    let bad = support::run(bare(&venv_python).args(["-m", "aero", "evaluate", "--particles", "x"]));
    assert_eq!(bad.status.code(), Some(2));

    let gym = checked(bare(&venv_python).args([
        "-c",
        "import gymnasium, aero.gym\n\
         env = gymnasium.make('aero/Design-v0', nx=32, time_horizon=2, tunnel=dict(particles=1000, threads=1))\n\
         obs, info = env.reset(seed=1)\n\
         obs, reward, terminated, truncated, info = env.step(env.action_space.sample())\n\
         print(sorted(k for k in ('drag_force', 'kinetic_energy', 'collision_count', 'original') if k in info))\n\
         print(info['drag_force'] > 0, info['original']['drag_force'] > 0)",
    ]));
    assert_eq!(
        gym.lines().collect::<Vec<_>>(),
        [
            "['collision_count', 'drag_force', 'kinetic_energy', 'original']",
            "True True"
        ]
    );
}

#[test]
fn python_package_is_mypy_strict_clean() {
    let Some(python) = dist_python() else { return };
    let package = support::repo().join("bindings/python");
    checked(Command::new(&python).current_dir(&package).args([
        "-m",
        "mypy",
        "--strict",
        "--no-incremental",
        "aero",
    ]));
}

#[test]
fn wheel_version_is_the_crate_version() {
    let pyproject =
        std::fs::read_to_string(support::repo().join("bindings/python/pyproject.toml")).unwrap();
    let line = format!("version = \"{}\"", env!("CARGO_PKG_VERSION"));
    assert!(
        pyproject.lines().any(|l| l == line),
        "pyproject.toml lacks {line}"
    );
}
