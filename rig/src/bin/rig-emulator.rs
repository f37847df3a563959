//! `rig-emulator`: the simulated cart-pole behind the UDP protocol of `pendulum-rig`, or with
//! `--serial` behind a pseudo-terminal speaking the serial protocol (`rigwire`), as a rig's
//! microcontroller would run it. See `rig::emulator`, `rig::serial_emulator` and
//! `docs/rig-contract.md`.
//!
//! Prints the address it listens on (with `--serial`, the pty's path, `/dev/pts/N`) as the first
//! line of stdout (so that `--listen 127.0.0.1:0` can pick a free port), serves until
//! SIGINT/SIGTERM (or, with `--parent-pid`,
//! the death of that process), waits up to `--idle-timeout` for an open session's `SafeStop`
//! (then enters the safe state by itself), then writes its counters to `--stats-out`. Exit codes: 0 stopped by a signal, 1 run-time failure, 2 bad input.

use anyhow::{Context, Result};
use clap::Parser;
use rig::calibration::Calibration;
use rig::emulator::{BindError, Emulator, Rules};
use rig::serial_emulator::{LineFaults, OpenError, SerialEmulator};
use std::io::Write as _;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// rig-emulator: the cart-pole model on the far side of the wire.
#[derive(Debug, Parser)]
#[command(name = "rig-emulator", version)]
struct Args {
    /// Scenario TOML file: the plant parameters, disturbance, initial state and rate.
    #[arg(long, value_name = "FILE")]
    scenario: PathBuf,
    /// Address to listen on; port 0 picks a free one.
    #[arg(long, default_value = "127.0.0.1:0")]
    listen: SocketAddr,
    /// A real-time session with no packet for this long ends in the safe state (the rig's
    /// silence watchdog), and may then be replaced by another PC's (e.g. 1s, 500ms).
    #[arg(long, value_name = "DURATION", default_value = "1s", value_parser = humantime::parse_duration)]
    idle_timeout: Duration,
    /// The rig's own force limit [N]: a command beyond it is applied clamped to it (and counted).
    /// Default: the scenario's actuator saturation `readings.u_max` (30 N in the paper's
    /// cases), which every controller clamps to, so that no command of the scenario is ever
    /// clamped and a run over the emulator matches the simulation; a bench rig sets its motor's
    /// rating.
    #[arg(long, value_name = "N")]
    force_limit_n: Option<f64>,
    /// How far ahead of the rig's tick a request may be (e.g. 1s, 50ms); further, or behind it,
    /// is refused. 1 s: a real-time PC that jumps further was silent longer than the silence
    /// watchdog allows; it bounds one packet's work to 1000 model steps at 1 kHz.
    #[arg(long, value_name = "DURATION", default_value = "1s", value_parser = humantime::parse_duration)]
    max_ahead: Duration,
    /// Emulate a rig on USB serial instead: open a pseudo-terminal pair, print the path a PC
    /// opens (`/dev/pts/N`, for `--rig serial:PATH`), and speak the serial protocol (encoder
    /// counts, the actuator's unit) at `--baud`.
    #[arg(long)]
    serial: bool,
    /// With --serial: the line's speed [baud] (its bytes per second are emulated, 8N1).
    #[arg(long, value_name = "N", default_value_t = rig::serial::DEFAULT_BAUD, requires = "serial")]
    baud: u32,
    /// With --serial: the rig's calibration (rig.toml: counts per revolution and per metre,
    /// signs, zeros, the actuator's map); default: the built-in one (4096 counts/rev, 43 956
    /// counts/m, 1 mN per unit to +-30 N).
    #[arg(long, value_name = "FILE", requires = "serial")]
    calibration: Option<PathBuf>,
    /// With --serial: the probability that a byte on the line has a bit flipped.
    #[arg(long, value_name = "P", default_value_t = 0.0, requires = "serial")]
    flip_prob: f64,
    /// With --serial: the probability that a byte on the line is lost.
    #[arg(long, value_name = "P", default_value_t = 0.0, requires = "serial")]
    drop_prob: f64,
    /// With --serial: the probability of a burst of noise (1-16 random bytes) before a frame.
    #[arg(long, value_name = "P", default_value_t = 0.0, requires = "serial")]
    noise_prob: f64,
    /// With --serial: pause the line this often (e.g. 2s): it carries nothing for
    /// --pause-for, then delivers what it held.
    #[arg(long, value_name = "DURATION", value_parser = humantime::parse_duration, requires = "serial")]
    pause_every: Option<Duration>,
    /// With --serial: how long a pause lasts.
    #[arg(long, value_name = "DURATION", default_value = "50ms", value_parser = humantime::parse_duration, requires = "serial")]
    pause_for: Duration,
    /// With --serial: the seed of the line's faults.
    #[arg(long, value_name = "N", default_value_t = 0, requires = "serial")]
    line_seed: u64,
    /// Write the counters as JSON to this file at exit.
    #[arg(long, value_name = "FILE")]
    stats_out: Option<PathBuf>,
    /// The supervising monitor (`--parent-pid`).
    #[command(flatten)]
    parent: runtime::ParentArgs,
    /// Real-time settings (SCHED_FIFO, mlockall, CPU pinning), applied when permitted: the
    /// emulated rig is part of the loop, as a rig's firmware is (`monitor run` gives it the
    /// plant's).
    #[command(flatten)]
    rt: runtime::RtArgs,
}

