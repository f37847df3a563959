//! `plant-proc`: the plant of a pendulum-hil run (see the library docs and `--help`).
//!
//! Exit codes: 0 done or interrupted, 1 run-time failure, 2 bad input.

use clap::Parser;
use plant_proc::cli::Args;
use plant_proc::{Inputs, run};
use runtime::Shutdown;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = Args::parse();
    let inputs = match Inputs::from_args(&args) {
        Ok(i) => i,
        Err(e) => {
            eprintln!(
                "plant-proc: error: {}",
                common::text::printable(&format!("{e:#}"))
            );
            return ExitCode::from(2);
        }
    };
    let result = Shutdown::install_with_parent(args.parent.parent_pid)
        .map_err(anyhow::Error::from)
        .and_then(|shutdown| run(&args, &inputs, &shutdown));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!(
                "plant-proc: error: {}",
                common::text::printable(&format!("{e:#}"))
            );
            ExitCode::FAILURE
        }
    }
}
