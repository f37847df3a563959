//! `monitor run`: builds the scenario, starts `controller-proc` and
//! `plant-proc`, waits for every link, records everything until the plant
//! stops, and writes the report.

use crate::baseline::Baseline;
use crate::rig_choice::{RigChoice, start_emulator};
use crate::status::Status;
use anyhow::{Context, Result, bail};
use common::control::ControllerKind;
use common::faults::JitterKind;
use common::safety::TripRule;
use common::scenario::{MAX_FILE_INTEGER, MAX_NAME_CHARS, Scenario};
use link::protocol::{ControllerStats, MonitorPorts, PlantStats, read_stats};
use link::{Clock, Link, RunEventKind, Sender, ServiceNames, Wait};
use observe::BadInput;
use observe::analysis::RunAnalysis;
use observe::provenance::{Resident, RunFacts};
use observe::report::Report;
use observe::timing::TimingLog;
use observe::verdict::Limits;
use record::{
    COMPRESSION_KEY, Chunks, PROVENANCE_METADATA_NAME, RECORD_MODE_KEY, Record, RecordArgs,
    RecordMode, Recorder, WhenFull, split_files_and_tmp,
};
use runtime::{ChildGuard, Shutdown, now_ns};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

/// Where a run writes by default.
pub const DEFAULT_OUT: &str = "out/run";

/// Options of `monitor run`.
#[derive(Debug, clap::Args)]
// A negative value must reach validation, which names the field, instead of
// being mistaken for a flag.
#[command(
    allow_negative_numbers = true,
    after_help = "Exit codes: 0 success; 1 a failed run (a crashed peer, a failed write, a \
                  lockstep run that lost a sample; what was recorded stays readable); 2 bad \
                  input (an option, a scenario file, a prefix in use by a live run, an output \
                  directory holding another run; nothing is started or written); 3 a limit \
                  broken (a --max-* option, a fallen pendulum without --allow-fall, a safety trip \
                  without --allow-trip RULE); 130 stopped by Ctrl-C or SIGTERM (everything up \
                  to the stop is recorded)."
)]
#[allow(clippy::struct_excessive_bools)] // independent command-line switches
#[derive(Clone)]
pub struct RunArgs {
    /// Paper case 1, 2 or 3 (ignored with --scenario).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=3))]
    pub case: u8,
    /// Controller (ignored with --scenario).
    #[arg(long, value_parser = knobs::parse_controller, default_value = "hrntsmc")]
    pub controller: ControllerKind,
    /// A scenario TOML file instead of a preset.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Clock mode.
    #[arg(long, value_enum, default_value_t = Clock::Realtime)]
    pub clock: Clock,
    /// The rig: sim (simulated in plant-proc), emulator (start rig-emulator on loopback and
    /// drive it over UDP), or udp://HOST:PORT (a rig or emulator already listening).
    #[arg(long, value_name = "RIG", default_value = "sim", value_parser = clap::value_parser!(RigChoice))]
    pub rig: RigChoice,
    /// Run length (e.g. 100s, 2m); defaults to the scenario's.
    #[arg(long, value_parser = humantime::parse_duration)]
    pub duration: Option<Duration>,
    /// Seed of every random stream; defaults to the scenario's.
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=MAX_FILE_INTEGER))]
    pub seed: Option<u64>,
    /// Output directory. One that holds another run's files is refused (see --force).
    #[arg(long, default_value = DEFAULT_OUT)]
    pub out: PathBuf,
    /// Remove another run's files from the output directory first, instead of refusing it.
    #[arg(long)]
    pub force: bool,
    /// iceoryx2 service prefix; a fresh run id by default.
    #[arg(long)]
    pub prefix: Option<String>,
    /// How the controller waits for measurements (default: event in real time, spin in lockstep).
    #[arg(long, value_enum)]
    pub wait: Option<Wait>,
    /// Real time, --wait event: the controller wakes on the clock 50 us before each measurement
    /// is due and looks for it for at most 150 us (false: it wakes on the plant's notification).
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set)]
    pub anticipate: bool,

    /// Fixed measurement-link latency [us].
    #[arg(long, value_name = "US")]
    pub meas_latency_us: Option<f64>,
    /// Measurement-link jitter scale [us] (see --jitter).
    #[arg(long, value_name = "US")]
    pub meas_jitter_us: Option<f64>,
    /// Fixed command-link latency [us].
    #[arg(long, value_name = "US")]
    pub cmd_latency_us: Option<f64>,
    /// Command-link jitter scale [us] (see --jitter).
    #[arg(long, value_name = "US")]
    pub cmd_jitter_us: Option<f64>,
    /// Jitter distribution of both links: uniform on [0, scale] or exponential with mean scale.
    #[arg(long, value_enum)]
    pub jitter: Option<JitterArg>,
    /// Gaussian noise std on the angle x1 [rad].
    #[arg(long)]
    pub noise_angle: Option<f64>,
    /// Gaussian noise std on the angular rate x2 [rad/s].
    #[arg(long)]
    pub noise_rate: Option<f64>,
    /// Gaussian noise std on the cart position x3 [m].
    #[arg(long)]
    pub noise_cart: Option<f64>,
    /// Gaussian noise std on the cart velocity x4 [m/s].
    #[arg(long)]
    pub noise_cart_vel: Option<f64>,
    /// Angle encoder counts per revolution (0 = off).
    #[arg(long)]
    pub encoder_cpr: Option<f64>,
    /// Cart position resolution [m] (0 = off).
    #[arg(long)]
    pub cart_resolution: Option<f64>,
    /// Probability that a dropout burst starts at a sample.
    #[arg(long)]
    pub dropout_prob: Option<f64>,
    /// Dropout burst length [samples].
    #[arg(long)]
    pub dropout_burst: Option<u32>,

    /// Safety: the longest time without a fresh command before the force is zeroed and the rig
    /// stopped, on the plant's clock (e.g. 20ms, 1s; default 100ms, the evidence in
    /// docs/rig-contract.md). A dead controller is caught at the next tick without it.
    #[arg(long, value_name = "DURATION", value_parser = humantime::parse_duration)]
    pub watchdog: Option<Duration>,
    /// Safety: the watchdog in ticks (its older form: N ticks of 1/rate_hz).
    #[arg(long, value_name = "N", conflicts_with = "watchdog")]
    pub watchdog_cycles: Option<u32>,
    /// Safety: the cart track is [-M, M] metres (default 6).
    #[arg(long, value_name = "M")]
    pub track_limit_m: Option<f64>,
    /// Safety: the largest force a command may ask for [N] (default 30).
    #[arg(long, value_name = "N")]
    pub force_limit_n: Option<f64>,
    /// Safety: the angle beyond which the pendulum has fallen [deg] (default 90).
    #[arg(long, value_name = "DEG")]
    pub fallen_angle_deg: Option<f64>,
    /// Safety: how long the run goes on after a trip before it ends, on the plant's clock
    /// (default 1s: the safe stop and the start of the fall; `[safety] trip_tail`).
    #[arg(long, value_name = "DURATION", value_parser = humantime::parse_duration)]
    pub trip_tail: Option<Duration>,
    /// Safety: a trip does not end the run: it goes on to its end with zero force (the free
    /// swing; `[safety] continue_after_trip`). The indexes stop at the trip either way.
    #[arg(long, conflicts_with = "trip_tail")]
    pub continue_after_trip: bool,

    /// Inject a controller stall before answering this measurement sequence number (the
    /// scenario's `faults.stall.at_seq`), a tick of the run.
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=MAX_FILE_INTEGER))]
    pub stall_at: Option<u64>,
    /// Length of the injected stall [ticks] (`faults.stall.ticks`), 1 by default.
    #[arg(long, requires = "stall_at", value_parser = clap::value_parser!(u64).range(1..=MAX_FILE_INTEGER))]
    pub stall_ticks: Option<u64>,

    /// SCHED_FIFO priority (2-99) of the plant; the controller gets one less. Real time
    /// defaults to 80 with mlockall, where permitted (see --no-rt); lockstep asks for none.
    #[arg(long, value_name = "PRIO", value_parser = clap::value_parser!(u8).range(2..=99))]
    pub rt_fifo: Option<u8>,
    /// Ask for mlockall in both children (the default in real time).
    #[arg(long)]
    pub mlockall: bool,
    /// No real-time settings: the children run under the normal scheduler without mlockall.
    #[arg(long, conflicts_with_all = ["rt_fifo", "mlockall"])]
    pub no_rt: bool,
    /// Pin the plant to this CPU. Real time at SCHED_FIFO pins the plant and the controller to
    /// the highest CPU by default, so that a held vCPU stalls both instead of starving the
    /// plant of commands (the evidence: `default_shared_cpu`); either option replaces that.
    #[arg(long)]
    pub plant_cpu: Option<usize>,
    /// Pin the controller to this CPU (by default in real time at SCHED_FIFO: the plant's).
    #[arg(long)]
    pub controller_cpu: Option<usize>,

    /// Exit with code 3 if more cycles than this were missed.
    #[arg(long, visible_alias = "max-missed", value_name = "N")]
    pub max_missed_cycles: Option<u64>,
    /// Exit with code 3 if more samples than this were lost on any link.
    #[arg(long, value_name = "N")]
    pub max_dropped: Option<u64>,
    /// A fallen pendulum is not a broken limit (by default it is: exit code 3).
    #[arg(long)]
    pub allow_fall: bool,
    /// A safety trip of this rule is not a broken limit (by default every trip is: exit code
    /// 3). Repeat it, or give a list: force, track, fallen, watchdog, controller_lost,
    /// link_lost, rig_fault.
    #[arg(long, value_name = "RULE", value_delimiter = ',', value_parser = parse_trip_rule)]
    pub allow_trip: Vec<TripRule>,
    /// What is recorded, and the file rotation.
    #[command(flatten)]
    pub record: RecordArgs,
    /// Print report.json on stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// No progress bar and no status lines.
    #[arg(long)]
    pub no_progress: bool,
    /// How often a plain status line goes to stderr when it is not a terminal (a CI log).
    #[arg(long, value_parser = humantime::parse_duration, default_value = "10s", value_name = "DURATION")]
    pub status_every: Duration,
    /// Directory of plant-proc and controller-proc (default: next to this binary).
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// How long to wait for every link to come up (at least 1s; the plant waits as long for
    /// its peers).
    #[arg(long, value_parser = humantime::parse_duration, default_value = "15s")]
    pub startup_timeout: Duration,
}

