//! Runs the Python bindings' pytest suite (`bindings/python/tests`) against the library built
//! with these tests. Needs the test venv (`make venv`: numpy, pytest, onnxruntime, gymnasium).

use std::process::Command;

use crate::common::bindings as support;

#[test]
fn python_bindings_pytest_suite() {
    let Some(python) = support::python() else {
        return support::missing("no test Python (run `make venv` or set AERO_PYTHON)");
    };
    let modules = ["numpy", "pytest", "onnxruntime", "gymnasium"];
    if !support::python_has(&python, &modules) {
        return support::missing(&format!(
            "{} lacks one of {modules:?} (make venv)",
            python.display()
        ));
    }
    let lib = support::library();
    let root = support::repo();
    let mut cmd = Command::new(&python);
    cmd.current_dir(root.join("bindings/python"))
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"])
        .env("AERO_LIBRARY", &lib)
        .env("AERO_HEADER", root.join("include/aero.h"))
        .env("AERO_TEST_SCRATCH", support::scratch("python"));
    if let Some(ort) = support::ort_library(&python) {
        cmd.env("ORT_DYLIB_PATH", ort);
    }
    let out = support::run(&mut cmd);
    assert!(
        out.status.success(),
        "pytest failed ({}); output above",
        out.status
    );
}
