//! The command-line interface. Every command prints JSON on stdout, for people and scripts;
//! errors go to stderr with a non-zero exit status.

mod bench;
mod eos;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(name = "collide", version, about = "SPH impact simulations for N-body collision records")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Pressure, sound speed and region of a material's equation of state at (ρ, u).
    Eos(eos::EosArgs),
    /// Runs a basalt sphere with full solid physics and prints the solver's speed.
    Bench(bench::BenchArgs),
}

/// Parses the command line, runs the command, prints its JSON.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Eos(args) => eos::run(&args),
        Command::Bench(args) => bench::run(&args),
    };
    match result {
        Ok(json) => {
            println!("{}", serde_json::to_string_pretty(&json).expect("JSON values always serialise"));
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
