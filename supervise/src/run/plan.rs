//! What a run is to do, decided once from its options before anything is touched
//! ([`Plan::new`]): the later phases read the plan, not the options.

use super::args::{RtPlan, RunArgs, build_scenario, check_options};
use crate::rig_choice::{Line, RigChoice};
use anyhow::{Context, Result, bail};
use common::scenario::Scenario;
use link::protocol::remote::ControllerOn;
use link::{Clock, ServiceNames, Wait};
use observe::BadInput;
use record::{COMPRESSION_KEY, Chunks, RECORD_MODE_KEY, RecordMode, RunMetadata, WhenFull};
use rig::calibration::Calibration;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How long the monitor sleeps when every queue is empty.
const IDLE_POLL: Duration = Duration::from_micros(200);
/// The same in lockstep, where the taps hold 4096 samples of each link (more than 10 ms of a
/// run at full speed): each wake-up of the monitor takes a core from the plant or the
/// controller, so it wakes less often and takes more at once.
const LOCKSTEP_IDLE_POLL: Duration = Duration::from_millis(1);

/// The programs a run starts, found before anything is written.
#[derive(Debug, Clone)]
pub struct Bins {
    /// `plant-proc`.
    pub plant: PathBuf,
    /// `controller-proc`.
    pub controller: PathBuf,
    /// `rig-emulator`, with `--rig emulator`.
    pub emulator: Option<PathBuf>,
    /// `bridge`, with `--remote`.
    pub bridge: Option<PathBuf>,
}

/// `--live`: where, and whether the start waits for a viewer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LivePlan {
    /// The address served.
    pub addr: std::net::SocketAddr,
    /// Hold the start until a viewer has subscribed, for up to this long (`--live-wait`).
    pub wait: Option<Duration>,
}

/// What a run is to do; see the module docs.
#[derive(Debug)]
pub struct Plan {
    /// The scenario, every option applied, checked.
    pub scenario: Scenario,
    /// The clock.
    pub clock: Clock,
    /// The rig (`--rig`).
    pub rig: RigChoice,
    /// The rig's calibration and its text (`--rig-calibration` as read, verbatim, or the serial
    /// emulator's built-in one), for a rig that reports counts: written to the output directory
    /// and attached to the recording as `rig.toml`.
    pub calibration: Option<(Calibration, String)>,
    /// The output directory.
    pub out: PathBuf,
    /// Whether another run's files in it are removed (`--force`) instead of refused.
    pub force: bool,
    /// The services of the run (its prefix: `--prefix`, or a fresh run id).
    pub names: ServiceNames,
    /// How the controller waits for measurements.
    pub wait: Wait,
    /// Whether the controller wakes on the clock before a measurement is due (`--anticipate`).
    pub anticipate: bool,
    /// What is recorded (every sample, decimated, timing only).
    pub record_mode: RecordMode,
    /// The recording's rotation (`--split`).
    pub split: Option<Duration>,
    /// The recording's chunk compression.
    pub chunks: Chunks,
    /// What the recorder does when its queue is full.
    pub when_full: WhenFull,
    /// The real-time settings of the children.
    pub rt: RtPlan,
    /// The programs to start.
    pub bins: Bins,
    /// How long the links get to come up.
    pub startup_timeout: Duration,
    /// No progress bar and no status lines (`--no-progress`).
    pub quiet: bool,
    /// How often a plain status line is printed (`--status-every`).
    pub status_every: Duration,
    /// The live view (`--live`), if asked for.
    pub live: Option<LivePlan>,
    /// The parameter changes of `--set`, checked, with their ticks (`params.rs`).
    pub changes: Vec<common::params::ParamChange>,
    /// The rig box (`--remote`): the children run there, behind `bridge`.
    pub remote: Option<RemotePlan>,
}

/// A run whose plant is on a rig box.
#[derive(Debug, Clone)]
pub struct RemotePlan {
    /// The rig box's `bridge serve` endpoint (`--remote`).
    pub endpoint: String,
    /// Where the controller runs (`--controller-on`).
    pub controller_on: ControllerOn,
}

/// The name of the rig's calibration in the output directory and in `run.mcap`.
pub const RIG_CALIBRATION_FILE: &str = record::RIG_CALIBRATION_ATTACHMENT;

