//! The command line of `plant-proc`.

use link::Wait;
use link::child::ChildArgs;
use rig::RigSpec;
use std::path::PathBuf;

/// `plant-proc`: the plant of a pendulum-hil run.
///
/// Opens the run's services, waits for the controller's Ready (and the monitor's with
/// --expect-monitor), publishes Start, runs the scenario tick by tick under the safety
/// supervisor and publishes Stop. Exit codes: 0 done or interrupted, 1 run-time failure, 2 bad
/// input.
#[derive(Debug, Clone, clap::Parser)]
#[command(name = "plant-proc", version)]
pub struct Args {
    /// The options of the run, shared with the controller (`link::child::ChildArgs`).
    #[command(flatten)]
    pub run: ChildArgs,
    /// The rig: `sim` (the simulated cart-pole), `udp://HOST:PORT[?reply_us=N&lost_after=N&patience_ms=N]`
    /// or `serial:PATH[?baud=N&...]` (a rig's microcontroller, or rig-emulator; see
    /// docs/rig-contract.md).
    #[arg(long, value_name = "RIG", default_value = "sim", value_parser = clap::value_parser!(RigSpec))]
    pub rig: RigSpec,
    /// The rig's calibration (rig.toml) for a rig that reports counts; see
    /// docs/rig-contract.md.
    #[arg(long, value_name = "FILE")]
    pub rig_calibration: Option<PathBuf>,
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
    /// Real time: sleep until this long before each deadline, then spin [us]; 0 sleeps all the way.
    #[arg(long, value_name = "US", default_value_t = 0)]
    pub spin_us: u64,
    /// Real time: between ticks, take arriving commands every this many microseconds (their
    /// receive stamps are accurate to about that); 0 takes them only at each tick's release.
    #[arg(long, value_name = "US", default_value_t = DEFAULT_POLL_US)]
    pub poll_us: u64,
    /// Real time: the controller runs on another host (its stamps are on another clock): the
    /// round trip is taken apart as `late_release`, `compute` and `network`
    /// (`common::round_trip::Segments::across_hosts`). Set by the rig box's `bridge serve`.
    #[arg(long)]
    pub controller_remote: bool,
}

/// The plant's wake-ups between ticks in real time [us], unless told (`--poll-us`).
pub const DEFAULT_POLL_US: u64 = 25;

impl Args {
    /// The plant of the run `run`, everything else at its default.
    pub fn new(run: ChildArgs) -> Self {
        Self {
            run,
            rig: RigSpec::Sim,
            rig_calibration: None,
            wait: Wait::Hybrid,
            notify_measurements: true,
            expect_monitor: false,
            spin_us: 0,
            poll_us: DEFAULT_POLL_US,
            controller_remote: false,
        }
    }

    /// These options as a command line, as `plant-proc` parses them back (the monitor starts it
    /// with them).
    pub fn to_args(&self) -> Vec<String> {
        let mut args = self.run.to_args();
        args.extend([
            "--rig".to_owned(),
            self.rig.to_string(),
            "--wait".to_owned(),
            self.wait.name().to_owned(),
            "--notify-measurements".to_owned(),
            self.notify_measurements.to_string(),
            "--spin-us".to_owned(),
            self.spin_us.to_string(),
            "--poll-us".to_owned(),
            self.poll_us.to_string(),
        ]);
        if let Some(p) = &self.rig_calibration {
            args.extend(["--rig-calibration".to_owned(), p.display().to_string()]);
        }
        if self.expect_monitor {
            args.push("--expect-monitor".to_owned());
        }
        if self.controller_remote {
            args.push("--controller-remote".to_owned());
        }
        args
    }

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
    use link::Clock;
    use std::time::Duration;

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
        assert_eq!(a.run.clock, Clock::Realtime);
        assert_eq!(a.rig, RigSpec::Sim);
        assert_eq!(a.wait, Wait::Hybrid);
        assert!(a.notify_measurements);
        assert_eq!(a.run.startup_timeout, Duration::from_secs(10));
        assert_eq!(a.run.rt.cpus, [0, 1]);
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
        assert_eq!(a.run.clock, Clock::Lockstep);
        assert!(!a.notify_measurements);
        assert_eq!(a.sleep(), runtime::Sleep::Hybrid { spin_ns: 30_000 });
        assert_eq!(a.run.startup_timeout, Duration::from_millis(250));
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

    #[test]
    fn the_command_line_the_monitor_builds_parses_back() {
        let mut a = Args::new(ChildArgs::new("p", "s.toml", Clock::Lockstep));
        a.rig = "udp://127.0.0.1:9000?reply_us=300".parse().unwrap();
        a.wait = Wait::Spin;
        a.notify_measurements = false;
        a.expect_monitor = true;
        a.spin_us = 30;
        a.poll_us = 0;
        a.controller_remote = true;
        a.rig_calibration = Some(PathBuf::from("out/run/rig.toml"));
        for a in [a, Args::new(ChildArgs::new("q", "t.toml", Clock::Realtime))] {
            let args = std::iter::once("plant-proc".to_owned()).chain(a.to_args());
            let b = Args::try_parse_from(args).unwrap();
            assert_eq!(b.to_args(), a.to_args());
            assert_eq!(b.rig_calibration, a.rig_calibration);
            assert_eq!(b.controller_remote, a.controller_remote);
        }
    }
}
