//! `monitor soak`: a real-time run for as long as it is asked, judged against tail limits.
//!
//! In order: the limits are read (defaults, then `--limits FILE`, then the options), the
//! competing load is started if asked (`--load cpu:N`), the machine's floor is measured with a
//! bare loop (`monitor baseline`, as a child with the plant's real-time options, for
//! `--baseline`), and the run itself is [`run::run_plan`] in real time with a live status. The
//! run's [`Plan`] is made first, once: every option of the run is checked before the load and
//! the floor take their time, and the floor runs with the plant's real-time plan. Its report
//! carries the verdict (each limit, held or broken, with the measured value), the floor with the
//! plant's lateness as a ratio to it, the load, and what was in force.
//!
//! Exit codes are those of `monitor run`: 0 every limit held, 3 a limit broken, 2 bad input,
//! 1 a failed run. Ctrl-C or SIGTERM ends the soak cleanly with the verdict so far: 3 if a
//! limit is already broken, else 130.

use crate::baseline::Baseline;
use crate::run::{self, Extras, Outcome, Plan, RtPlan, RunArgs};
use anyhow::{Context, Result, bail};
use link::Clock;
use observe::BadInput;
use observe::limits::{Limits, default_limits};
use runtime::{ChildGuard, Shutdown, now_ns};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Options of `monitor soak`: those of `monitor run` (in real time), and the limits.
///
/// The run's options whose soak default differs from `monitor run`'s get the soak's, so that
/// `--help` shows the default that is used (clap's `mut_arg` on the flattened `RunArgs`).
#[derive(Debug, clap::Args)]
#[command(
    mut_arg("out", |a| a.default_value(DEFAULT_OUT)),
    mut_arg("duration", |a| a.default_value("1h").help("Soak length (e.g. 10m, 8h)")),
    mut_arg("clock", |a| a.help("Clock mode: a soak is real time (lockstep is refused)")),
    mut_arg("max_missed_cycles", |a| {
        a.help("Limit on missed cycles (default 0 in a soak)")
    }),
    mut_arg("max_dropped", |a| {
        a.help("Limit on the samples lost on any link (default 0 in a soak)")
    }),
    after_help = "Default limits: lateness p99.9 <= 300us, round trip p99 <= 250us, \
                        0 missed cycles, 0 dropped samples, 0 overruns, 0 stalls, 0 safety trips, and \
                        the pendulum upright. A limits file sets any of them (see \
                        docs/soak.md); options override the file.\n\nExit codes: 0 every limit \
                        held; 3 a limit broken; 2 bad input; 1 a failed run; 130 stopped by \
                        Ctrl-C or SIGTERM with every limit held so far."
)]
pub struct SoakArgs {
    /// The run's options (`--duration` defaults to 1h, `--out` to out/soak: see `mut_arg` above).
    #[command(flatten)]
    pub run: RunArgs,
    /// A TOML file of limits (`max_lateness_p999 = "300us"`, `max_missed = 0`, ...).
    #[arg(long, value_name = "FILE")]
    pub limits: Option<PathBuf>,
    /// Limit on the plant's tick lateness, 99th percentile (e.g. 100us).
    #[arg(long, value_parser = humantime::parse_duration, value_name = "DURATION")]
    pub max_lateness_p99: Option<Duration>,
    /// Limit on the plant's tick lateness, 99.9th percentile (default 300us).
    #[arg(long, value_parser = humantime::parse_duration, value_name = "DURATION")]
    pub max_lateness_p999: Option<Duration>,
    /// Limit on the round trip, 99th percentile (default 250us).
    #[arg(long, value_parser = humantime::parse_duration, value_name = "DURATION")]
    pub max_round_trip_p99: Option<Duration>,
    /// Limit on the round trip, 99.9th percentile.
    #[arg(long, value_parser = humantime::parse_duration, value_name = "DURATION")]
    pub max_round_trip_p999: Option<Duration>,
    /// Limit on the plant ticks released more than a period late (default 0).
    #[arg(long, value_name = "N")]
    pub max_overruns: Option<u64>,
    /// Limit on the plant's stalls: wake-ups more than a period late (default 0).
    #[arg(long, value_name = "N")]
    pub max_stalls: Option<u64>,
    /// Limit on safety supervisor trips (default 0).
    #[arg(long, value_name = "N")]
    pub max_trips: Option<u64>,
    /// How long to measure the machine's floor (a bare loop) first; 0s skips it.
    #[arg(long, value_parser = humantime::parse_duration, default_value = "10s", value_name = "DURATION")]
    pub baseline: Duration,
    /// A competing load beside the loop, for the soak and its floor: cpu:N spins N processes.
    #[arg(long, value_parser = LoadSpec::parse, value_name = "KIND:N")]
    pub load: Option<LoadSpec>,
}

