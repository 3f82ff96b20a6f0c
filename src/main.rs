//! The `rcdpr` binary: parse the command line, run it, map errors to exit codes.

fn main() -> std::process::ExitCode {
    rcdpr::cli::main()
}
