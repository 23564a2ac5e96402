//! PNG height maps: any bytes give a model or an error, never a crash or a huge allocation.
#![no_main]
use libfuzzer_sys::fuzz_target;
include!("common.rs");

fuzz_target!(|data: &[u8]| {
    with_file(data, "png", |path| {
        let _ = aero::model::heightmap::load_png(path, None, None);
        let _ = aero::model::heightmap::load_png(path, Some(0.02), Some(0.01));
    });
});