impl SoakArgs {
    /// The limits: the defaults, then the file, then the options.
    pub fn limits(&self) -> Result<Limits> {
        let file = self.limits.as_deref().map(Limits::load).transpose()?;
        let options = Limits {
            max_lateness_p99: self.max_lateness_p99,
            max_lateness_p999: self.max_lateness_p999,
            max_round_trip_p99: self.max_round_trip_p99,
            max_round_trip_p999: self.max_round_trip_p999,
            max_missed: self.run.max_missed_cycles,
            max_dropped: self.run.max_dropped,
            max_overruns: self.max_overruns,
            max_stalls: self.max_stalls,
            max_trips: self.max_trips,
            allow_trips: (!self.run.allow_trip.is_empty()).then(|| self.run.allow_trip.clone()),
            allow_fall: self.run.allow_fall.then_some(true),
        };
        let base = default_limits();
        let base = match &file {
            Some(f) => base.overridden_by(f),
            None => base,
        };
        Ok(base.overridden_by(&options))
    }
}

/// A competing load: `cpu:N`, N processes that spin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoadSpec {
    /// Spinning processes.
    pub cpu: u32,
}

impl LoadSpec {
    /// Parses `cpu:N` (N in 1..=1024).
    pub fn parse(s: &str) -> Result<Self, String> {
        let (kind, n) = s
            .split_once(':')
            .ok_or_else(|| format!("{s:?}: write KIND:N, e.g. cpu:2"))?;
        if kind != "cpu" {
            return Err(format!(
                "{s:?}: the load kind {kind:?} is unknown (known: cpu)"
            ));
        }
        match n.parse::<u32>() {
            Ok(n @ 1..=1024) => Ok(Self { cpu: n }),
            _ => Err(format!(
                "{s:?}: N = {n:?} must be a whole number in 1..=1024"
            )),
        }
    }
}

impl std::fmt::Display for LoadSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "cpu:{} ({} spinning process{}, SCHED_OTHER)",
            self.cpu,
            self.cpu,
            if self.cpu == 1 { "" } else { "es" }
        )
    }
}

/// The body of one load process (`monitor load-worker`): spins until told to stop or its parent
/// is gone.
pub fn load_worker(shutdown: &Shutdown) {
    let mut x = 0x9e37_79b9_7f4a_7c15_u64;
    while !shutdown.requested() {
        for _ in 0..1_000_000 {
            x = std::hint::black_box(x.rotate_left(5) ^ x.wrapping_mul(0x2545_f491_4f6c_dd1d));
        }
    }
}

/// Starts the load's processes (stopped when the guards drop).
fn start_load(spec: LoadSpec) -> Result<Vec<ChildGuard>> {
    let exe = std::env::current_exe().context("locating the monitor binary")?;
    (0..spec.cpu)
        .map(|i| {
            let mut cmd = Command::new(&exe);
            cmd.arg("load-worker")
                .args(runtime::ParentArgs::this_process().to_args())
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null());
            std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
            ChildGuard::spawn(&format!("load-{i}"), &mut cmd).context("starting a load process")
        })
        .collect()
}

