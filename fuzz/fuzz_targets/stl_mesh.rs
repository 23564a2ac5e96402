//! STL meshes (ASCII and binary): loading, then voxelising what loads on a grid of at most 16 × 16 columns.
#![no_main]
use libfuzzer_sys::fuzz_target;
include!("common.rs");
include!("small_grid.rs");

fuzz_target!(|data: &[u8]| {
    with_file(data, "stl", |path| {
        if let Ok(mesh) = aero::model::mesh::load_mesh(path) {
            let _ = aero::model::mesh::voxelize(&mesh, &small_grid(&mesh));
        }
    });
});
