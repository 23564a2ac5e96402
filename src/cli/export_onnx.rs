//! `aero export-onnx POLICY.safetensors OUT.onnx`: convert a saved policy to ONNX with the
//! Unity ML-Agents model interface (version 3).

use std::path::PathBuf;

use super::{print_json, CliResult};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Policy saved by training (`.safetensors`).
    pub policy: PathBuf,
    /// ONNX model to write.
    pub output: PathBuf,
}

/// What was written, printed as one line of JSON.
#[derive(serde::Serialize)]
struct Summary<'a> {
    output: &'a std::path::Path,
    observation_size: usize,
    action_space: &'a aero::rl::ActionSpace,
    bytes: u64,
}

pub fn run(args: Args) -> CliResult {
    aero::safe_file::check_distinct(&args.output, &[&args.policy])?;
    let policy = aero::rl::Policy::load(&args.policy)?;
    aero::onnx::write_policy_onnx(&policy, &args.output)?;
    let bytes = std::fs::metadata(&args.output)
        .map_err(|e| aero::Error::io(&args.output, e))?
        .len();
    print_json(&Summary {
        output: &args.output,
        observation_size: policy.observation_size,
        action_space: &policy.action_space,
        bytes,
    })
}
