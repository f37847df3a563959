//! `plant-proc`: the plant of a pendulum-hil run, as a process.
//!
//! It drives a [`rig::Rig`] (the simulated cart-pole [`rig::SimRig`], later perhaps a real
//! driver) tick by tick, publishes a `Measurement` and a `PlantTruth` per tick and applies the
//! controller's `ForceCommand`s, over the services of one run prefix (see ARCHITECTURE.md):
//!
//! * [`lockstep`]: each tick waits for its answers, bit-identical to `common::sim::simulate`;
//! * [`realtime`]: ticks on absolute deadlines and never waits for the controller.
//!
//! Start-up: open the ports, wait for the controller's `Ready` (and the monitor's with
//! `--expect-monitor`), publish `Start`, loop; at the end or on SIGINT/SIGTERM publish `Stop`
//! (`value` = ticks finished) and write the `--stats-out` file ([`stats::Stats`]).
//!
//! Depends on `common` (the loop), `link` (the only transport) and `runtime` (clock, pacing,
//! real-time settings, signals); it holds no control math and names no iceoryx2 type.

pub mod cli;
pub mod lockstep;
pub mod ports;
pub mod realtime;
pub mod report;
pub mod rig;
pub mod stats;

use anyhow::{Context, Result, bail};
use common::scenario::Scenario;
use link::{Link, RunEventKind, ServiceNames};
use runtime::{Shutdown, duration_ns, now_ns};
use std::time::Duration;

use cli::{Args, Clock, Wait};
use lockstep::End;
use ports::Ports;
use report::Progress;
use rig::SimRig;
use stats::{EndKind, Stats};

/// Poll interval while waiting for the peers' Ready.
const STARTUP_POLL: Duration = Duration::from_millis(1);

/// The validated inputs of a run. Failing to build them is a usage error (exit code 2).
#[derive(Debug, Clone)]
pub struct Inputs {
    /// The scenario.
    pub scenario: Scenario,
    /// The run's service names.
    pub names: ServiceNames,
}

impl Inputs {
    /// Loads the scenario and checks the prefix.
    pub fn from_args(args: &Args) -> Result<Self> {
        Ok(Self {
            scenario: runtime::load_scenario(&args.scenario)?,
            names: ServiceNames::new(&args.prefix).context("--prefix")?,
        })
    }
}

/// Runs the plant: applies the real-time settings, opens the ports, runs the session, then
/// publishes `Stop` and writes the stats file, also after a failure.
pub fn run(args: &Args, inputs: &Inputs, shutdown: &Shutdown) -> Result<()> {
    let rt = args.rt.request().apply();
    for w in &rt.warnings {
        eprintln!("plant-proc: warning: {w}");
    }
    let link = Link::open("plant").context("opening the iceoryx2 node")?;
    let listen = args.clock == Clock::Lockstep && args.wait != Wait::Spin;
    let mut ports = Ports::open(&link, &inputs.names, args.clock, listen, args.peer_timeout)?;
    let mut progress = Progress::default();
    let result = session(args, inputs, &mut ports, shutdown, &mut progress);

    let t_ns = progress.ticks.saturating_sub(1) * inputs.scenario.tick_ns();
    let (end, error) = match &result {
        Ok(End::Finished) => (EndKind::Finished, None),
        Ok(End::Interrupted) => (EndKind::Interrupted, None),
        Err(e) => (EndKind::Error, Some(format!("{e:#}"))),
    };
    if let Some(e) = &error {
        // Best effort: the failure itself is reported by the caller.
        let _ = ports.publish(RunEventKind::Fault, 0, t_ns, e);
    }
    let text = format!("plant stopped: {end:?} after {} ticks", progress.ticks).to_lowercase();
    let stopped = ports.publish(RunEventKind::Stop, progress.ticks, t_ns, &text);
    let written = args.stats_out.as_deref().map_or(Ok(()), |path| {
        runtime::write_json(
            path,
            &Stats {
                process: "plant",
                clock: args.clock,
                rt,
                ticks: progress.ticks,
                missed_cycles: progress.missed_cycles,
                overruns: progress.overruns,
                links: ports.counters(),
                wall_s: progress.wall_s(),
                end,
                error,
            },
        )
        .with_context(|| format!("writing the statistics to {}", path.display()))
    });
    result?;
    stopped?;
    written
}

/// Waits for the peers, publishes `Start` and runs the loop of the chosen clock.
fn session(
    args: &Args,
    inputs: &Inputs,
    ports: &mut Ports,
    shutdown: &Shutdown,
    progress: &mut Progress,
) -> Result<End> {
    if !wait_ready(ports, args.expect_monitor, args.startup_timeout, shutdown)? {
        return Ok(End::Interrupted);
    }
    let s = &inputs.scenario;
    ports.publish(RunEventKind::Start, s.steps() + 1, 0, &s.name)?;
    match args.clock {
        Clock::Lockstep => {
            let opts = lockstep::Options {
                wait: args.wait,
                notify_measurements: args.notify_measurements,
                peer_timeout: args.peer_timeout,
                tick_ns: s.tick_ns(),
            };
            lockstep::run(&mut SimRig::new(s), ports, &opts, shutdown, progress)
        }
        Clock::Realtime => {
            let opts = realtime::Options {
                sleep: args.sleep(),
                poll_ns: args.poll_us.saturating_mul(1_000),
            };
            realtime::run(&mut SimRig::realtime(s), ports, s, opts, shutdown, progress)
        }
    }
}

/// Waits for the controller's Ready (and the monitor's); `false` on shutdown.
fn wait_ready(
    ports: &mut Ports,
    expect_monitor: bool,
    timeout: Duration,
    shutdown: &Shutdown,
) -> Result<bool> {
    let deadline = now_ns().saturating_add(duration_ns(timeout));
    loop {
        // Attaches the command subscriber to the controller's publisher as early as possible.
        ports.command.publisher_count();
        ports.poll_events()?;
        let p = ports.peers;
        if p.controller_ready && (p.monitor_ready || !expect_monitor) {
            return Ok(true);
        }
        if shutdown.requested() {
            return Ok(false);
        }
        if now_ns() > deadline {
            let mut missing = Vec::new();
            if !p.controller_ready {
                missing.push("the controller");
            }
            if expect_monitor && !p.monitor_ready {
                missing.push("the monitor");
            }
            bail!(
                "no Ready from {} within {} on prefix '{}' (--startup-timeout)",
                missing.join(" and "),
                humantime::format_duration(timeout),
                ports.events_rx.service().trim_end_matches("/events"),
            );
        }
        std::thread::sleep(STARTUP_POLL);
    }
}
