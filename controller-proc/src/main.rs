//! `controller-proc`: the controller of a pendulum-hil run (see the library docs and `--help`).
//!
//! Exit codes: 0 done or interrupted, 1 run-time failure, 2 bad input.

use controller_proc::cli::Args;
use controller_proc::{inputs, run};
use std::process::ExitCode;

fn main() -> ExitCode {
    runtime::child_main("controller-proc", |a: &Args| a.run.parent, inputs, run)
}
