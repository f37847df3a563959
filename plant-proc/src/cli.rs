//! The command line of `plant-proc`.

use link::{Clock, Wait};
use rig::RigSpec;
use std::path::PathBuf;
use std::time::Duration;

/// `plant-proc`: the plant of a pendulum-hil run.
///
/// Opens the run's services, waits for the controller's Ready (and the monitor's with
/// --expect-monitor), publishes Start, runs the scenario tick by tick under the safety
/// supervisor and publishes Stop. Exit codes: 0 done or interrupted, 1 run-time failure, 2 bad
/// input.
#[derive(Debug, Clone, clap::Parser)]
#[command(name = "plant-proc", version)]
// Independent command-line switches, one bool each.
#[allow(clippy::struct_excessive_bools)]
pub struct Args {
    /// Service prefix of the run (ASCII letters, digits and -_/.).
    #[arg(long)]
    pub prefix: String,
    /// Scenario TOML file; the single source of duration, rate, faults, safety limits and seed.
    #[arg(long, value_name = "FILE")]
    pub scenario: PathBuf,
    /// Clock mode.
    #[arg(long, value_enum, default_value_t = Clock::Realtime)]
    pub clock: Clock,
    /// The rig: `sim` (the simulated cart-pole) or `udp://HOST:PORT[?reply_us=N&lost_after=N&patience_ms=N]`
    /// (a rig's microcontroller, or rig-emulator; see docs/rig-contract.md).
    #[arg(long, value_name = "RIG", default_value = "sim", value_parser = clap::value_parser!(RigSpec))]
    pub rig: RigSpec,
    /// Lockstep: how to wait for each command (spin, event, or spin ~50 us then block).
    #[arg(long, value_enum, default_value_t = Wait::Hybrid)]
    pub wait: Wait,
    /// Lockstep: notify `measurement.ready` after each measurement (needed by a controller
    /// with --wait event; nearly free when no one listens).
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set)]
    pub notify_measurements: bool,
    /// Also wait for the monitor's Ready before starting.
    #[arg(long)]
    pub expect_monitor: bool,
    /// Longest wait for the peers' Ready events (e.g. 10s, 500ms).
    #[arg(long, value_name = "DURATION", default_value = "10s", value_parser = humantime::parse_duration)]
    pub startup_timeout: Duration,
    /// Lockstep: longest wait for one command, or for a full subscriber, before giving up.
    #[arg(long, value_name = "DURATION", default_value = "10s", value_parser = humantime::parse_duration)]
    pub peer_timeout: Duration,
    /// Real time: sleep until this long before each deadline, then spin [us]; 0 sleeps all the way.
    #[arg(long, value_name = "US", default_value_t = 0)]
    pub spin_us: u64,
    /// Real time: between ticks, take arriving commands every this many microseconds (their
    /// receive stamps are accurate to about that); 0 takes them only at each tick's release.
    #[arg(long, value_name = "US", default_value_t = 25)]
    pub poll_us: u64,
    /// Real-time settings (SCHED_FIFO, mlockall, CPU pinning), applied when permitted.
    #[command(flatten)]
    pub rt: runtime::RtArgs,
    /// The supervising monitor (`--parent-pid`).
    #[command(flatten)]
    pub parent: runtime::ParentArgs,
    /// Write the run's statistics as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub stats_out: Option<PathBuf>,
}

impl Args {
    /// How the real-time loop sleeps to each deadline.
    pub fn sleep(&self) -> runtime::Sleep {
        if self.spin_us == 0 {
            runtime::Sleep::Absolute
        } else {
            runtime::Sleep::Hybrid {
                spin_ns: self.spin_us.saturating_mul(1_000),
            }
        }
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
    fn defaults_and_repeats() {
        let a = Args::try_parse_from([
            "plant-proc",
            "--prefix",
            "p",
            "--scenario",
            "s.toml",
            "--cpu",
            "0",
            "--cpu",
            "1",
        ])
        .unwrap();
        assert_eq!(a.clock, Clock::Realtime);
        assert_eq!(a.rig, RigSpec::Sim);
        assert_eq!(a.wait, Wait::Hybrid);
        assert!(a.notify_measurements);
        assert_eq!(a.startup_timeout, Duration::from_secs(10));
        assert_eq!(a.rt.cpus, [0, 1]);
        assert_eq!(a.sleep(), runtime::Sleep::Absolute);
        let a = Args::try_parse_from([
            "plant-proc",
            "--prefix",
            "p",
            "--scenario",
            "s.toml",
            "--clock",
            "lockstep",
            "--notify-measurements",
            "false",
            "--spin-us",
            "30",
            "--startup-timeout",
            "250ms",
            "--rig",
            "udp://127.0.0.1:9000",
        ])
        .unwrap();
        assert!(a.rig.is_hardware());
        assert_eq!(a.clock, Clock::Lockstep);
        assert!(!a.notify_measurements);
        assert_eq!(a.sleep(), runtime::Sleep::Hybrid { spin_ns: 30_000 });
        assert_eq!(a.startup_timeout, Duration::from_millis(250));
        assert!(
            Args::try_parse_from([
                "plant-proc",
                "--prefix",
                "p",
                "--scenario",
                "s",
                "--rt-fifo",
                "0"
            ])
            .is_err()
        );
    }
}
