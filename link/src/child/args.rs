//! The options every child of a run takes ([`ChildArgs`]), defined once: each child flattens
//! them into its command line, and the monitor, which starts the children, builds the same
//! type and turns it into that command line ([`ChildArgs::to_args`]), so the two cannot drift.

use crate::{Clock, ServiceNames};
use anyhow::{Context, Result};
use common::scenario::Scenario;
use runtime::{ParentArgs, RtArgs};
use std::path::PathBuf;
use std::time::Duration;

/// The longest wait for the peers at start, and for one peer in lockstep, unless told: the
/// links take up to about 130 ms to come up on the project's VM, and a loaded machine can hold
/// a process off for 100 ms more; 10 s is ample and still ends a run whose peer never came.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(10);

/// The options of `plant-proc` and `controller-proc` that are the run's, not the child's.
#[derive(Debug, Clone, PartialEq, Eq, clap::Args)]
pub struct ChildArgs {
    /// Service prefix of the run (ASCII letters, digits and -_/.).
    #[arg(long)]
    pub prefix: String,
    /// Scenario TOML file: the single source of duration, rate, controller, gains, faults,
    /// safety limits and seed.
    #[arg(long, value_name = "FILE")]
    pub scenario: PathBuf,
    /// Clock mode (the plant's and the controller's must match).
    #[arg(long, value_enum, default_value_t = Clock::Realtime)]
    pub clock: Clock,
    /// Longest wait for the run's peers at start (e.g. 10s, 500ms).
    #[arg(long, value_name = "DURATION", default_value = "10s", value_parser = humantime::parse_duration)]
    pub startup_timeout: Duration,
    /// Lockstep: longest wait for one peer's sample, or for a full subscriber, before giving up.
    #[arg(long, value_name = "DURATION", default_value = "10s", value_parser = humantime::parse_duration)]
    pub peer_timeout: Duration,
    /// Write the run's statistics as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub stats_out: Option<PathBuf>,
    /// Real-time settings (SCHED_FIFO, mlockall, CPU pinning), applied when permitted.
    #[command(flatten)]
    pub rt: RtArgs,
    /// The supervising monitor (`--parent-pid`).
    #[command(flatten)]
    pub parent: ParentArgs,
}

impl ChildArgs {
    /// The options of a run on `prefix` with `scenario`, the rest at their defaults.
    pub fn new(prefix: impl Into<String>, scenario: impl Into<PathBuf>, clock: Clock) -> Self {
        Self {
            prefix: prefix.into(),
            scenario: scenario.into(),
            clock,
            startup_timeout: DEFAULT_TIMEOUT,
            peer_timeout: DEFAULT_TIMEOUT,
            stats_out: None,
            rt: RtArgs::default(),
            parent: ParentArgs::default(),
        }
    }

    /// These options as a command line, as a child parses them back.
    pub fn to_args(&self) -> Vec<String> {
        let duration = |d: Duration| humantime::format_duration(d).to_string();
        let mut args = vec![
            "--prefix".to_owned(),
            self.prefix.clone(),
            "--scenario".to_owned(),
            self.scenario.display().to_string(),
            "--clock".to_owned(),
            self.clock.name().to_owned(),
            "--startup-timeout".to_owned(),
            duration(self.startup_timeout),
            "--peer-timeout".to_owned(),
            duration(self.peer_timeout),
        ];
        if let Some(p) = &self.stats_out {
            args.extend(["--stats-out".to_owned(), p.display().to_string()]);
        }
        args.extend(self.rt.to_args());
        args.extend(self.parent.to_args());
        args
    }

    /// The run's scenario, loaded and checked, and its service names (the prefix checked).
    /// A failure is bad input.
    pub fn inputs(&self) -> Result<Inputs> {
        Ok(Inputs {
            scenario: runtime::load_scenario(&self.scenario)?,
            names: ServiceNames::new(&self.prefix).context("--prefix")?,
        })
    }
}

/// The validated inputs of a child's run. Failing to build them is a usage error (exit code 2).
#[derive(Debug, Clone)]
pub struct Inputs {
    /// The scenario.
    pub scenario: Scenario,
    /// The run's service names.
    pub names: ServiceNames,
}

/// Poll interval while a child waits for its peers at start: short, since the plant's first
/// tick waits for them (a look at the events or the links costs a few microseconds).
pub const STARTUP_POLL: Duration = Duration::from_micros(100);

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Child {
        #[command(flatten)]
        run: ChildArgs,
    }

    #[test]
    fn the_command_line_parses_back_to_the_same_options() {
        let mut a = ChildArgs::new("run-7/x", "/tmp/a dir/scenario.toml", Clock::Lockstep);
        a.startup_timeout = Duration::from_millis(1500);
        a.peer_timeout = Duration::from_secs(90);
        a.stats_out = Some("/tmp/plant.json".into());
        a.rt = RtArgs {
            rt_fifo: Some(80),
            mlockall: true,
            cpus: vec![1, 3],
        };
        a.parent = ParentArgs {
            parent_pid: Some(4242),
        };
        let args = std::iter::once("child".to_owned()).chain(a.to_args());
        assert_eq!(Child::try_parse_from(args).unwrap().run, a);
        let b = ChildArgs::new("p", "s.toml", Clock::Realtime);
        let args = std::iter::once("child".to_owned()).chain(b.to_args());
        assert_eq!(Child::try_parse_from(args).unwrap().run, b);
    }
}
