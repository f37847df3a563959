//! The lockstep plant loop: `common::sim::simulate` with the controller in another process.
//!
//! Each tick: `sense()`, then for each measurement `deliver()`ed, publish it, wait for the
//! command that answers it and `submit()` it; then `finish_tick()` and publish the truth. The
//! latencies are whole ticks and the supervisor is the same, so the run is bit-identical to the
//! in-process simulation.
//!
//! The monitor's copies of the measurements and the truth go through the ports' taps, in
//! batches (`link::protocol::Tap`); they are flushed at each peer check, and by the session
//! before the plant stops.
//!
//! A controller that stops or dies while the plant waits for it trips the supervisor (rule
//! `controller_lost`): that tick is finished with zero force and published, then the run fails.
//! The wait looks at the controller's process every [`WATCH_NS`] (`crate::peers`, a poll of its
//! pidfd), and between ticks the loop looks at the monitor's just as often: a dead monitor ends
//! the run as an interruption at once, instead of when the taps it no longer reads fill up.

use anyhow::{Result, bail};
use common::rig::Rig;
use common::sim::{Command, PlantLoop};
use link::protocol::{PlantPorts, pause};
use link::{Clock, ForceCommand, Measurement, PlantTruth, TruthTiming, Wait};
use runtime::{Shutdown, duration_ns, now_ns};
use std::time::Duration;

use crate::peers::Peers;
use crate::report::{Progress, Throttle, announce, report_changes, take_params, watch_trip};
use crate::{ControllerLost, controller_gone};

/// How the lockstep loop behaves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    /// How to wait for each command.
    pub wait: Wait,
    /// Notify `measurement.ready` after each measurement.
    pub notify_measurements: bool,
    /// Longest wait for one command.
    pub peer_timeout: Duration,
    /// Plant tick [ns] (for the force age).
    pub tick_ns: u64,
}

/// How a loop ended without an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// The scenario ran to its end.
    Finished,
    /// A trip ended the run its tail after the trip (`PlantLoop::ended_by_trip`).
    Tripped,
    /// SIGINT/SIGTERM.
    Interrupted,
}

/// Interval of the peer checks (events, controller alive, shutdown) [ns].
pub const CHECK_NS: u64 = 100_000_000;
/// Interval of the looks at the peers' processes in lockstep [ns]: a poll of a pidfd costs about
/// 0.6 us, a sixth of a lockstep step (3-4 us), so the loop looks once a millisecond, not once a
/// tick.
pub const WATCH_NS: u64 = 1_000_000;

/// What waiting for a command gave.
enum Answer {
    Command(ForceCommand),
    Interrupted,
    Lost(String),
}

