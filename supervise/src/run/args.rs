//! The options of `monitor run` ([`RunArgs`]), checked ([`check_options`]) and turned into
//! what a run needs: the scenario with every fault and safety option applied
//! ([`build_scenario`]), the real-time plan for the children ([`RtPlan`]) and the limits the run
//! is judged against.

use crate::rig_choice::RigChoice;
use anyhow::{Context, Result, bail};
use common::control::ControllerKind;
use common::faults::JitterKind;
use common::safety::TripRule;
use common::scenario::{MAX_FILE_INTEGER, MAX_NAME_CHARS, Scenario};
use knobs::KnobArgs;
use link::protocol::remote::ControllerOn;
use link::{Clock, Wait};
use observe::BadInput;
use observe::limits::Limits;
use record::RecordArgs;
use runtime::RtArgs;
use std::path::PathBuf;
use std::time::Duration;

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
    /// drive it over UDP), serial-emulator (start rig-emulator --serial on a pseudo-terminal and
    /// drive it as a serial rig), udp://HOST:PORT or serial:PATH[?baud=N] (a rig or emulator
    /// already listening).
    #[arg(long, value_name = "RIG", default_value = "sim", value_parser = clap::value_parser!(RigChoice))]
    pub rig: RigChoice,
    /// The rig's calibration (rig.toml) for a rig that reports counts (serial:PATH; for
    /// serial-emulator, the built-in one by default): copied into the output directory and
    /// recorded with the run. See docs/rig-contract.md.
    #[arg(long, value_name = "FILE")]
    pub rig_calibration: Option<PathBuf>,
    /// Run the plant and the controller on a rig box: its `bridge serve` at this zenoh
    /// endpoint (tcp/HOST:7447). This host records, analyses and serves the live view; the
    /// rig and its calibration are the rig box's (docs/multi-host.md).
    #[arg(long, value_name = "ENDPOINT")]
    pub remote: Option<String>,
    /// With --remote: where the controller runs. rig-box: beside the plant, the loop on one
    /// host; workstation: here, beside the monitor (real time only), each measurement and its
    /// command crossing the network (the round trip then has a network segment).
    #[arg(long, value_enum, value_name = "HOST", default_value_t = ControllerOn::RigBox)]
    pub controller_on: ControllerOn,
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

    /// Jitter distribution of both links: uniform on [0, scale] or exponential with mean scale.
    #[arg(long, value_parser = knobs::parse_jitter, value_name = "uniform|exponential")]
    pub jitter: Option<JitterKind>,
    /// The fault and safety knobs (`common::knob`): one option each, from the knobs' table.
    #[command(flatten)]
    pub knobs: KnobArgs,
    /// Change a parameter during the run: NAME=VALUE@TIME, TIME in plant time (e.g. k1=2.5@1s,
    /// schedule.r_max=20@2s, force_limit=20@500ms). NAME is a gain of the controller (its field
    /// in the scenario's [controller], the LESO schedule as schedule.r_max and schedule.t_ramp)
    /// or a safety limit (force_limit [N], track_limit [m], fallen_angle [deg], watchdog [ms]),
    /// which may only be tightened. Applied before the tick at TIME (rounded up to a tick) and
    /// recorded as a param-change event; repeatable, at most 64.
    #[arg(long = "set", value_name = "NAME=VALUE@TIME", value_parser = super::params::parse_set)]
    pub set: Vec<super::params::SetArg>,
    /// Safety: a trip does not end the run: it goes on to its end with zero force (the free
    /// swing; `[safety] continue_after_trip`). The indexes stop at the trip either way.
    #[arg(long, conflicts_with = "trip_tail")]
    pub continue_after_trip: bool,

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
    /// Serve the run live over the Foxglove WebSocket protocol at ADDR (127.0.0.1:8765 when
    /// given alone): every link, the events as logs, the timing and the status, and the gains
    /// as parameters. Loopback unless told otherwise: whoever reaches the port can watch and
    /// move the controller. A slow viewer misses messages (counted), never the loop.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = live::DEFAULT_ADDR)]
    pub live: Option<std::net::SocketAddr>,
    /// With --live: hold the start until a viewer has subscribed, for up to this long (a
    /// lockstep run is over before a viewer could connect otherwise).
    #[arg(long, value_parser = humantime::parse_duration, value_name = "DURATION", requires = "live")]
    pub live_wait: Option<Duration>,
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

/// The plant's SCHED_FIFO priority in real time by default. Above the threaded interrupts of a
/// PREEMPT_RT kernel (50) and below the kernel's own watchdog and migration threads (99), where
/// rt-tests' cyclictest examples put the loop they measure; the controller runs one below, so
/// the plant, the master clock, preempts it.
pub const DEFAULT_PLANT_FIFO: u8 = 80;

pub use runtime::machine::default_shared_cpu;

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

    /// The real-time options of the plant (`plant`) or of the controller, as each child takes
    /// them: its priority, mlockall, and its CPU.
    pub fn rt_args(&self, plant: bool) -> RtArgs {
        let (fifo, cpu) = if plant {
            (self.plant_fifo, self.plant_cpu)
        } else {
            (self.controller_fifo, self.controller_cpu)
        };
        RtArgs {
            rt_fifo: fifo,
            mlockall: self.mlockall,
            cpus: cpu.into_iter().collect(),
        }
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
    a.knobs
        .apply(&mut s, a.jitter.unwrap_or(JitterKind::Uniform));
    // --jitter sets both links; a jitter scale without a distribution (here or in the file) is
    // uniform.
    for l in [
        &mut s.faults.measurement_latency,
        &mut s.faults.command_latency,
    ] {
        if let Some(j) = a.jitter {
            l.jitter = j;
        } else if l.jitter_us > 0.0 && l.jitter == JitterKind::None {
            l.jitter = JitterKind::Uniform;
        }
    }
    if s.faults.any() {
        // Within the longest name a scenario file may give, which the children read back.
        const SUFFIX: &str = "+faults";
        let keep = MAX_NAME_CHARS - SUFFIX.len();
        s.name = format!("{}{SUFFIX}", s.name.chars().take(keep).collect::<String>());
    }
    s.safety.continue_after_trip |= a.continue_after_trip;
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
pub(super) fn check_options(a: &RunArgs) -> Result<()> {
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
    if a.remote.is_some()
        && (a.rig != RigChoice::Spec(rig::RigSpec::Sim) || a.rig_calibration.is_some())
    {
        bail!(BadInput(
            "--remote with --rig or --rig-calibration: the rig of a remote run is the rig box's \
             (bridge serve --rig ... --rig-calibration ...)"
                .to_owned()
        ));
    }
    if a.controller_on == ControllerOn::Workstation {
        if a.remote.is_none() {
            bail!(BadInput(
                "--controller-on workstation without --remote: the controller is on this host \
                 anyway; --remote names the rig box that runs the plant"
                    .to_owned()
            ));
        }
        if a.clock == Clock::Lockstep {
            bail!(BadInput(
                "--controller-on workstation with --clock lockstep: every tick would wait a \
                 network round trip; run lockstep with the controller on the rig box"
                    .to_owned()
            ));
        }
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
