//! `aero_model_load` and `aero_model_from_mesh` from C (`tests/common/c/model_files.c`): a
//! preset saved as PNG loads back identical, saved as OBJ it voxelises back to the same size
//! and height, and an in-memory box voxelises to its height. Also under ASan+UBSan.

use crate::common;

use aero::model::{heightmap, obj, VoxelModel};
use common::{c_test_source, have_tools, run, scratch_dir, stdout, Build, Runner, Sanitizer};

fn check(test: &str, sanitizer: Sanitizer) {
    if !have_tools(test, &["gcc"]) {
        return;
    }
    let dir = scratch_dir(test);
    let car = VoxelModel::preset("duesen-bayern", 40).unwrap();
    heightmap::save_png(&car, &dir.join("car.png")).unwrap();
    obj::save_obj_with(&car, &dir.join("car.obj"), obj::ObjUp::Z).unwrap();
    let exe = Build::c99().sanitized(sanitizer).compile(
        &[c_test_source("model_files.c")],
        &dir,
        "model_files",
    );
    let args: Vec<String> = ["car.png", "car.obj", "duesen-bayern", "40"]
        .iter()
        .map(|a| a.to_string())
        .collect();
    let out = run(&exe, &args, &dir, Runner::Direct(sanitizer));
    assert!(
        stdout(&out).contains("model files: 0 failures"),
        "{}",
        stdout(&out)
    );
}

#[test]
fn models_load_from_png_obj_and_memory() {
    check("model_files", Sanitizer::None);
}

#[test]
fn models_load_cleanly_under_asan() {
    check("model_files_asan", Sanitizer::AddressUndefined);
}
