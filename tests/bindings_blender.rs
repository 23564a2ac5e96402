//! Runs the Blender add-on's headless test (`bindings/blender/tests/run_tests.py`) in real
//! Blender — `bpy` 4.5 from PyPI in its own venv (`make venv-blender`) — against the library
//! built with these tests. The car mesh is a preset written as OBJ by the library itself.

mod bindings_support;

use std::process::Command;

use bindings_support as support;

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
