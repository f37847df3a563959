//! `plant-proc`: the plant of a pendulum-hil run, as a process.
//!
//! It drives a `common::sim::PlantLoop` around a `common::rig::Rig` chosen by `--rig` (`sim`,
//! the simulated cart-pole; or `udp://ADDR`, `rig::UdpRig` talking to a rig's microcontroller or
//! to `rig-emulator`) tick by tick, publishes a `Measurement` and a `PlantTruth` per
//! tick and applies the controller's `ForceCommand`s, over the services of one run prefix (see
//! ARCHITECTURE.md):
//!
//! * [`lockstep`]: each tick waits for its answers, bit-identical to `common::sim::simulate`;
//! * [`realtime`]: ticks on absolute deadlines and never waits for the controller.
//!
//! The safety supervisor (`common::safety`) guards every rig in both loops. A trip is
//! published as a `Trip` event the tick it happens; a controller that stopped or died trips it
//! at the next tick (rule `controller_lost`); whatever ends the run, the rig is left with zero
//! force and its safe stop.
//!
//! Start-up: open the ports, wait for the controller's `Ready` (and the monitor's with
//! `--expect-monitor`), publish `Start`, loop; at the end or on SIGINT/SIGTERM publish `Stop`
//! (`value` = ticks finished) and write the `--stats-out` file (`link::protocol::PlantStats`).
//!
//! Depends on `common` (the loop), `link` (the only transport), `rig` (the wire driver) and
//! `runtime` (clock, pacing, real-time settings, signals); it holds no control math and names
//! no iceoryx2 type.

pub mod cli;
pub mod lockstep;
pub mod peers;
pub mod realtime;
pub mod report;

use anyhow::{Context, Result, bail};
use common::rig::{Rig, SimRig};
use common::sim::{PlantLoop, Timebase};
use link::child::{self, Child, Inputs, Outcome, STARTUP_POLL, Stop};
use link::protocol::{EndKind, PlantPorts, PlantStats};
use link::{Clock, Link, LinkError, RunEventKind, Sender};
use rig::calibration::Calibration;
use rig::{Pacing, RigSpec};
use runtime::{RtApplied, Shutdown, duration_ns, now_ns};
use std::time::Duration;

use cli::Args;
use lockstep::End;
use peers::Peers;
use report::Progress;

/// What the plant reads before it starts: the run's inputs, and the calibration of a rig that
/// reports counts.
#[derive(Debug)]
pub struct PlantInputs {
    /// The scenario and the service names.
    pub run: Inputs,
    /// `--rig-calibration`, read and checked.
    pub calibration: Option<Calibration>,
}

/// Loads the scenario and checks the prefix (`link::child::ChildArgs::inputs`); a real rig
/// must run guarded; a rig that reports counts needs its calibration (and only such a rig
/// takes one), whose end stops the scenario's track must lie within.
pub fn inputs(args: &Args) -> Result<PlantInputs> {
    let inputs = args.run.inputs()?;
    if args.rig.is_hardware() && !inputs.scenario.safety.enabled {
        bail!(
            "scenario field safety.enabled = false: a real rig ({}) never runs without the \
             safety supervisor",
            args.rig
        );
    }
    let calibration = rig::calibration::for_run(
        &args.rig,
        args.rig.needs_calibration(),
        args.rig_calibration.as_deref(),
        None,
        &inputs.scenario.safety,
    )
    .map_err(anyhow::Error::msg)?
    .map(|(c, _)| c);
    Ok(PlantInputs {
        run: inputs,
        calibration,
    })
}

/// The plant's own part of its life cycle (`link::child::run`): its command line, its inputs
/// and the run so far.
struct Plant<'a>(&'a Args, &'a PlantInputs, Progress);

