//! The `collide` binary: argument parsing and dispatch only; the libraries do the work.

fn main() -> std::process::ExitCode {
    collide::cli::main()
}
