//! Policies saved as safetensors: load, and act once with what loads.
#![no_main]
use libfuzzer_sys::fuzz_target;
include!("common.rs");

fuzz_target!(|data: &[u8]| {
    with_file(data, "safetensors", |path| {
        if let Ok(policy) = aero::rl::Policy::load(path) {
            let obs = vec![0.5f32; policy.observation_size];
            let mut action = vec![0.0f32; policy.action_space.len()];
            let _ = policy.act_deterministic(&obs, &mut action);
        }
    });
});