impl Child for Plant<'_> {
    type Ports = PlantPorts;

    /// Connects to the rig and runs the `rig_session` around it.
    fn session(&mut self, ports: &mut PlantPorts, shutdown: &Shutdown) -> Result<EndKind> {
        let Plant(args, inputs, progress) = self;
        let end = match &args.rig {
            RigSpec::Sim => {
                let rig = SimRig::new(&inputs.run.scenario);
                rig_session(args, &inputs.run, ports, rig, shutdown, progress)
            }
            spec => {
                let pacing = match args.run.clock {
                    Clock::Lockstep => Pacing::Lockstep,
                    Clock::Realtime => Pacing::Realtime,
                };
                spec.connect(pacing, inputs.calibration.as_ref())
                    .context("connecting to the rig")
                    .and_then(|rig| rig_session(args, &inputs.run, ports, rig, shutdown, progress))
            }
        }?;
        Ok(match end {
            End::Finished => EndKind::Finished,
            End::Tripped => EndKind::Tripped,
            End::Interrupted => EndKind::Interrupted,
        })
    }

    fn open(&self, link: &Link) -> Result<PlantPorts, LinkError> {
        let Plant(a, inputs, _) = self;
        PlantPorts::open(
            link,
            &inputs.run.names,
            a.run.clock,
            a.wait,
            a.run.peer_timeout,
        )
    }

    /// A send given up on a stop request (a dead monitor's full queue), or a controller that
    /// stopped on the same request (both children of a dead monitor), is an interruption.
    /// A monitor killed outright signals both children at once; the controller may stop (and be
    /// seen gone) before this process's own signal has set its flag.
    fn interruption(&self, e: &anyhow::Error, shutdown: &Shutdown) -> Option<EndKind> {
        let Plant(args, ..) = self;
        let stop_requested =
            shutdown.requested() || runtime::parent_gone(args.run.parent.parent_pid);
        (stop_requested && (link::protocol::interrupted(e.chain()) || e.is::<ControllerLost>()))
            .then_some(EndKind::Interrupted)
    }

    fn stop(&self, outcome: &Outcome<Self>) -> Stop {
        let Plant(_, inputs, progress) = self;
        let (ticks, end) = (progress.ticks, outcome.end.unwrap_or(EndKind::Error));
        Stop {
            value: ticks,
            t_ns: ticks.saturating_sub(1) * inputs.run.scenario.tick_ns(),
            text: format!("plant stopped: {end:?} after {ticks} ticks").to_lowercase(),
        }
    }

    /// A controller blocked on `measurement.ready` (an event wait) wakes now and reads the Stop,
    /// instead of at its wait's timeout. Best effort: it also finds the Stop then.
    fn stopped(&self, ports: &PlantPorts) {
        let _ = ports.measurement_ready.notify();
    }

    fn stats(&self, rt: RtApplied, ports: &PlantPorts, outcome: Outcome<Self>) -> PlantStats {
        let Plant(args, _, progress) = self;
        PlantStats {
            process: Sender::Plant.name().to_owned(),
            clock: args.run.clock,
            rig: args.rig.to_string(),
            rt,
            ticks: progress.ticks,
            missed_cycles: progress.missed_cycles,
            overruns: progress.overruns,
            trip: progress.trip,
            rig_stats: progress.rig_stats,
            rig_round_trip: progress.rig_round_trip,
            safe_stopped: progress.safe_stopped,
            links: ports.counters(),
            wall_s: progress.wall_s(),
            end: outcome.end.unwrap_or(EndKind::Error),
            error: outcome.error,
        }
    }
}

/// Runs the plant: applies the real-time settings, opens the ports, runs the session, then
/// publishes `Stop` and writes the stats file, also after a failure (`link::child::run`).
pub fn run(args: &Args, inputs: &PlantInputs, shutdown: &Shutdown) -> Result<()> {
    let plant = Plant(args, inputs, Progress::default());
    child::run(plant, &args.run.rt, args.run.stats_out.as_deref(), shutdown)
}