/// The jitter distributions on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum JitterArg {
    /// Uniform on [0, scale].
    Uniform,
    /// Exponential with mean scale.
    Exponential,
}

/// The plant's SCHED_FIFO priority in real time by default. Above the threaded interrupts of a
/// PREEMPT_RT kernel (50) and below the kernel's own watchdog and migration threads (99), where
/// rt-tests' cyclictest examples put the loop they measure; the controller runs one below, so
/// the plant, the master clock, preempts it.
pub const DEFAULT_PLANT_FIFO: u8 = 80;

/// The CPU the plant and the controller share by default in real time at SCHED_FIFO: the
/// highest of the monitor's CPUs, when it has two or more (the monitor keeps the others), and
/// only where SCHED_FIFO is permitted ([`runtime::fifo_permitted`]); `--plant-cpu` or
/// `--controller-cpu` replace it.
///
/// Why one CPU for both: a virtual machine's vCPU can be held off for up to 100 ms when the host
/// is busy. Measured 2026-12-24 on the project's 2-vCPU VM beside `stress-ng --cpu 2`:
/// `monitor baseline --rt-fifo 80 --mlockall` had lateness p99 78 ms and max 100.1 ms (912
/// overruns in 20 s). Unpinned, the README's main job tripped the 100 ms watchdog twice in two
/// runs (at 13.4 s and 60.7 s, exit 3): the controller's vCPU stopped while the plant's ran, so
/// commands stopped coming (202 and 721 measurements lost in the controller's full link).
/// Pinned to one CPU, a held vCPU stops both: the plant passes it as a stall (counted, the force
/// held, the watchdog not fed stale ticks), and the run ended upright with exit 0 (77 stalls,
/// the longest 100 ms, no sample lost). Their work per tick is microseconds, so sharing costs
/// nothing a period notices (BENCHMARKS.md, "The main job, pinned and unpinned").
pub fn default_shared_cpu(affinity: &[usize]) -> Option<usize> {
    (affinity.len() >= 2)
        .then(|| affinity.iter().copied().max())
        .flatten()
}

/// The real-time settings the children ask for, decided once from the options and the clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RtPlan {
    /// The plant's SCHED_FIFO priority.
    pub plant_fifo: Option<u8>,
    /// The controller's SCHED_FIFO priority (one below the plant's).
    pub controller_fifo: Option<u8>,
    /// mlockall in both.
    pub mlockall: bool,
    /// The plant's CPU: `--plant-cpu`, or by default [`default_shared_cpu`].
    pub plant_cpu: Option<usize>,
    /// The controller's CPU: `--controller-cpu`, or by default the plant's.
    pub controller_cpu: Option<usize>,
}

