//! STL meshes (ASCII and binary): loading, then voxelising what loads at a small resolution.
#![no_main]
use libfuzzer_sys::fuzz_target;
include!("common.rs");

fuzz_target!(|data: &[u8]| {
    with_file(data, "stl", |path| {
        if let Ok(mesh) = aero::model::mesh::load_mesh(path) {
            let options = aero::model::mesh::MeshOptions {
                nx: 16,
                ..Default::default()
            };
            let _ = aero::model::mesh::voxelize(&mesh, &options);
        }
    });
});
