//! The `refshade` binary: parse the arguments, run, print the error chain, exit 0/1/2.

fn main() -> std::process::ExitCode {
    refshade::cli::main()
}