impl RtPlan {
    /// Real time: SCHED_FIFO (the plant at `--rt-fifo`, 80 by default) and mlockall, unless
    /// `--no-rt`. Lockstep: only what was asked for; its results do not depend on the machine's
    /// timing, and two real-time spinners would take both cores of a small machine from the
    /// monitor that must record every step.
    ///
    /// CPUs: as asked; with neither `--plant-cpu` nor `--controller-cpu`, in real time at
    /// SCHED_FIFO where it is permitted, both on [`default_shared_cpu`].
    pub fn of(a: &RunArgs) -> Self {
        let realtime = a.clock == Clock::Realtime && !a.no_rt;
        let plant_fifo = a.rt_fifo.or(realtime.then_some(DEFAULT_PLANT_FIFO));
        let shared = match (a.plant_cpu, a.controller_cpu, plant_fifo) {
            (None, None, Some(p)) if a.clock == Clock::Realtime && runtime::fifo_permitted(p) => {
                default_shared_cpu(&runtime::InForce::probe().affinity)
            }
            _ => None,
        };
        Self {
            plant_fifo,
            controller_fifo: plant_fifo.map(|p| p.saturating_sub(1).max(1)),
            mlockall: a.mlockall || realtime,
            plant_cpu: a.plant_cpu.or(shared),
            controller_cpu: a.controller_cpu.or(shared),
        }
    }

    /// The options of one child: `--rt-fifo P` and `--mlockall`.
    pub fn child_args(&self, plant: bool) -> Vec<String> {
        let fifo = if plant {
            self.plant_fifo
        } else {
            self.controller_fifo
        };
        let mut args = Vec::new();
        if let Some(p) = fifo {
            args.extend(["--rt-fifo".to_owned(), p.to_string()]);
        }
        if self.mlockall {
            args.push("--mlockall".to_owned());
        }
        args
    }
}

/// Builds the scenario from the preset or file, then the flags.
pub fn build_scenario(a: &RunArgs) -> Result<Scenario> {
    let mut s = match &a.scenario {
        Some(p) => runtime::load_scenario(p)?,
        None => Scenario::paper(a.case, a.controller)?,
    };
    if let Some(d) = a.duration {
        s.duration_s = d.as_secs_f64();
    }
    if let Some(seed) = a.seed {
        s.seed = seed;
    }
    let f = &mut s.faults;
    let set = |dst: &mut f64, v: Option<f64>| {
        if let Some(v) = v {
            *dst = v;
        }
    };
    set(&mut f.measurement_latency.fixed_us, a.meas_latency_us);
    set(&mut f.measurement_latency.jitter_us, a.meas_jitter_us);
    set(&mut f.command_latency.fixed_us, a.cmd_latency_us);
    set(&mut f.command_latency.jitter_us, a.cmd_jitter_us);
    let jitter = match a.jitter {
        Some(JitterArg::Uniform) => Some(JitterKind::Uniform),
        Some(JitterArg::Exponential) => Some(JitterKind::Exponential),
        None => None,
    };
    for l in [&mut f.measurement_latency, &mut f.command_latency] {
        if let Some(j) = jitter {
            l.jitter = j;
        } else if l.jitter_us > 0.0 && l.jitter == JitterKind::None {
            l.jitter = JitterKind::Uniform;
        }
    }
    for (i, v) in [a.noise_angle, a.noise_rate, a.noise_cart, a.noise_cart_vel]
        .into_iter()
        .enumerate()
    {
        set(&mut f.noise.std[i], v);
    }
    set(&mut f.quantization.encoder_counts_per_rev, a.encoder_cpr);
    set(&mut f.quantization.cart_resolution_m, a.cart_resolution);
    set(&mut f.dropout.probability, a.dropout_prob);
    if let Some(b) = a.dropout_burst {
        f.dropout.burst = b;
    }
    if let Some(at_seq) = a.stall_at {
        f.stall = Some(common::faults::Stall {
            at_seq,
            ticks: a.stall_ticks.unwrap_or(1),
        });
    }
    if s.faults.any() {
        // Within the longest name a scenario file may give, which the children read back.
        const SUFFIX: &str = "+faults";
        let keep = MAX_NAME_CHARS - SUFFIX.len();
        s.name = format!("{}{SUFFIX}", s.name.chars().take(keep).collect::<String>());
    }
    let tick_ns = s.tick_ns();
    let safety = &mut s.safety;
    if let Some(d) = a.watchdog {
        safety.watchdog = d;
    }
    if let Some(n) = a.watchdog_cycles {
        safety.watchdog = Duration::from_nanos(u64::from(n).saturating_mul(tick_ns));
    }
    if let Some(m) = a.track_limit_m {
        safety.track_m = [-m, m];
    }
    set(&mut safety.force_limit_n, a.force_limit_n);
    set(&mut safety.fallen_angle_deg, a.fallen_angle_deg);
    if let Some(d) = a.trip_tail {
        safety.trip_tail = d;
    }
    safety.continue_after_trip |= a.continue_after_trip;
    s.validate()
        .context("after applying the command-line options")?;
    // What the children will read: refused here, not by them after the run has started.
    s.to_toml_checked()
        .context("after applying the command-line options")?;
    Ok(s)
}

/// The shortest `--startup-timeout`: the links come up in 19-74 ms with the release build
/// (BENCHMARKS.md, start-up) and in 106-129 ms with the debug build on the shared 2-core machine
/// while other builds ran; a timeout below 1 s (at least 8 times that) fails runs that are fine.
pub const MIN_STARTUP_TIMEOUT: Duration = Duration::from_secs(1);

/// The shortest `--status-every`: the terminal's status refreshes about once a second
/// (`status.rs`); a log line ten times as often is already more than anyone reads, and 0 s
/// printed one on every pass of the monitor's loop.
pub const MIN_STATUS_EVERY: Duration = Duration::from_millis(100);

