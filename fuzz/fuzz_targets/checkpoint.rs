//! Trainer checkpoints of a small design run, restored into a trainer of that run.
#![no_main]
use std::sync::Mutex;

use aero::design::{design_trainer, DesignConfig, DesignTrainer, Method, RunSpec};
use libfuzzer_sys::fuzz_target;

/// The configuration of the seed corpus (`fuzz/corpus/checkpoint`).
const CONFIG: &str = "[env]\ngrid_x = 4\ngrid_y = 2\ntime_horizon = 8\n\
    [tunnel]\nparticles = 64\nbursts = 1\n[heldout]\nseeds = 2\nbursts = 1\n[ppo]\nenvs = 2\n\
    [ppo.trainer]\nbatch_size = 32\nbuffer_size = 64\nhidden_units = 16\ntime_horizon = 8\n\
    max_steps = 1536\n";

static TRAINER: Mutex<Option<DesignTrainer>> = Mutex::new(None);

fuzz_target!(|data: &[u8]| {
    let mut slot = TRAINER.lock().unwrap_or_else(|p| p.into_inner());
    let trainer = slot.get_or_insert_with(|| {
        let model = aero::model::VoxelModel::preset("f1", 24).unwrap();
        let config = DesignConfig::from_toml_str(CONFIG).unwrap();
        let spec = RunSpec::new(Method::Ppo, 1536, 1, config);
        design_trainer(&model, &spec, &spec.config.ppo).unwrap()
    });
    let _ = trainer.load_checkpoint_bytes(std::path::Path::new("fuzz.ckpt"), data.to_vec());
});
