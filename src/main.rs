//! The `aero` command line. It is its own crate on top of libaero, so the library that hosts
//! load carries none of its dependencies (clap, indicatif, ctrlc).

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
