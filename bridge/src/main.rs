//! `bridge`: a run's links across two hosts over zenoh (see the library's docs).

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(
    name = "bridge",
    version,
    about = "A HIL run across two hosts: the rig box serves runs, the monitor's host attaches to one."
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// On the rig box: take run requests, start the plant and the controller, mirror their
    /// links to the monitor's host.
    Serve(bridge::serve::ServeArgs),
    /// On the monitor's host (started by `monitor run --remote`): ask the rig box for a run and
    /// mirror its links into this host.
    Attach(bridge::attach::AttachArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let parent = match &cli.cmd {
        Cmd::Attach(a) => a.parent.parent_pid,
        Cmd::Serve(_) => None,
    };
    let shutdown = match runtime::Shutdown::install_with_parent(parent) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("bridge: error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let result = match &cli.cmd {
        Cmd::Serve(a) => bridge::serve::serve(a, &shutdown),
        Cmd::Attach(a) => bridge::attach::attach(a, &shutdown),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!(
                "bridge: error: {}",
                common::text::printable(&format!("{e:#}"))
            );
            if e.downcast_ref::<bridge::BadInput>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}
