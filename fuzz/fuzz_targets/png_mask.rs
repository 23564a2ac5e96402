//! Editable-mask PNGs (any colour type) for a 64 x 24 car.
#![no_main]
use libfuzzer_sys::fuzz_target;
include!("common.rs");

fuzz_target!(|data: &[u8]| {
    with_file(data, "png", |path| {
        let _ = aero::model::heightmap::load_mask_png(path, 64, 24);
    });
});