/// Checks the options that are not part of the scenario (which [`build_scenario`] checks),
/// before anything is started or written.
fn check_options(a: &RunArgs) -> Result<()> {
    if a.startup_timeout < MIN_STARTUP_TIMEOUT {
        bail!(BadInput(format!(
            "--startup-timeout {}: must be at least {} (the links take up to about 130 ms to \
             come up; a shorter wait fails a run that is fine)",
            humantime::format_duration(a.startup_timeout),
            humantime::format_duration(MIN_STARTUP_TIMEOUT)
        )));
    }
    if a.status_every < MIN_STATUS_EVERY {
        bail!(BadInput(format!(
            "--status-every {}: must be at least {} (a status line on every pass of the \
             monitor's loop floods the log and takes the loop's time)",
            humantime::format_duration(a.status_every),
            humantime::format_duration(MIN_STATUS_EVERY)
        )));
    }
    let cpus = runtime::InForce::probe().affinity;
    for (option, cpu) in [
        ("--plant-cpu", a.plant_cpu),
        ("--controller-cpu", a.controller_cpu),
    ] {
        if let Some(c) = cpu
            && !cpus.is_empty()
            && !cpus.contains(&c)
        {
            bail!(BadInput(format!(
                "{option} {c}: not a CPU this run may use (it may use {cpus:?})"
            )));
        }
    }
    Ok(())
}

/// How long the monitor sleeps when every queue is empty.
const IDLE_POLL: Duration = Duration::from_micros(200);
/// The same in lockstep, where the taps hold 4096 samples of each link (more than 10 ms of a
/// run at full speed): each wake-up of the monitor takes a core from the plant or the
/// controller, so it wakes less often and takes more at once.
const LOCKSTEP_IDLE_POLL: Duration = Duration::from_millis(1);
/// How often the monitor looks for its links while they come up: often, since the plant's
/// first tick waits for the monitor's Ready (a look costs a few microseconds).
const LINK_POLL: Duration = Duration::from_micros(100);
/// How long a child gets to exit by itself, and again after SIGTERM, at the end of a run.
const CHILD_EXIT_GRACE: Duration = Duration::from_secs(3);
/// How often the monitor checks whether a child has died, whether data arrives or not.
const CHILD_CHECK: Duration = Duration::from_millis(20);
/// How long the monitor keeps recording after a child crashed, waiting for the plant's Stop.
const CRASH_GRACE: Duration = Duration::from_secs(1);
/// How often the resident memory of the processes is read.
const RESIDENT_EVERY: Duration = Duration::from_secs(1);
/// How long the children get to stop after a Ctrl-C or SIGTERM.
const STOP_GRACE: Duration = Duration::from_secs(5);

/// The newest truth received.
#[derive(Debug, Clone, Copy, Default)]
struct Last {
    tick: u64,
    t_ns: u64,
    missed: u64,
}

/// Takes every sample that has arrived on the four data links into `sink`, each stamped with
/// the time the monitor began reading its link in this pass (so every sample of a lockstep
/// batch has the same receive time); whether there was any.
fn drain(ports: &mut MonitorPorts, sink: &mut Sink, last: &mut Last) -> Result<bool> {
    let mut any = false;
    let mut now = now_ns();
    any |= ports
        .measurement
        .drain(|m| sink.take(Record::Measurement(*m, now)))?;
    now = now_ns();
    any |= ports.truth.drain(|t| {
        *last = Last {
            tick: t.seq,
            t_ns: t.t_ns,
            missed: t.missed_cycles,
        };
        sink.take(Record::Truth(*t, now));
    })?;
    now = now_ns();
    any |= ports
        .command
        .drain(|c| sink.take(Record::Command(*c, now)))?;
    now = now_ns();
    any |= ports
        .telemetry
        .drain(|t| sink.take(Record::Telemetry(*t, now)))?;
    Ok(any)
}

/// Where every received sample goes, in order: the analysis, the timing log, the recorder
/// (which writes what the recording mode keeps; the analysis and the timing log see all).
struct Sink {
    analysis: RunAnalysis,
    timing: TimingLog,
    recorder: Recorder,
    clock: Clock,
    mode: RecordMode,
}

impl Sink {
    /// The first write error of the recording or the timing log, naming the file.
    fn failure(&self) -> Option<String> {
        self.recorder
            .failure()
            .map(str::to_owned)
            .or_else(|| self.timing.failure())
    }

    fn take(&mut self, r: Record) {
        let samples = observe::timing::samples(&r, self.clock);
        self.timing.record_samples(&samples);
        self.analysis.push_timed(&r, &samples);
        if self.mode.keeps(&r) {
            self.recorder.push(r);
        }
    }
}

fn bin_path(dir: Option<&Path>, name: &str) -> Result<PathBuf> {
    let dir = match dir {
        Some(d) => d.to_path_buf(),
        None => std::env::current_exe()
            .context("locating the monitor binary")?
            .parent()
            .map(Path::to_path_buf)
            .context("the monitor binary has no directory")?,
    };
    let p = dir.join(name);
    if !p.exists() {
        // Nothing is started: bad input (exit 2), as a missing scenario file is.
        bail!(BadInput(format!(
            "{} not found: build every binary first (`cargo build --release --workspace`), or \
             pass --bin-dir",
            p.display()
        )));
    }
    Ok(p)
}

impl RunArgs {
    /// The limits these options ask for: `--max-missed-cycles`, `--max-dropped` and the fall.
    pub fn limits(&self) -> Limits {
        Limits {
            max_missed: self.max_missed_cycles,
            max_dropped: self.max_dropped,
            max_trips: Some(0),
            allow_trips: (!self.allow_trip.is_empty()).then(|| self.allow_trip.clone()),
            allow_fall: Some(self.allow_fall),
            ..Limits::default()
        }
    }
}

/// A trip rule by its name (`--allow-trip`).
fn parse_trip_rule(name: &str) -> Result<TripRule, String> {
    TripRule::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = TripRule::ALL.iter().map(|r| r.name()).collect();
        format!(
            "no trip rule is called {name:?}; the rules: {}",
            names.join(", ")
        )
    })
}

/// What a run is judged against and measured beside, beyond its options (`monitor soak`).
#[derive(Debug, Clone, Default)]
pub struct Extras {
    /// The limits of the verdict.
    pub limits: Limits,
    /// The bare loop measured just before, in the same sitting.
    pub baseline: Option<Baseline>,
    /// The competing load that runs beside the loop, described.
    pub load: Option<String>,
}

/// What a run ended with.
pub struct Outcome {
    /// The report.
    pub report: Report,
    /// Limits that were exceeded (exit code 3).
    pub violations: Vec<String>,
}

