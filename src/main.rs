//! The `hemibake` command line: a thin layer that maps errors to exit codes
//! (0 success, 2 bad arguments, 3 invalid scene, 1 anything else).

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    cli::init_tracing(&args);
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hemibake: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
