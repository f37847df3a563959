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

use anyhow::{Result, bail};
use link::child::{self, Child, Inputs, Outcome, STARTUP_POLL, Stop};
use link::protocol::{ControllerPorts, ControllerStats, StopReason};
use link::{Link, LinkError, RunEventKind, Sender};
use runtime::{RtApplied, Shutdown, duration_ns, now_ns};
use std::time::Duration;

use cli::Args;
use serve::Counts;

/// Loads the scenario and checks the prefix (`link::child::ChildArgs::inputs`).
pub fn inputs(args: &Args) -> Result<Inputs> {
    args.run.inputs()
}

/// The controller's own part of its life cycle (`link::child::run`): its command line, its
/// inputs and what it counted.
struct Controller<'a>(&'a Args, &'a Inputs, Counts);

impl Child for Controller<'_> {
    type Ports = ControllerPorts;

    /// Waits for the plant, publishes Ready and serves.
    fn session(&mut self, ports: &mut ControllerPorts, shutdown: &Shutdown) -> Result<StopReason> {
        if !wait_for_plant(ports, self.0.run.startup_timeout, shutdown)? {
            return Ok(StopReason::Shutdown);
        }
        let Controller(args, inputs, counts) = self;
        ports
            .events
            .publish(RunEventKind::Ready, 0, 0, "controller ready")?;
        let opts = serve::Options {
            clock: args.run.clock,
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

    fn open(&self, link: &Link) -> Result<ControllerPorts, LinkError> {
        let Controller(a, inputs, _) = self;
        ControllerPorts::open(link, &inputs.names, a.run.clock, a.wait, a.run.peer_timeout)
    }

    /// A send given up on a stop request (a dead monitor's full queue) is an interruption.
    fn interruption(&self, e: &anyhow::Error, shutdown: &Shutdown) -> Option<StopReason> {
        (shutdown.requested() && link::protocol::interrupted(e.chain()))
            .then_some(StopReason::Shutdown)
    }

    fn stop(&self, _: &Outcome<Self>) -> Stop {
        let Controller(.., counts) = self;
        let answered = counts.answered;
        Stop {
            value: answered,
            t_ns: 0,
            text: format!("controller stopped after {answered} answers"),
        }
    }

    fn stats(
        &self,
        rt: RtApplied,
        ports: &ControllerPorts,
        outcome: Outcome<Self>,
    ) -> ControllerStats {
        let Controller(args, _, counts) = self;
        ControllerStats {
            process: Sender::Controller.name().to_owned(),
            clock: args.run.clock,
            rt,
            answered: counts.answered,
            flagged_missed: counts.flagged_missed,
            links: ports.counters(),
            stop: outcome.end,
            error: outcome.error,
        }
    }
}

/// Runs the controller: applies the real-time settings, opens the ports, waits for the plant,
/// serves, then publishes `Stop` and writes the stats file, also after a failure
/// (`link::child::run`).
pub fn run(args: &Args, inputs: &Inputs, shutdown: &Shutdown) -> Result<()> {
    let controller = Controller(args, inputs, Counts::default());
    child::run(
        controller,
        &args.run.rt,
        args.run.stats_out.as_deref(),
        shutdown,
    )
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