/// Every file `monitor run` writes into its output directory.
pub const RUN_FILES: [&str; 12] = [
    "run.mcap",
    "timing.hlog",
    "report.json",
    "report.md",
    "scenario.toml",
    "plant.json",
    "controller.json",
    "plant.log",
    "controller.log",
    "rig.json",
    "rig.log",
    "rig.addr",
];

/// Looks at `dir`, touching nothing: refuses one holding another run's files (any of
/// [`RUN_FILES`], or a temporary file of one) unless `force`; the names of the files that
/// [`prepare_out_dir`] is to remove.
fn other_runs_files(dir: &Path, force: bool) -> Result<Vec<String>> {
    if dir.exists() && !dir.is_dir() {
        bail!(BadInput(format!(
            "--out {}: is a file, not a directory",
            dir.display()
        )));
    }
    let mut found: Vec<String> = RUN_FILES
        .iter()
        .flat_map(|f| [(*f).to_owned(), format!("{f}.tmp")])
        .filter(|f| dir.join(f).exists())
        .collect();
    // The files of a split recording (`run-000.mcap`, …), and one's temporary file (a monitor
    // killed while opening it).
    found.extend(
        split_files_and_tmp(dir)
            .iter()
            .filter_map(|p| Some(p.file_name()?.to_string_lossy().into_owned())),
    );
    if !found.is_empty() && !force {
        bail!(BadInput(format!(
            "--out {} holds another run's files ({}): choose another --out, or pass --force \
             to remove them first",
            dir.display(),
            found.join(", ")
        )));
    }
    Ok(found)
}

