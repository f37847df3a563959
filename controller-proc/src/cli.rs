//! The command line of `controller-proc`.

use link::{Clock, Wait};
use std::path::PathBuf;
use std::time::Duration;

use crate::stall::Stall;

/// `controller-proc`: the controller of a pendulum-hil run.
///
/// Opens the run's services, publishes Ready once the plant's measurement publisher is up,
/// answers every measurement with a ForceCommand and a Telemetry, and stops on the plant's
/// Stop, when the plant is gone, or on SIGINT/SIGTERM.
/// Exit codes: 0 done or interrupted, 1 run-time failure, 2 bad input.
#[derive(Debug, Clone, clap::Parser)]
#[command(name = "controller-proc", version)]
pub struct Args {
    /// Service prefix of the run (ASCII letters, digits and -_/.).
    #[arg(long)]
    pub prefix: String,
    /// Scenario TOML file (controller, gains, faults, seed).
    #[arg(long, value_name = "FILE")]
    pub scenario: PathBuf,
    /// Clock mode (must match the plant's).
    #[arg(long, value_enum, default_value_t = Clock::Realtime)]
    pub clock: Clock,
    /// How to wait for measurements (spin, event, or spin ~50 us then block).
    #[arg(long, value_enum, default_value_t = Wait::Event)]
    pub wait: Wait,
    /// Real time with --wait event: wake on the clock just before each measurement is due and
    /// look for it for at most 150 us, instead of waking on the plant's notification.
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set)]
    pub anticipate: bool,
    /// Fault injection: stall on the measurement with this sequence number (overrides the
    /// scenario's `faults.stall`).
    #[arg(long, value_name = "SEQ")]
    pub stall_at: Option<u64>,
    /// Length of the stall [ticks]: lockstep flags the answers to SEQ..SEQ+N-1 MISSED, real
    /// time sleeps N periods before answering SEQ.
    #[arg(long, value_name = "N", requires = "stall_at", value_parser = clap::value_parser!(u64).range(1..))]
    pub stall_ticks: Option<u64>,
    /// Real-time settings (SCHED_FIFO, mlockall, CPU pinning), applied when permitted.
    #[command(flatten)]
    pub rt: runtime::RtArgs,
    /// The supervising monitor (`--parent-pid`).
    #[command(flatten)]
    pub parent: runtime::ParentArgs,
    /// Write the run's statistics as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub stats_out: Option<PathBuf>,
    /// Longest wait for the plant's measurement publisher (e.g. 10s, 500ms).
    #[arg(long, value_name = "DURATION", default_value = "10s", value_parser = humantime::parse_duration)]
    pub startup_timeout: Duration,
    /// Lockstep: longest wait for a full subscriber of the command or telemetry link.
    #[arg(long, value_name = "DURATION", default_value = "10s", value_parser = humantime::parse_duration)]
    pub peer_timeout: Duration,
}

impl Args {
    /// The stall the flags inject, if any (`--stall-ticks` defaults to 1); the scenario's
    /// `faults.stall` applies when there is none.
    pub fn stall(&self) -> Option<Stall> {
        self.stall_at.map(|at_seq| Stall {
            at_seq,
            ticks: self.stall_ticks.unwrap_or(1),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{CommandFactory, Parser};

    #[test]
    fn the_command_line_is_consistent() {
        Args::command().debug_assert();
    }

    #[test]
    fn defaults_and_stall() {
        let base = ["controller-proc", "--prefix", "p", "--scenario", "s.toml"];
        let a = Args::try_parse_from(base).unwrap();
        assert_eq!((a.clock, a.wait), (Clock::Realtime, Wait::Event));
        assert_eq!(a.stall(), None);
        let a = Args::try_parse_from(base.iter().copied().chain(["--stall-at", "100"])).unwrap();
        assert_eq!(
            a.stall(),
            Some(Stall {
                at_seq: 100,
                ticks: 1
            })
        );
        let a = Args::try_parse_from(base.iter().copied().chain([
            "--stall-at",
            "100",
            "--stall-ticks",
            "5",
        ]))
        .unwrap();
        assert_eq!(
            a.stall(),
            Some(Stall {
                at_seq: 100,
                ticks: 5
            })
        );
        assert!(Args::try_parse_from(base.iter().copied().chain(["--stall-ticks", "5"])).is_err());
        assert!(
            Args::try_parse_from(base.iter().copied().chain([
                "--stall-at",
                "1",
                "--stall-ticks",
                "0"
            ]))
            .is_err()
        );
    }
}
