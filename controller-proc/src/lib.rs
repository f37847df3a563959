//! `controller-proc`: the controller of a pendulum-hil run, as a process.
//!
//! It answers every `Measurement` from `plant-proc` with a `ForceCommand` and a `Telemetry`,
//! through `common::sim::ControllerLoop` built from the scenario (see [`serve`]), over the
//! services of one run prefix (see ARCHITECTURE.md).
//!
//! Start-up: open the ports; once the measurement subscriber sees the plant's publisher
//! (`publisher_count() >= 1`, which attaches it), publish `Ready` (code 2). Stop on the plant's
//! `Stop`, when the plant's measurement publisher is gone, or on SIGINT/SIGTERM: publish `Stop`
//! (code 2, `value` = measurements answered) and write the `--stats-out` file
//! (`link::protocol::ControllerStats`).
//!
//! Depends on `common` (the controller), `link` (the only transport) and `runtime` (clock,
//! real-time settings, signals); it holds no control math and names no iceoryx2 type.

pub mod anticipate;
pub mod cli;
pub mod serve;
pub mod stall;

use anyhow::{Context, Result, bail};
use common::scenario::Scenario;
use link::protocol::{ControllerPorts, ControllerStats, StopReason};
use link::{Link, RunEventKind, Sender, ServiceNames};
use runtime::{Shutdown, duration_ns, now_ns};
use std::time::Duration;

use cli::Args;
use serve::Counts;

/// Poll interval while waiting for the plant: short, since the plant's first tick waits for
/// the Ready that follows (a look at the links costs a few microseconds).
const STARTUP_POLL: Duration = Duration::from_micros(100);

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

/// Runs the controller: applies the real-time settings, opens the ports, waits for the plant,
/// serves, then publishes `Stop` and writes the stats file, also after a failure.
pub fn run(args: &Args, inputs: &Inputs, shutdown: &Shutdown) -> Result<()> {
    let rt = args.rt.request().apply();
    for w in &rt.warnings {
        eprintln!("controller-proc: warning: {w}");
    }
    let link = Link::open("controller").context("opening the iceoryx2 node")?;
    let mut ports = ControllerPorts::open(
        &link,
        &inputs.names,
        args.clock,
        args.wait,
        args.peer_timeout,
    )
    .context("opening the controller's ports")?;
    ports.abort_sends_on(shutdown);
    let mut counts = Counts::default();
    let result = session(args, inputs, &mut ports, shutdown, &mut counts).or_else(|e| {
        // A send given up on a stop request (a dead monitor's full queue) is an interruption.
        if shutdown.requested() && link::protocol::interrupted(e.chain()) {
            Ok(StopReason::Shutdown)
        } else {
            Err(e)
        }
    });

    let error = result.as_ref().err().map(|e| format!("{e:#}"));
    if let Some(e) = &error {
        // Best effort: the failure itself is reported by the caller.
        let _ = ports.events.publish(RunEventKind::Fault, 0, 0, e);
    }
    let stop = result.as_ref().ok().copied();
    let text = format!("controller stopped after {} answers", counts.answered);
    let stopped = ports
        .events
        .publish(RunEventKind::Stop, counts.answered, 0, &text)
        .context("publishing the stop event");
    let written = args.stats_out.as_deref().map_or(Ok(()), |path| {
        runtime::write_json(
            path,
            &ControllerStats {
                process: Sender::Controller.name().to_owned(),
                clock: args.clock,
                rt,
                answered: counts.answered,
                flagged_missed: counts.flagged_missed,
                links: ports.counters(),
                stop,
                error,
            },
        )
        .with_context(|| format!("writing the statistics to {}", path.display()))
    });
    result?;
    stopped?;
    written
}

/// Waits for the plant, publishes Ready and serves.
fn session(
    args: &Args,
    inputs: &Inputs,
    ports: &mut ControllerPorts,
    shutdown: &Shutdown,
    counts: &mut Counts,
) -> Result<StopReason> {
    if !wait_for_plant(ports, args.startup_timeout, shutdown)? {
        return Ok(StopReason::Shutdown);
    }
    ports
        .events
        .publish(RunEventKind::Ready, 0, 0, "controller ready")?;
    let opts = serve::Options {
        clock: args.clock,
        wait: args.wait,
        // The flags override the scenario's stall.
        stall: args.stall().or(inputs.scenario.faults.stall),
        anticipate: args.anticipate,
    };
    let served = serve::serve(ports, &inputs.scenario, &opts, shutdown, counts);
    // Lockstep: what the telemetry tap still holds reaches the monitor before the controller's Stop.
    let flushed = ports.flush_taps();
    served.and_then(|reason| flushed.map(|()| reason).map_err(Into::into))
}

/// Waits until the measurement subscriber has a publisher (and is attached to it); `false` on
/// shutdown.
fn wait_for_plant(
    ports: &mut ControllerPorts,
    timeout: Duration,
    shutdown: &Shutdown,
) -> Result<bool> {
    let deadline = now_ns().saturating_add(duration_ns(timeout));
    while ports.measurement.publisher_count() == 0 {
        ports.events.poll()?;
        if shutdown.requested() {
            return Ok(false);
        }
        if now_ns() > deadline {
            bail!(
                "no plant publishes on '{}' within {} (--startup-timeout)",
                ports.measurement.service(),
                humantime::format_duration(timeout)
            );
        }
        std::thread::sleep(STARTUP_POLL);
    }
    // The plant opens its events publisher before its measurement publisher: attach to it now,
    // or a Stop sent before the next poll would be lost if the plant exits right after it.
    ports.events.rx().publisher_count();
    Ok(true)
}
