//! The `emsus` binary: parses the command line and hands over to [`emsus::cli::run`].

use std::process::ExitCode;

use clap::Parser as _;

fn main() -> ExitCode {
    let args = emsus::cli::Args::parse();
    emsus::cli::run(args)
}
