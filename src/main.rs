//! The `hemibake` command line: a thin layer that maps errors to exit codes
//! (0 success, 2 bad arguments, 3 invalid scene, 1 anything else).

mod cli;

use std::process::ExitCode;

use clap::Parser;

/// Counts heap bytes, so that jobs report their measured peak memory (`hemibake::meter`).
#[global_allocator]
static ALLOC: hemibake::meter::CountingAlloc = hemibake::meter::CountingAlloc;

fn main() -> ExitCode {
    ALLOC.install();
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
