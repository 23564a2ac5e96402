//! Runs the Blender add-on's headless test (`bindings/blender/tests/run_tests.py`) in real
//! Blender — `bpy` 4.5 from PyPI in its own venv (`make venv-blender`) — against the library
//! built with these tests. The car mesh is a preset written as OBJ by the library itself.

use std::process::Command;

use crate::common::bindings as support;

#[test]
fn blender_addon_operators_in_real_blender() {
    let Some(python) = support::blender_python() else {
        return support::missing(
            "no Blender test venv (run `make venv-blender` or set AERO_BLENDER_PYTHON)",
        );
    };
    if !support::python_has(&python, &["bpy", "numpy", "onnxruntime"]) {
        return support::missing(&format!(
            "{} cannot import bpy (run `make venv-blender`)",
            python.display()
        ));
    }
    let scratch = support::scratch("blender");
    let car_obj = scratch.join("f1.obj");
    let car = aero::model::VoxelModel::preset("f1", 48).expect("f1 preset");
    aero::model::obj::save_obj(&car, &car_obj).expect("write the preset as OBJ");

    let root = support::repo();
    let mut cmd = Command::new(&python);
    cmd.arg(root.join("bindings/blender/tests/run_tests.py"))
        .arg("--scratch")
        .arg(&scratch)
        .arg("--car-obj")
        .arg(&car_obj)
        // Keep Blender's user profile (extensions, preferences) inside the scratch directory.
        .env("BLENDER_USER_RESOURCES", scratch.join("profile"))
        .env("AERO_LIBRARY", support::library())
        .env(
            "AERO_HEADER_FUNCTIONS",
            support::header_functions().join(","),
        );
    if let Some(ort) = support::ort_library(&python) {
        cmd.env("ORT_DYLIB_PATH", ort);
    }
    let out = support::run(&mut cmd);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "Blender add-on test failed ({})",
        out.status
    );
    let closing = text.lines().last().unwrap_or_default();
    assert!(
        closing.ends_with(" passed, 0 failed"),
        "unexpected closing line {closing:?}"
    );
}

/// The extension zip as users get it: `make wheel-files` and `make blender-extension` (Blender's
/// own `extension build --split-platforms`) with the library built with these tests, installed
/// into bpy with a scratch profile and nothing else in the environment (no AERO_LIBRARY, no
/// PYTHONPATH); Voxelise and Run Tunnel then run on what the zip brought.
#[test]
fn blender_extension_zip_installs_and_runs() {
    let Some(blender_python) = support::blender_python() else {
        return support::missing(
            "no Blender test venv (run `make venv-blender` or set AERO_BLENDER_PYTHON)",
        );
    };
    let Some(python) = support::python() else {
        return support::missing("no test Python (run `make venv` or set AERO_PYTHON)");
    };
    if !support::python_has(&blender_python, &["bpy"])
        || !support::python_has(&python, &["build", "auditwheel"])
    {
        return support::missing(
            "bpy or the packaging tools are missing (make venv-blender venv-dist)",
        );
    }
    let scratch = support::scratch("blender-zip");
    let root = support::repo();
    let make = |args: &[String]| {
        let out = support::run(Command::new("make").current_dir(&root).arg("-s").args(args));
        assert!(out.status.success(), "make {args:?} failed");
    };
    let wheels = scratch.join("wheels");
    make(&[
        "wheel-files".into(),
        format!("PY={}", python.display()),
        format!("LIBSRC={}", support::library().parent().unwrap().display()),
        format!(
            "BINSRC={}",
            std::path::Path::new(env!("CARGO_BIN_EXE_aero"))
                .parent()
                .unwrap()
                .display()
        ),
        format!("WHEEL_WORK={}", scratch.join("wheel-build").display()),
        format!("WHEEL_OUT={}", wheels.display()),
    ]);
    let wheel = std::fs::read_dir(&wheels)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let zips = scratch.join("zips");
    make(&[
        "blender-extension".into(),
        format!("BLENDER_PY={}", blender_python.display()),
        format!("BLENDER_WHEELS={}", wheel.display()),
        format!("BLENDER_OUT={}", zips.display()),
    ]);
    let zip = zips.join(format!(
        "aero_tunnel-{}-linux_x64.zip",
        env!("CARGO_PKG_VERSION")
    ));
    assert!(zip.is_file(), "{} not built", zip.display());

    let car_obj = scratch.join("f1.obj");
    let car = aero::model::VoxelModel::preset("f1", 48).expect("f1 preset");
    aero::model::obj::save_obj(&car, &car_obj).expect("write the preset as OBJ");
    let mut cmd = Command::new(&blender_python);
    cmd.arg(root.join("bindings/blender/tests/run_tests.py"))
        .arg("--scratch")
        .arg(&scratch)
        .arg("--car-obj")
        .arg(&car_obj)
        .arg("--zip")
        .arg(&zip)
        .env_clear()
        .env("PATH", "/usr/bin:/bin")
        .env("HOME", &scratch)
        // The scratch profile: where Blender installs the extension and its wheel.
        .env("BLENDER_USER_RESOURCES", scratch.join("profile"));
    let out = support::run(&mut cmd);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "Blender zip test failed ({})",
        out.status
    );
    assert!(
        text.contains("ok   aero comes from the extension's wheel")
            && text.contains("ok   run tunnel on the car"),
        "the zip's checks did not run:\n{text}"
    );
    // Blender's own messages can follow the closing line (its C stdout is flushed at exit).
    let closing = text
        .lines()
        .rfind(|l| l.ends_with(" failed") && l.contains(" passed, "));
    assert!(
        closing.is_some_and(|l| l.ends_with(" passed, 0 failed")),
        "unexpected closing line {closing:?}"
    );
}
