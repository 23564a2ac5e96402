fn main() -> std::process::ExitCode {
    aero::cli::main()
}