/// Runs `plant` to its end in lockstep, counting into `progress`.
pub fn run<R: Rig>(
    plant: &mut PlantLoop<R>,
    ports: &mut PlantPorts,
    peers: &Peers,
    opts: &Options,
    shutdown: &Shutdown,
    progress: &mut Progress,
) -> Result<End> {
    let mut throttle = Throttle::default();
    let mut next_check = now_ns() + CHECK_NS;
    let mut next_watch = now_ns() + WATCH_NS;
    let mut lost: Option<String> = None;
    progress.started_ns = now_ns();
    progress.finished_ns = progress.started_ns;
    // Every change of `monitor run --set` came before the monitor's Ready: each is applied at
    // its tick. Later ones are taken at the peer checks: a receive at every tick, here and in
    // the controller, cost a lockstep step (about 5 us) 10 %, measured (100 s of case 1 in
    // 0.47-0.49 s without them, 0.52-0.55 s with them; 0.48-0.49 s taken this way).
    take_params(plant, &mut ports.params)?;
    while !plant.done() {
        if shutdown.requested() {
            return Ok(End::Interrupted);
        }
        plant.sense();
        let mut round_trip_ns = 0;
        while lost.is_none()
            && let Some(m) = plant.deliver()
        {
            let stamp = now_ns();
            ports
                .measurement
                .send(&Measurement::from_measured(&m, stamp))?;
            if opts.notify_measurements {
                ports.measurement_ready.notify()?;
            }
            match wait_command(ports, peers, opts, shutdown, m.seq)? {
                Answer::Command(c) => {
                    round_trip_ns = now_ns().saturating_sub(stamp);
                    if c.answers_seq != m.seq {
                        bail!(
                            "protocol error: command {} answers measurement {} while measurement \
                             {} awaits its answer",
                            c.seq,
                            c.answers_seq,
                            m.seq
                        );
                    }
                    plant.submit(Command::from(&c));
                }
                Answer::Interrupted => return Ok(End::Interrupted),
                Answer::Lost(why) => {
                    plant.controller_lost();
                    lost = Some(why);
                }
            }
        }
        let rec = plant.finish_tick();
        let now = now_ns();
        let timing = TruthTiming {
            stamp_ns: now,
            u_age_ns: rec.age_ticks * opts.tick_ns,
            tick_lateness_ns: 0,
            round_trip_ns,
            ..TruthTiming::default()
        };
        ports.truth.send(&PlantTruth::from_record(&rec, timing))?;
        progress.ticks += 1;
        progress.missed_cycles = rec.missed_cycles;
        progress.finished_ns = now;
        watch_trip(plant, &mut ports.events, progress, opts.tick_ns)?;
        report_changes(plant, &mut ports.events, opts.tick_ns)?;
        if let Some(why) = lost {
            return Err(ControllerLost(why).into());
        }
        if let Some(r) = throttle.observe(now, rec.missed_cycles, 0, 0) {
            announce(&mut ports.events, &r, rec.t_ns)?;
        }
        if now >= next_watch {
            next_watch = now + WATCH_NS;
            if peers.monitor_dead() {
                eprintln!(
                    "plant-proc: the monitor is gone: stopping at tick {}",
                    rec.tick
                );
                return Ok(End::Interrupted);
            }
        }
        if now >= next_check {
            next_check = now + CHECK_NS;
            // The monitor sees a slow run's progress at least this often.
            ports.flush_taps()?;
            take_params(plant, &mut ports.params)?;
            // Lost between two waits (e.g. while measurements were in flight): the next tick
            // is finished with zero force, then the run fails.
            if let Some(why) = controller_gone(ports, peers, rec.tick)? {
                plant.controller_lost();
                lost = Some(why);
            }
        }
    }
    if let Some(r) = throttle.flush(progress.missed_cycles, 0) {
        announce(
            &mut ports.events,
            &r,
            progress.ticks.saturating_sub(1) * opts.tick_ns,
        )?;
    }
    if let Some(why) = lost {
        return Err(ControllerLost(why).into());
    }
    Ok(End::Finished)
}

/// Waits for the next command. Gives up when a shutdown is requested, when the controller
/// stops or dies, and fails when it stays silent for the peer timeout.
fn wait_command(
    ports: &mut PlantPorts,
    peers: &Peers,
    opts: &Options,
    shutdown: &Shutdown,
    seq: u64,
) -> Result<Answer> {
    let start = now_ns();
    let mut next_check = start + CHECK_NS;
    let mut next_watch = start + WATCH_NS;
    loop {
        if let Some(c) = ports.command.try_recv()? {
            return Ok(Answer::Command(c));
        }
        let now = now_ns();
        pause(
            opts.wait,
            Clock::Lockstep,
            ports.command_ready.as_ref(),
            now - start,
        )?;
        if now >= next_watch {
            next_watch = now + WATCH_NS;
            if let Some(why) = peers.controller_dead(seq) {
                // A command sent just before the controller went is still readable.
                if let Some(c) = ports.command.try_recv()? {
                    return Ok(Answer::Command(c));
                }
                return Ok(Answer::Lost(why));
            }
        }
        if now >= next_check {
            next_check = now + CHECK_NS;
            if shutdown.requested() {
                return Ok(Answer::Interrupted);
            }
            if let Some(why) = controller_gone(ports, peers, seq)? {
                // A command sent just before the controller went is still readable.
                if let Some(c) = ports.command.try_recv()? {
                    return Ok(Answer::Command(c));
                }
                return Ok(Answer::Lost(why));
            }
            if now - start > duration_ns(opts.peer_timeout) {
                bail!(
                    "no command answered measurement {seq} within {}",
                    humantime::format_duration(opts.peer_timeout)
                );
            }
        }
    }
}
