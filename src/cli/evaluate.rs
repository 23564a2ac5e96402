//! Placeholder until this subcommand is built.

use super::{CliError, CliResult};

#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_args: Args) -> CliResult {
    Err(CliError::from(crate::Error::Unsupported(
        "this command is not built yet".into(),
    )))
}