/// Measures the floor: `monitor baseline` as a child, with the plant's real-time options `rt`.
fn measure_floor(a: &SoakArgs, rt: &RtPlan, shutdown: &Shutdown) -> Result<Option<Baseline>> {
    if a.baseline.is_zero() {
        return Ok(None);
    }
    let exe = std::env::current_exe().context("locating the monitor binary")?;
    let mut cmd = Command::new(exe);
    cmd.arg("baseline")
        .arg("--json")
        .arg("--duration")
        .arg(humantime::format_duration(a.baseline).to_string());
    cmd.args(rt.rt_args(true).to_args());
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    let out = std::env::temp_dir().join(format!("pendulum-soak-floor-{}.json", std::process::id()));
    let file =
        std::fs::File::create(&out).with_context(|| format!("creating {}", out.display()))?;
    cmd.stdin(Stdio::null())
        .stdout(file)
        .stderr(Stdio::inherit());
    eprintln!(
        "monitor: measuring the machine's floor (a bare loop) for {} ...",
        humantime::format_duration(a.baseline)
    );
    let mut child = ChildGuard::spawn("baseline", &mut cmd).context("starting monitor baseline")?;
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait()? {
            break Some(s);
        }
        if shutdown.requested() || t0.elapsed() > a.baseline * 2 + Duration::from_secs(10) {
            child.terminate();
            break child.wait_or_kill(Duration::from_secs(2));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let text = std::fs::read_to_string(&out).unwrap_or_default();
    let _ = std::fs::remove_file(&out);
    if shutdown.requested() {
        return Ok(None);
    }
    match (status, serde_json::from_str::<Baseline>(&text)) {
        (Some(s), Ok(b)) if s.success() => Ok(Some(b)),
        (s, r) => {
            eprintln!(
                "monitor: warning: the floor could not be measured ({}); the soak goes on \
                 without it",
                r.err().map_or_else(
                    || format!("monitor baseline exited with {s:?}"),
                    |e| e.to_string()
                )
            );
            Ok(None)
        }
    }
}

/// Runs the soak; see the module docs.
pub fn soak(a: &SoakArgs, shutdown: &Shutdown) -> Result<Outcome> {
    if a.run.clock != Clock::Realtime {
        return Err(BadInput(
            "--clock lockstep: a soak tests real-time loop timing; a lockstep run is `monitor \
             run --clock lockstep`"
                .to_owned(),
        )
        .into());
    }
    if a.run.remote.is_some() && (!a.baseline.is_zero() || a.load.is_some()) {
        // The floor and the load would be this host's, and the loop is the rig box's.
        return Err(BadInput(
            "--remote with --baseline or --load: the machine's floor and the competing load \
             would be measured and run on this host, while the loop runs on the rig box; pass \
             --baseline 0s and no --load (the verdict's limits still hold), or soak on the rig \
             box itself"
                .to_owned(),
        )
        .into());
    }
    let limits = a.limits()?;
    // Every option of the run is checked before the load and the floor take their time.
    let plan = Plan::new(&a.run)?;
    if cfg!(debug_assertions) {
        eprintln!(
            "monitor: WARNING: THIS IS A DEBUG BUILD. Its loop timing says little about a \
             release build; soak with `cargo build --release --workspace && \
             ./target/release/monitor soak`."
        );
    }
    let load = a.load.map(start_load).transpose()?;
    if let Some(spec) = a.load {
        eprintln!("monitor: competing load: {spec}");
    }
    let baseline = measure_floor(a, &plan.rt, shutdown)?;
    if shutdown.requested() {
        bail!("interrupted while measuring the machine's floor; nothing was run");
    }
    let extras = Extras {
        limits,
        baseline,
        load: a.load.map(|l| l.to_string()),
    };
    // The run starts now: its `startup_ms` counts from here.
    let outcome = run::run_plan(&plan, now_ns(), shutdown, &extras);
    drop(load);
    outcome
}

/// Where a soak writes by default.
pub const DEFAULT_OUT: &str = "out/soak";

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        soak: SoakArgs,
    }

    fn parse(args: &[&str]) -> SoakArgs {
        Cli::try_parse_from(std::iter::once("soak").chain(args.iter().copied()))
            .unwrap()
            .soak
    }

    #[test]
    fn limits_are_the_defaults_then_the_file_then_the_options() {
        let l = parse(&[]).limits().unwrap();
        assert_eq!(l, default_limits());
        let dir = std::env::temp_dir().join(format!("soak-limits-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("limits.toml");
        std::fs::write(&f, "max_missed = 10\nmax_round_trip_p99 = \"400us\"\n").unwrap();
        let l = parse(&[
            "--limits",
            f.to_str().unwrap(),
            "--max-missed",
            "3",
            "--allow-fall",
        ])
        .limits()
        .unwrap();
        assert_eq!(l.max_missed, Some(3));
        assert_eq!(l.max_round_trip_p99, Some(Duration::from_micros(400)));
        assert_eq!(l.max_lateness_p999, Some(Duration::from_micros(300)));
        assert_eq!(l.allow_fall, Some(true));
        std::fs::write(&f, "max_misssed = 10\n").unwrap();
        let e = parse(&["--limits", f.to_str().unwrap()])
            .limits()
            .unwrap_err();
        assert!(e.downcast_ref::<BadInput>().is_some(), "{e:#}");
        assert!(format!("{e:#}").contains("max_misssed"), "{e:#}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_load_is_cpu_n() {
        assert_eq!(LoadSpec::parse("cpu:2"), Ok(LoadSpec { cpu: 2 }));
        for bad in ["cpu", "cpu:0", "cpu:x", "io:2", "cpu:-1"] {
            assert!(LoadSpec::parse(bad).is_err(), "{bad}");
        }
    }
}