/// What both emulators do for the binary: serve until stopped, shut down as a rig does, count.
trait Emulated {
    /// Their counters (`--stats-out`).
    type Stats: serde::Serialize + std::fmt::Debug;
    fn serve(&mut self, stop: impl Fn() -> bool) -> std::io::Result<()>;
    fn shut_down(&mut self) -> std::io::Result<()>;
    fn stats(&self) -> Self::Stats;
}

impl Emulated for Emulator {
    type Stats = rig::emulator::EmulatorStats;
    fn serve(&mut self, stop: impl Fn() -> bool) -> std::io::Result<()> {
        Emulator::serve(self, stop)
    }
    fn shut_down(&mut self) -> std::io::Result<()> {
        Emulator::shut_down(self)
    }
    fn stats(&self) -> Self::Stats {
        Emulator::stats(self)
    }
}

impl Emulated for SerialEmulator {
    type Stats = rig::serial_emulator::SerialEmulatorStats;
    fn serve(&mut self, stop: impl Fn() -> bool) -> std::io::Result<()> {
        SerialEmulator::serve(self, stop)
    }
    fn shut_down(&mut self) -> std::io::Result<()> {
        SerialEmulator::shut_down(self)
    }
    fn stats(&self) -> Self::Stats {
        SerialEmulator::stats(self)
    }
}

/// Prints `first_line` (the address, or the pty's path) to stdout and `banner` to stderr, serves
/// until a signal or the parent's death, shuts down, then writes the counters.
fn serve(args: &Args, mut emulator: impl Emulated, first_line: &str, banner: &str) -> Result<()> {
    let shutdown = runtime::Shutdown::install_with_parent(args.parent.parent_pid)?;
    for w in args.rt.request().apply().warnings {
        eprintln!("rig-emulator: warning: {w}");
    }
    let mut out = std::io::stdout().lock();
    writeln!(out, "{first_line}")
        .and_then(|()| out.flush())
        .context("writing where it serves")?;
    drop(out);
    eprintln!("rig-emulator: {banner}");
    let served = emulator
        .serve(|| shutdown.requested())
        .and_then(|()| emulator.shut_down());
    let stats = emulator.stats();
    eprintln!("rig-emulator: stopped; {stats:?}");
    if let Some(p) = &args.stats_out {
        runtime::write_json(p, &stats).with_context(|| format!("writing {}", p.display()))?;
    }
    served.context("serving")
}

/// The serial emulator of `args`, or the error and its exit code (2: bad input; 1: no pty).
fn open_serial(
    args: &Args,
    s: &common::scenario::Scenario,
) -> Result<SerialEmulator, (anyhow::Error, u8)> {
    let cal = match &args.calibration {
        Some(p) => Calibration::load(p).map_err(|e| (e.context("--calibration"), 2))?,
        None => Calibration::default(),
    };
    let faults = LineFaults {
        flip_prob: args.flip_prob,
        drop_prob: args.drop_prob,
        noise_prob: args.noise_prob,
        pause_every: args.pause_every,
        pause_for: args.pause_for,
        seed: args.line_seed,
    };
    SerialEmulator::open(s, cal, args.baud, args.idle_timeout, args.max_ahead, faults).map_err(
        |e| match e {
            OpenError::Rules(e) => (anyhow::Error::from(e), 2),
            OpenError::Pty(e) => (
                anyhow::Error::from(e).context("opening a pseudo-terminal"),
                1,
            ),
        },
    )
}

fn main() -> ExitCode {
    let args = Args::parse();
    if args.serial {
        let setup = runtime::load_scenario(&args.scenario)
            .map_err(|e| (anyhow::Error::from(e), 2))
            .and_then(|s| open_serial(&args, &s));
        let emulator = match setup {
            Ok(e) => e,
            Err((e, code)) => {
                eprintln!("rig-emulator: error: {e:#}");
                return ExitCode::from(code);
            }
        };
        let path = emulator.path().to_owned();
        let banner = format!("serial rig on {path} at {} baud", args.baud);
        return match serve(&args, emulator, &path, &banner) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("rig-emulator: error: {e:#}");
                ExitCode::FAILURE
            }
        };
    }
    let setup = runtime::load_scenario(&args.scenario)
        .map_err(anyhow::Error::from)
        .and_then(|s| {
            let rules = Rules {
                idle_timeout: args.idle_timeout,
                force_limit_n: args.force_limit_n.unwrap_or(s.readings.u_max),
                max_ahead: args.max_ahead,
            };
            Emulator::bind(args.listen, &s, rules).map_err(|e| match e {
                BindError::Rules(e) => anyhow::Error::from(e),
                BindError::Io(e) => {
                    anyhow::Error::from(e).context(format!("binding udp://{}", args.listen))
                }
            })
        });
    let emulator = match setup {
        Ok(e) => e,
        Err(e) => {
            eprintln!("rig-emulator: error: {e:#}");
            return ExitCode::from(2);
        }
    };
    let addr = match emulator.local_addr() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("rig-emulator: error: reading the bound address: {e}");
            return ExitCode::FAILURE;
        }
    };
    match serve(
        &args,
        emulator,
        &addr.to_string(),
        &format!("listening on udp://{addr}"),
    ) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rig-emulator: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
