//! TOML configuration: design configs (`aero train --config`) and tunnel definitions.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = aero::design::DesignConfig::from_toml_str(text);
    if let Ok(def) = toml::from_str::<aero::tunnel::TunnelDef>(text) {
        let _ = def.validate();
    }
});