/// Makes `dir` ready for a run, once the run may go ahead: removes `others` (another run's
/// files, found by [`other_runs_files`] with `--force`), so that none of them is left beside
/// the new ones, and creates `dir`. Other files are left alone.
fn prepare_out_dir(dir: &Path, others: &[String]) -> Result<()> {
    for f in others {
        let p = dir.join(f);
        std::fs::remove_file(&p).with_context(|| format!("removing {}", p.display()))?;
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}

/// Runs `monitor run`.
pub fn run(a: &RunArgs, shutdown: &Shutdown) -> Result<Outcome> {
    let extras = Extras {
        limits: a.limits(),
        ..Extras::default()
    };
    run_with(a, shutdown, &extras)
}

/// Runs as [`run`] does, judged against `extras.limits` and with its other facts in the report.
#[allow(clippy::too_many_lines)] // one linear sequence: start, wait, record, stop, report
pub fn run_with(a: &RunArgs, shutdown: &Shutdown, extras: &Extras) -> Result<Outcome> {
    // The start of the report's `startup_ms`.
    let started_ns = now_ns();
    let scenario = build_scenario(a)?;
    check_options(a)?;
    for off in scenario
        .safety
        .rules_off(scenario.steps(), scenario.tick_ns())
    {
        eprintln!("monitor: warning: SAFETY RULE OFF for the whole run: {off}");
    }
    let machine = runtime::Machine::probe();
    // Find both children before anything is written.
    let plant_bin = bin_path(a.bin_dir.as_deref(), "plant-proc")?;
    let controller_bin = bin_path(a.bin_dir.as_deref(), "controller-proc")?;
    let emulator_bin = (a.rig == RigChoice::Emulator)
        .then(|| bin_path(a.bin_dir.as_deref(), "rig-emulator"))
        .transpose()?;
    let prefix = a.prefix.clone().unwrap_or_else(link::fresh_run_id);
    let names = ServiceNames::new(&prefix).map_err(|e| BadInput(format!("--prefix: {e}")))?;
    // Read, not touched, until the prefix is this run's.
    let others = other_runs_files(&a.out, a.force)?;
    let link = Link::open("monitor")?;
    // A prefix held by a live run is refused before anything of this run exists: the other
    // run is not touched.
    link.claim(&names).map_err(|e| BadInput(e.to_string()))?;
    let mut ports =
        MonitorPorts::open(&link, &names, a.clock).context("opening the monitor's ports")?;
    // Two monitors started on one prefix at the same instant both got past the first check.
    link.claim(&names).map_err(|e| BadInput(e.to_string()))?;
    // Only now is anything written: a refused run leaves its --out as it found it.
    prepare_out_dir(&a.out, &others)?;
    let scenario_toml = scenario.to_toml_string();
    let scenario_path = a.out.join("scenario.toml");
    std::fs::write(&scenario_path, &scenario_toml)
        .with_context(|| format!("writing {}", scenario_path.display()))?;

    let wait = a.wait.unwrap_or(match a.clock {
        Clock::Realtime => Wait::Event,
        Clock::Lockstep => Wait::Spin,
    });
    let chunks = a
        .record
        .compression
        .unwrap_or(Chunks::default_for(a.clock == Clock::Lockstep));
    let meta = BTreeMap::from([
        ("scenario".to_owned(), scenario.name.clone()),
        (
            "case".to_owned(),
            scenario
                .case
                .map_or_else(|| "-".to_owned(), |c| c.to_string()),
        ),
        (
            "controller".to_owned(),
            scenario.controller.kind().name().to_owned(),
        ),
        ("seed".to_owned(), scenario.seed.to_string()),
        ("clock".to_owned(), a.clock.name().to_owned()),
        ("rig".to_owned(), a.rig.to_string()),
        ("controller_wait".to_owned(), wait.name().to_owned()),
        ("prefix".to_owned(), prefix.clone()),
        (
            "pendulum_hil_version".to_owned(),
            env!("CARGO_PKG_VERSION").to_owned(),
        ),
        (
            "payload_version".to_owned(),
            link::PAYLOAD_VERSION.to_string(),
        ),
        ("transport".to_owned(), link::TRANSPORT_VERSION.to_owned()),
        ("rate_hz".to_owned(), scenario.rate_hz.to_string()),
        ("duration_s".to_owned(), scenario.duration_s.to_string()),
        (RECORD_MODE_KEY.to_owned(), a.record.mode.name()),
        (COMPRESSION_KEY.to_owned(), chunks.name().to_owned()),
    ]);
    // Lockstep loses nothing: a writer that falls behind slows the loop down, through the
    // monitor's Block subscribers, down to the plant. Real time never waits for a disk.
    let when_full = match a.clock {
        Clock::Lockstep => WhenFull::Wait,
        Clock::Realtime => WhenFull::Drop,
    };
    let mcap_path = a.out.join("run.mcap");
    let recorder = Recorder::create_for_run(
        &mcap_path,
        meta,
        &scenario_toml,
        when_full,
        a.record.split,
        chunks,
    )?;
    let timing = TimingLog::create(&a.out.join("timing.hlog"), SystemTime::now())?;

    let rt = RtPlan::of(a);
    let spawn = |proc_name: &str, extra: &[String]| -> Result<ChildGuard> {
        let bin = if proc_name == "plant-proc" {
            &plant_bin
        } else {
            &controller_bin
        };
        let log_path = a
            .out
            .join(format!("{}.log", proc_name.trim_end_matches("-proc")));
        let log = std::fs::File::create(&log_path)
            .with_context(|| format!("creating {}", log_path.display()))?;
        let mut cmd = Command::new(bin);
        // Its own process group: a terminal's Ctrl-C reaches the monitor alone, which then
        // stops the plant (the master clock) first and the controller after it. Signalling
        // both at once races: a controller that stops first is "gone" to a running plant.
        std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
        cmd.arg("--prefix")
            .arg(&prefix)
            .arg("--scenario")
            .arg(&scenario_path)
            .arg("--clock")
            .arg(a.clock.name())
            .arg("--stats-out")
            .arg(
                a.out
                    .join(format!("{}.json", proc_name.trim_end_matches("-proc"))),
            )
            .args(extra)
            // Its parent-death signal: a monitor killed outright takes its children with it.
            .arg("--parent-pid")
            .arg(std::process::id().to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log);
        cmd.args(rt.child_args(proc_name == "plant-proc"));
        ChildGuard::spawn(proc_name, &mut cmd)
            .with_context(|| format!("starting {}", bin.display()))
    };
    // The stall, like every fault, reaches the controller through the scenario file.
    let mut ctrl_extra = vec![
        "--wait".to_owned(),
        wait.name().to_owned(),
        "--anticipate".to_owned(),
        a.anticipate.to_string(),
    ];
    if let Some(c) = rt.controller_cpu {
        ctrl_extra.extend(["--cpu".to_owned(), c.to_string()]);
    }
    // The emulator first: the plant opens its session when it starts.
    let emulator = emulator_bin
        .map(|bin| {
            start_emulator(
                &bin,
                &scenario_path,
                &a.out,
                a.startup_timeout,
                &rt.child_args(true),
            )
        })
        .transpose()?;
    let rig = emulator
        .as_ref()
        .map_or(a.rig.to_string(), |e| e.spec.to_string());
    let mut plant_extra = vec![
        "--expect-monitor".to_owned(),
        "--rig".to_owned(),
        rig.clone(),
        "--startup-timeout".to_owned(),
        humantime::format_duration(a.startup_timeout).to_string(),
    ];
    if let Some(c) = rt.plant_cpu {
        plant_extra.extend(["--cpu".to_owned(), c.to_string()]);
    }
    if a.clock == Clock::Lockstep && wait == Wait::Spin {
        plant_extra.extend(["--wait".to_owned(), Wait::Spin.name().to_owned()]);
    }
    let mut children = vec![
        spawn("controller-proc", &ctrl_extra)?,
        spawn("plant-proc", &plant_extra)?,
    ];

    // Wait until every link is up, then say so.
    let t_up = Instant::now();
    while !ports.all_up() {
        if let Some(text) = failed_children(&mut children, &a.out)? {
            bail!("{text}");
        }
        if shutdown.requested() {
            bail!("interrupted before the links came up");
        }
        if t_up.elapsed() > a.startup_timeout {
            bail!(
                "the links did not come up within {} (see {}/plant.log and controller.log)",
                humantime::format_duration(a.startup_timeout),
                a.out.display()
            );
        }
        std::thread::sleep(LINK_POLL);
    }
    // Every sample goes, in the order received, to the analysis, the timing log and the recorder.
    let mut sink = Sink {
        analysis: RunAnalysis::new(&scenario, a.clock),
        timing,
        recorder,
        clock: a.clock,
        mode: a.record.mode,
    };
    // The monitor's own events (real stamps, its own sequence numbers) come back through its
    // events subscriber and are recorded like everyone's.
    ports
        .events
        .publish(RunEventKind::Ready, 0, 0, "monitor ready")?;

    let steps = scenario.steps();
    let mut status = Status::new(
        a.no_progress,
        a.status_every,
        steps,
        scenario.tick_ns(),
        &scenario.safety,
    );
    // Resident memory of every process, at the start and (refreshed while they run) the end.
    let pids: Vec<(String, u32)> = children
        .iter()
        .filter_map(|c| Some((c.name().trim_end_matches("-proc").to_owned(), c.id()?)))
        .chain([("monitor".to_owned(), std::process::id())])
        .collect();
    let mut resident: BTreeMap<String, Resident> = pids
        .iter()
        .filter_map(|(n, pid)| {
            let kb = runtime::machine::resident_kb(*pid)?;
            Some((
                n.clone(),
                Resident {
                    start_kb: kb,
                    end_kb: kb,
                },
            ))
        })
        .collect();
    let mut resident_read = Instant::now();
    let mut last = Last::default();
    let mut forwarded_stop: Option<Instant> = None;
    let mut write_error: Option<String> = None;
    let mut idle_since = Instant::now();
    let mut crash: Option<String> = None;
    let mut children_checked = Instant::now();
    // Whether every child had exited at an earlier pass than this one.
    let mut all_exited = false;

    loop {
        let exited = all_exited;
        let mut any = drain(&mut ports, &mut sink, &mut last)?;
        ports.events.poll_with(|e| {
            sink.take(Record::Event(*e, now_ns()));
            any = true;
        })?;
        let Last {
            tick: last_tick,
            t_ns: last_t_ns,
            missed: last_missed,
        } = last;
        let plant_stopped = ports.events.news().stopped(Sender::Plant);
        sink.timing.tick(now_ns());
        status.update(&sink.analysis, last_tick, last_missed);
        if plant_stopped.is_none() && resident_read.elapsed() >= RESIDENT_EVERY {
            resident_read = Instant::now();
            for (n, pid) in &pids {
                if let (Some(r), Some(kb)) =
                    (resident.get_mut(n), runtime::machine::resident_kb(*pid))
                {
                    r.end_kb = kb;
                }
            }
        }
        // The children are checked at a fixed interval, busy or not: a dead child is noticed
        // within CHILD_CHECK even while the other one still sends.
        if crash.is_none() && children_checked.elapsed() >= CHILD_CHECK {
            children_checked = Instant::now();
            if let Some(text) = failed_children(&mut children, &a.out)? {
                // Informational, to the recording: a failed send must not hide the crash.
                let _ = ports
                    .events
                    .publish(RunEventKind::Fault, 0, last_t_ns, &text);
                crash = Some(text);
            }
            all_exited = children
                .iter_mut()
                .all(|c| matches!(c.try_wait(), Ok(Some(_))));
        }
        if any {
            idle_since = Instant::now();
        } else {
            sink.recorder.flush_batch();
            if exited {
                // Every child has exited, and this pass, begun after that was seen, found
                // nothing: nothing more can come. Without the plant's Stop (its events never
                // reached this subscriber) the run is incomplete, which is a failure, not a
                // reason to wait for ever (or, after SIGTERM, for STOP_GRACE).
                if plant_stopped.is_none() && crash.is_none() {
                    let text = "plant-proc exited, but its Stop never reached the monitor (its \
                                events were lost)"
                        .to_owned();
                    let _ = ports
                        .events
                        .publish(RunEventKind::Fault, 0, last_t_ns, &text);
                    crash = Some(text);
                }
                break;
            }
            if let Some(ticks) = plant_stopped {
                // The plant has stopped: finish once its last tick is in and nothing more will
                // come. That is so once the controller has stopped too: each child sends its
                // Stop after its last sample, and this pass, which found nothing, read every
                // queue after the pass that read the Stop. Without the controller's Stop, once
                // the queues have stayed empty for 50 ms.
                let controller_stopped = ports.events.news().stopped(Sender::Controller).is_some();
                if (last_tick + 1 >= ticks || ticks == 0)
                    && (controller_stopped || idle_since.elapsed() > Duration::from_millis(50))
                    || idle_since.elapsed() > Duration::from_secs(2)
                {
                    break;
                }
            }
            if crash.is_some() {
                // Keep what is still queued, and the plant's last ticks: when its controller
                // dies it finishes the tick it is in with zero force, publishes it, then Stop.
                let idle = idle_since.elapsed();
                if idle > Duration::from_millis(20)
                    && (plant_stopped.is_some() || idle > CRASH_GRACE)
                {
                    break;
                }
            }
            std::thread::sleep(match a.clock {
                Clock::Realtime => IDLE_POLL,
                Clock::Lockstep => LOCKSTEP_IDLE_POLL,
            });
        }
        // The first write error stops the run: nothing more could be recorded.
        if write_error.is_none()
            && let Some(e) = sink.failure()
        {
            write_error = Some(e);
        }
        if shutdown.requested() || write_error.is_some() {
            match forwarded_stop {
                None => {
                    let why = write_error.as_ref().map_or_else(
                        || "stop requested (Ctrl-C or SIGTERM)".to_owned(),
                        |e| format!("recording failed ({e})"),
                    );
                    let _ = ports.events.publish(
                        RunEventKind::Stop,
                        0,
                        last_t_ns,
                        &format!("monitor: {why}; stopping the plant"),
                    );
                    // Stop the plant; it publishes Stop, on which the controller stops too.
                    for c in children.iter().filter(|c| c.name() == "plant-proc") {
                        c.terminate();
                    }
                    forwarded_stop = Some(Instant::now());
                }
                // A child that does not stop within the grace period is killed below;
                // what was recorded so far is kept.
                Some(t) if t.elapsed() > STOP_GRACE => break,
                Some(_) => {}
            }
        }
    }
    status.finish();
    // The plant first (it is the master clock), then the controller, which stops on the
    // plant's Stop; each gets SIGTERM and then SIGKILL if it does not stop by itself. Every
    // queue is read meanwhile, so a child still sending (a lockstep tap flushed into a full
    // queue) finishes and exits instead of being stopped with its samples unsent.
    let mut statuses = Vec::new();
    for c in children.iter_mut().rev() {
        let pause = match a.clock {
            Clock::Realtime => IDLE_POLL,
            Clock::Lockstep => LOCKSTEP_IDLE_POLL,
        };
        let status = stop_reading(c, CHILD_EXIT_GRACE, pause, || {
            let mut any = drain(&mut ports, &mut sink, &mut last)?;
            ports.events.poll_with(|e| {
                sink.take(Record::Event(*e, now_ns()));
                any = true;
            })?;
            Ok(any)
        })?;
        statuses.push((c.name().to_owned(), status));
    }
    statuses.reverse();
    // A child that failed just before the loop ended (it published its Stop, then exited 1)
    // is a crash all the same. (The emulator is the rig: its loss is the supervisor's
    // `link_lost` trip, not a crash of the run.)
    if crash.is_none() {
        crash = failures(&statuses, &a.out);
        if let Some(text) = &crash {
            let _ = ports
                .events
                .publish(RunEventKind::Fault, 0, last.t_ns, text);
        }
    }
    // The rig's emulator last, once the plant has left it safe; its counters once it exited.
    let mut rig_emulator_stats = None;
    if let Some(mut e) = emulator {
        e.child.terminate();
        let status = e.child.wait_or_kill(CHILD_EXIT_GRACE);
        statuses.push(("rig-emulator".to_owned(), status));
        rig_emulator_stats = read_stats(&a.out.join("rig.json"));
    }
    // Every child has exited: this pass reads the last of what they sent.
    drain(&mut ports, &mut sink, &mut last)?;
    ports
        .events
        .poll_with(|e| sink.take(Record::Event(*e, now_ns())))?;
    let Sink {
        analysis,
        mut timing,
        mut recorder,
        ..
    } = sink;
    // A write error does not end the run's bookkeeping: everything that can still be written
    // is, and the first error is reported below.
    let timing_finished = timing.finish();
    // Everything is pushed: what the recorder dropped is final.
    recorder.flush_batch();
    let facts = RunFacts {
        rt_requested: format!(
            "fifo={:?} controller_fifo={:?} mlockall={} plant_cpu={:?} controller_cpu={:?}",
            rt.plant_fifo, rt.controller_fifo, rt.mlockall, rt.plant_cpu, rt.controller_cpu
        ),
        interrupted: shutdown.requested() && write_error.is_none(),
        crash: write_error.clone().or_else(|| crash.clone()),
        exits: statuses
            .iter()
            .map(|(n, s)| {
                (
                    n.clone(),
                    s.map_or_else(|| "killed".to_owned(), |s| s.to_string()),
                )
            })
            .collect(),
        plant_stats: read_stats::<PlantStats>(&a.out.join("plant.json")),
        controller_stats: read_stats::<ControllerStats>(&a.out.join("controller.json")),
        rig_emulator_stats,
        recorder_dropped: recorder.dropped(),
        machine: Some(machine),
        monitor_in_force: Some(runtime::InForce::probe()),
        resident,
        baseline: extras.baseline.clone(),
        load: extras.load.clone(),
        limits: Some(extras.limits.clone()),
    };
    recorder.metadata(PROVENANCE_METADATA_NAME, facts.to_metadata());
    let recorded = recorder.finish();

    let mut report = Report::build(&scenario, a.clock, &analysis.analysis(), Some(&facts));
    let violations = report
        .verdict
        .as_ref()
        .map(observe::verdict::Verdict::broken)
        .unwrap_or_default();
    // As late as can be: only writing the report itself comes after.
    let ended_ns = now_ns();
    if let Some((first, last)) = analysis.truth_stamps() {
        // In ms, to the microsecond.
        let ms = |from: u64, to: u64| (to.saturating_sub(from) / 1_000) as f64 / 1e3;
        report.startup_ms = Some(ms(started_ns, first));
        report.shutdown_ms = Some(ms(last, ended_ns));
    }
    let reported = report.write(&a.out);
    if let Some(e) = write_error {
        bail!(
            "{e}; the run was stopped at tick {}, the plant in its safe state; the files \
             in {} are readable up to the error (`monitor recover` finishes an unfinished \
             run.mcap)",
            last.tick,
            a.out.display()
        );
    }
    timing_finished?;
    recorded?;
    reported?;
    if let Some(c) = crash {
        bail!("{c}; what was recorded is in {}", a.out.display());
    }
    if a.clock == Clock::Lockstep
        && let Some(lost) = losses(&report.dropped)
    {
        bail!(
            "a lockstep run must lose nothing, but lost {lost}; what was recorded is in {}",
            a.out.display()
        );
    }
    Ok(Outcome { report, violations })
}

/// Stops `child` as `ChildGuard::stop` does (it gets `grace` to exit by itself, then SIGTERM
/// and `grace` again, then SIGKILL), calling `read` in between, which reads every queue and
/// says whether it found anything (it pauses `pause` after a pass that found nothing). The exit
/// status, or `None` if the child had to be killed.
fn stop_reading(
    child: &mut ChildGuard,
    grace: Duration,
    pause: Duration,
    mut read: impl FnMut() -> Result<bool>,
) -> Result<Option<std::process::ExitStatus>> {
    let mut since = Instant::now();
    let mut terminated = false;
    loop {
        if matches!(child.try_wait(), Ok(Some(_)) | Err(_)) {
            // Exited (or no longer waitable): `stop` reaps it and gives its status at once.
            return Ok(child.stop(Duration::ZERO));
        }
        let any = read()?;
        if since.elapsed() > grace {
            if terminated {
                return Ok(child.wait_or_kill(Duration::ZERO));
            }
            child.terminate();
            terminated = true;
            since = Instant::now();
        }
        if !any {
            std::thread::sleep(pause);
        }
    }
}

/// The links that lost anything, with their counts (`"3 on truth@monitor, 256 on
/// recorder_queue"`), or `None` if nothing was lost.
fn losses(dropped: &BTreeMap<String, u64>) -> Option<String> {
    let lost: Vec<String> = dropped
        .iter()
        .filter(|(_, n)| **n > 0)
        .map(|(link, n)| format!("{n} on {link}"))
        .collect();
    (!lost.is_empty()).then(|| lost.join(", "))
}

/// The children that exited with a failure, each named with how it ended and the last error
/// line of its log (routine status lines are left out: they would bury the cause); `None`
/// while every child runs or succeeded.
fn failed_children(children: &mut [ChildGuard], out: &Path) -> Result<Option<String>> {
    let mut exited = Vec::new();
    for c in children.iter_mut() {
        if let Some(status) = c.try_wait()? {
            exited.push((c.name().to_owned(), Some(status)));
        }
    }
    Ok(failures(&exited, out))
}

/// The children among `exited` (name, exit status; `None` if the monitor had to kill it)
/// that failed, described as by [`failed_children`].
fn failures(exited: &[(String, Option<std::process::ExitStatus>)], out: &Path) -> Option<String> {
    let failed: Vec<String> = exited
        .iter()
        .filter_map(|(name, status)| {
            let status = status.filter(|s| !s.success())?;
            let log = out.join(format!("{}.log", name.trim_end_matches("-proc")));
            Some(describe_exit(name, status, &log))
        })
        .collect();
    (!failed.is_empty()).then(|| failed.join("; "))
}

/// `"controller-proc was killed by signal 9 (SIGKILL) (log: DIR/controller.log)"`, or
/// `"plant-proc exited with code 1: plant-proc: error: ... (log: DIR/plant.log)"`: how the
/// child ended, then its last error line if its log has one.
fn describe_exit(name: &str, status: std::process::ExitStatus, log: &Path) -> String {
    let how = format!("{name} {}", runtime::describe_exit(status));
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let error = text
        .lines()
        .rev()
        .find(|l| l.contains(": error: "))
        .map(|l| format!(": {}", excerpt(l.trim(), 500)));
    format!(
        "{how}{} (log: {})",
        error.unwrap_or_default(),
        log.display()
    )
}

/// At most `max` bytes of `text` (cut at a character boundary, marked with `...`).
fn excerpt(text: &str, max: usize) -> String {
    if text.len() <= max {
        return text.to_owned();
    }
    let mut end = max;
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}...", &text[..end])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn losses_name_every_link_that_lost_anything() {
        let mut dropped = BTreeMap::from([
            ("truth@monitor".to_owned(), 0),
            ("recorder_queue".to_owned(), 0),
        ]);
        assert_eq!(losses(&dropped), None);
        dropped.insert("recorder_queue".to_owned(), 4605);
        dropped.insert("command@plant".to_owned(), 2);
        assert_eq!(
            losses(&dropped).as_deref(),
            Some("2 on command@plant, 4605 on recorder_queue")
        );
    }

    #[test]
    fn the_plant_and_the_controller_share_the_highest_cpu_only_when_there_are_two() {
        assert_eq!(default_shared_cpu(&[0, 1]), Some(1));
        assert_eq!(default_shared_cpu(&[2, 5, 3]), Some(5));
        // One CPU: pinning changes nothing; none known: nothing to pin to.
        assert_eq!(default_shared_cpu(&[0]), None);
        assert_eq!(default_shared_cpu(&[]), None);
    }
}
