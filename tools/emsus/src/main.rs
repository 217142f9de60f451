//! The `emsus` binary: parses the command line and hands over to [`cli::run`]. Everything it runs
//! lives in the library crates below it (`emsus-run`, `emsus-supervisor`, `emsus-studies`); this
//! crate only defines the command line, resolves it into plans and maps results to exit codes.

use std::process::ExitCode;

use clap::Parser as _;

mod cli;

fn main() -> ExitCode {
    let args = cli::Args::parse();
    cli::run(args)
}