impl Plan {
    /// Checks the options `a` (bad input is a [`BadInput`]: exit code 2), warns of every safety
    /// rule that is off, finds the programs and decides the rest; touches nothing.
    pub fn new(a: &RunArgs) -> Result<Self> {
        let scenario = build_scenario(a)?;
        check_options(a)?;
        let changes = super::params::plan_changes(&scenario, &a.set)?;
        let calibration = calibration(a, &scenario)?;
        for off in scenario
            .safety
            .rules_off(scenario.steps(), scenario.tick_ns())
        {
            eprintln!("monitor: warning: SAFETY RULE OFF for the whole run: {off}");
        }
        let bins = Bins {
            plant: bin_path(a.bin_dir.as_deref(), "plant-proc")?,
            controller: bin_path(a.bin_dir.as_deref(), "controller-proc")?,
            emulator: matches!(a.rig, RigChoice::Emulator(_))
                .then(|| bin_path(a.bin_dir.as_deref(), "rig-emulator"))
                .transpose()?,
            bridge: a
                .remote
                .is_some()
                .then(|| bin_path(a.bin_dir.as_deref(), "bridge"))
                .transpose()?,
        };
        let prefix = a.prefix.clone().unwrap_or_else(link::fresh_run_id);
        let names = ServiceNames::new(&prefix).map_err(|e| BadInput(format!("--prefix: {e}")))?;
        Ok(Self {
            scenario,
            clock: a.clock,
            rig: a.rig.clone(),
            calibration,
            out: a.out.clone(),
            force: a.force,
            names,
            wait: a.wait.unwrap_or(match a.clock {
                Clock::Realtime => Wait::Event,
                Clock::Lockstep => Wait::Spin,
            }),
            anticipate: a.anticipate,
            record_mode: a.record.mode,
            split: a.record.split,
            chunks: a
                .record
                .compression
                .unwrap_or(Chunks::default_for(a.clock == Clock::Lockstep)),
            // Lockstep loses nothing: a writer that falls behind slows the loop down, through
            // the monitor's Block subscribers, down to the plant. Real time never waits for a
            // disk.
            when_full: match a.clock {
                Clock::Lockstep => WhenFull::Wait,
                Clock::Realtime => WhenFull::Drop,
            },
            rt: RtPlan::of(a),
            bins,
            startup_timeout: a.startup_timeout,
            quiet: a.no_progress,
            status_every: a.status_every,
            live: a.live.map(|addr| LivePlan {
                addr,
                wait: a.live_wait,
            }),
            changes,
            remote: a.remote.clone().map(|endpoint| RemotePlan {
                endpoint,
                controller_on: a.controller_on,
            }),
        })
    }

    /// The recording's attachments beside the scenario: the rig's calibration, if given.
    pub fn attachments(&self) -> Vec<record::Attachment> {
        self.calibration
            .iter()
            .map(|(_, text)| record::Attachment {
                name: RIG_CALIBRATION_FILE.to_owned(),
                media_type: record::RIG_CALIBRATION_MEDIA_TYPE.to_owned(),
                data: text.as_bytes().to_vec(),
            })
            .collect()
    }

    /// The run's prefix.
    pub fn prefix(&self) -> &str {
        self.names.prefix()
    }

    /// How long the monitor sleeps after a pass that found nothing.
    pub fn idle_poll(&self) -> Duration {
        match self.clock {
            Clock::Realtime => IDLE_POLL,
            Clock::Lockstep => LOCKSTEP_IDLE_POLL,
        }
    }

    /// The run's metadata, the first record of its recording.
    pub fn metadata(&self) -> RunMetadata {
        let s = &self.scenario;
        let mut m = RunMetadata::from([
            ("scenario".to_owned(), s.name.clone()),
            (
                "case".to_owned(),
                s.case.map_or_else(|| "-".to_owned(), |c| c.to_string()),
            ),
            (
                "controller".to_owned(),
                s.controller.kind().name().to_owned(),
            ),
            ("seed".to_owned(), s.seed.to_string()),
            ("clock".to_owned(), self.clock.name().to_owned()),
            (
                "rig".to_owned(),
                self.remote.as_ref().map_or_else(
                    || self.rig.to_string(),
                    |r| format!("remote:{}", r.endpoint),
                ),
            ),
            ("controller_wait".to_owned(), self.wait.name().to_owned()),
            ("prefix".to_owned(), self.prefix().to_owned()),
            (
                "pendulum_hil_version".to_owned(),
                env!("CARGO_PKG_VERSION").to_owned(),
            ),
            (
                "payload_version".to_owned(),
                link::PAYLOAD_VERSION.to_string(),
            ),
            ("transport".to_owned(), link::TRANSPORT_VERSION.to_owned()),
            ("rate_hz".to_owned(), s.rate_hz.to_string()),
            ("duration_s".to_owned(), s.duration_s.to_string()),
            (RECORD_MODE_KEY.to_owned(), self.record_mode.name()),
            (COMPRESSION_KEY.to_owned(), self.chunks.name().to_owned()),
        ]);
        if let Some(r) = &self.remote {
            // The children's host was another: an offline fold leaves out what compares the
            // two clocks, as the live one did (`observe::timing::crosses_hosts`).
            m.insert(record::REMOTE_KEY.to_owned(), r.endpoint.clone());
            m.insert(
                "controller_on".to_owned(),
                r.controller_on.name().to_owned(),
            );
        }
        m
    }
}

/// `name` in `dir`, or beside the monitor's binary; refused if it does not exist.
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

/// The run's calibration (`rig::calibration::for_run`): `--rig-calibration`, or the serial
/// emulator's built-in one; bad input when the rig and the option do not go together.
fn calibration(a: &RunArgs, scenario: &Scenario) -> Result<Option<(Calibration, String)>> {
    let fallback = (a.rig == RigChoice::Emulator(Line::Serial)).then(Calibration::default);
    rig::calibration::for_run(
        &a.rig,
        a.rig.needs_calibration(),
        a.rig_calibration.as_deref(),
        fallback,
        &scenario.safety,
    )
    .map_err(|e| BadInput(e).into())
}
