//! The command line of `controller-proc`.

use link::Wait;
use link::child::ChildArgs;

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
    /// The options of the run, shared with the plant (`link::child::ChildArgs`).
    #[command(flatten)]
    pub run: ChildArgs,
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
}

impl Args {
    /// The controller of the run `run`, everything else at its default.
    pub fn new(run: ChildArgs) -> Self {
        Self {
            run,
            wait: Wait::Event,
            anticipate: true,
            stall_at: None,
            stall_ticks: None,
        }
    }

    /// These options as a command line, as `controller-proc` parses them back (the monitor
    /// starts it with them).
    pub fn to_args(&self) -> Vec<String> {
        let mut args = self.run.to_args();
        args.extend([
            "--wait".to_owned(),
            self.wait.name().to_owned(),
            "--anticipate".to_owned(),
            self.anticipate.to_string(),
        ]);
        if let Some(at) = self.stall_at {
            args.extend(["--stall-at".to_owned(), at.to_string()]);
        }
        if let Some(n) = self.stall_ticks {
            args.extend(["--stall-ticks".to_owned(), n.to_string()]);
        }
        args
    }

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
    use link::Clock;

    #[test]
    fn the_command_line_is_consistent() {
        Args::command().debug_assert();
    }

    #[test]
    fn defaults_and_stall() {
        let base = ["controller-proc", "--prefix", "p", "--scenario", "s.toml"];
        let a = Args::try_parse_from(base).unwrap();
        assert_eq!((a.run.clock, a.wait), (Clock::Realtime, Wait::Event));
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

    #[test]
    fn the_command_line_the_monitor_builds_parses_back() {
        let mut a = Args::new(ChildArgs::new("p", "s.toml", Clock::Lockstep));
        a.wait = Wait::Hybrid;
        a.anticipate = false;
        a.stall_at = Some(300);
        a.stall_ticks = Some(20);
        for a in [a, Args::new(ChildArgs::new("q", "t.toml", Clock::Realtime))] {
            let args = std::iter::once("controller-proc".to_owned()).chain(a.to_args());
            let b = Args::try_parse_from(args).unwrap();
            assert_eq!(b.to_args(), a.to_args());
        }
    }
}
