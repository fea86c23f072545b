//! The `sumie` command: parse the arguments, run, and turn an error into a message and an exit code.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = sumie::cli::Cli::parse();
    match sumie::runtime::run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("sumie: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