/// Waits for the peers, publishes `Start` and runs the loop of the chosen clock around `rig`.
/// Whatever ends the loop, the rig is left with zero force and its safe stop.
fn rig_session<R: Rig>(
    args: &Args,
    inputs: &Inputs,
    ports: &mut PlantPorts,
    rig: R,
    shutdown: &Shutdown,
    progress: &mut Progress,
) -> Result<End> {
    let s = &inputs.scenario;
    let timebase = match args.run.clock {
        Clock::Lockstep => Timebase::Ticks,
        Clock::Realtime => Timebase::Nanos,
    };
    let mut plant = PlantLoop::with_rig(s, rig, timebase);
    let result = wait_ready(
        ports,
        args.expect_monitor,
        args.run.startup_timeout,
        shutdown,
    )
    .and_then(|ready| {
        if !ready {
            return Ok(End::Interrupted);
        }
        let peers = Peers::open(ports, args.run.parent.parent_pid);
        ports
            .events
            .publish(RunEventKind::Start, s.steps() + 1, 0, &s.name)?;
        match args.run.clock {
            Clock::Lockstep => {
                let opts = lockstep::Options {
                    wait: args.wait,
                    notify_measurements: args.notify_measurements,
                    peer_timeout: args.run.peer_timeout,
                    tick_ns: s.tick_ns(),
                };
                lockstep::run(&mut plant, ports, &peers, &opts, shutdown, progress)
            }
            Clock::Realtime => {
                let opts = realtime::Options {
                    sleep: args.sleep(),
                    poll_ns: args.poll_us.saturating_mul(1_000),
                    tick_ns: s.tick_ns(),
                    controller_remote: args.controller_remote,
                };
                // The loop waits for no reader, not even on the events service.
                ports.events.never_wait(true);
                let end = realtime::run(&mut plant, ports, &peers, opts, shutdown, progress);
                ports.events.never_wait(false);
                if ports.events.unsent() > 0 {
                    eprintln!(
                        "plant-proc: {} event(s) of the loop found a subscriber's buffer full \
                             (a stopped monitor?) and were not delivered to it; its gap count on \
                             the events link has them",
                        ports.events.unsent()
                    );
                }
                end
            }
        }
    });
    let result = result.map(|end| match end {
        End::Finished if plant.ended_by_trip() => End::Tripped,
        end => end,
    });
    plant.shut_down();
    // Lockstep: what the taps still hold (and every command that came in) reaches the monitor
    // before the plant's Stop.
    let flushed = ports.finish_taps();
    let result = result.and_then(|end| flushed.map(|()| end).map_err(Into::into));
    progress.rig_stats = plant.rig().stats();
    progress.safe_stopped = plant.safe_stopped();
    progress.rig_round_trip = plant.rig().round_trip();
    result
}

/// Waits for the controller's Ready (and the monitor's); `false` on shutdown.
fn wait_ready(
    ports: &mut PlantPorts,
    expect_monitor: bool,
    timeout: Duration,
    shutdown: &Shutdown,
) -> Result<bool> {
    let deadline = now_ns().saturating_add(duration_ns(timeout));
    loop {
        // Attaches the command subscriber to the controller's publisher as early as possible.
        ports.command.rx.publisher_count();
        ports.events.poll()?;
        let news = ports.events.news();
        let (controller, monitor) = (
            news.ready(Sender::Controller),
            news.ready(Sender::Monitor) || !expect_monitor,
        );
        if controller && monitor {
            return Ok(true);
        }
        if shutdown.requested() {
            return Ok(false);
        }
        if now_ns() > deadline {
            let mut missing = Vec::new();
            if !controller {
                missing.push("the controller");
            }
            if !monitor {
                missing.push("the monitor");
            }
            bail!(
                "no Ready from {} within {} on prefix '{}' (--startup-timeout)",
                missing.join(" and "),
                humantime::format_duration(timeout),
                ports.events.prefix(),
            );
        }
        std::thread::sleep(STARTUP_POLL);
    }
}

/// The controller stopped or died before the run ended (the run then fails, after a tick of
/// zero force).
#[derive(Debug)]
pub struct ControllerLost(pub String);

impl std::fmt::Display for ControllerLost {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ControllerLost {}

/// Why the controller is lost, if it is: it published Stop, its watched processes are gone, or
/// (when none could be watched) no live process publishes commands any more (lists nodes, 0.3-0.4
/// ms: call at human rates).
pub fn controller_gone(ports: &mut PlantPorts, peers: &Peers, tick: u64) -> Result<Option<String>> {
    ports.events.poll()?;
    if ports.events.news().stopped(Sender::Controller).is_some() {
        return Ok(Some(format!(
            "the controller stopped before the run ended (at tick {tick})"
        )));
    }
    if peers.watching_controller() {
        return Ok(peers.controller_dead(tick));
    }
    if !ports.controller_alive()? {
        return Ok(Some(format!(
            "the controller is gone (at tick {tick}): no live publisher of commands"
        )));
    }
    Ok(None)
}
