//! `plant-proc`: the plant of a pendulum-hil run (see the library docs and `--help`).
//!
//! Exit codes: 0 done or interrupted, 1 run-time failure, 2 bad input.

use plant_proc::cli::Args;
use plant_proc::{inputs, run};
use std::process::ExitCode;

fn main() -> ExitCode {
    runtime::child_main("plant-proc", |a: &Args| a.run.parent, inputs, run)
}
