//! The lockstep plant loop: `common::sim::simulate` with the controller in another process.
//!
//! Each tick: `sense()`, then for each measurement `deliver()`ed, publish it, wait for the
//! command that answers it and `submit()` it; then `finish_tick()` and publish the truth. The
//! rig's latencies are whole ticks, so the run is bit-identical to the in-process simulation.

use anyhow::{Result, bail};
use common::sim::Command;
use link::{ForceCommand, Measurement, PlantTruth, TruthTiming};
use runtime::{Shutdown, duration_ns, now_ns};
use std::time::Duration;

use crate::cli::Wait;
use crate::ports::Ports;
use crate::report::{Progress, Throttle, announce};
use crate::rig::Rig;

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
    /// SIGINT/SIGTERM.
    Interrupted,
}

/// Interval of the peer checks (events, controller alive, shutdown) [ns].
pub const CHECK_NS: u64 = 100_000_000;
/// `--wait hybrid`: how long to spin before blocking [ns].
const HYBRID_SPIN_NS: u64 = 50_000;
/// `--wait hybrid`: block timeout before re-checking.
const HYBRID_BLOCK: Duration = Duration::from_millis(1);
/// `--wait event`: block timeout before re-checking.
const EVENT_BLOCK: Duration = Duration::from_millis(100);

/// Runs `rig` to its end in lockstep, counting into `progress`.
pub fn run(
    rig: &mut impl Rig,
    ports: &mut Ports,
    opts: &Options,
    shutdown: &Shutdown,
    progress: &mut Progress,
) -> Result<End> {
    let mut throttle = Throttle::default();
    let mut next_check = now_ns() + CHECK_NS;
    progress.started_ns = now_ns();
    progress.finished_ns = progress.started_ns;
    while !rig.done() {
        if shutdown.requested() {
            return Ok(End::Interrupted);
        }
        rig.sense();
        let mut round_trip_ns = 0;
        while let Some(m) = rig.deliver() {
            let stamp = now_ns();
            ports
                .measurement
                .send(&Measurement::from_measured(&m, stamp))?;
            if opts.notify_measurements {
                ports.measurement_ready.notify()?;
            }
            let Some(c) = wait_command(ports, opts, shutdown, m.seq)? else {
                return Ok(End::Interrupted);
            };
            round_trip_ns = now_ns().saturating_sub(stamp);
            if c.answers_seq != m.seq {
                bail!(
                    "protocol error: command {} answers measurement {} while measurement {} \
                     awaits its answer",
                    c.seq,
                    c.answers_seq,
                    m.seq
                );
            }
            rig.submit(Command::from(&c));
        }
        let rec = rig.finish_tick();
        let now = now_ns();
        let timing = TruthTiming {
            stamp_ns: now,
            u_age_ns: rec.age_ticks * opts.tick_ns,
            tick_lateness_ns: 0,
            round_trip_ns,
        };
        ports.truth.send(&PlantTruth::from_record(&rec, timing))?;
        progress.ticks += 1;
        progress.missed_cycles = rec.missed_cycles;
        progress.finished_ns = now;
        if let Some(r) = throttle.observe(now, rec.missed_cycles, 0, 0) {
            announce(ports, &r, rec.t_ns)?;
        }
        if now >= next_check {
            next_check = now + CHECK_NS;
            check_controller(ports, rec.tick)?;
        }
    }
    if let Some(r) = throttle.flush(progress.missed_cycles, 0) {
        announce(ports, &r, progress.ticks.saturating_sub(1) * opts.tick_ns)?;
    }
    Ok(End::Finished)
}

/// Fails if the controller stopped or went away.
fn check_controller(ports: &mut Ports, seq: u64) -> Result<()> {
    ports.poll_events()?;
    if ports.peers.controller_stopped {
        bail!("the controller stopped before the run ended (at measurement {seq})");
    }
    if !ports.controller_alive()? {
        bail!("the controller is gone (at measurement {seq}): no live publisher of commands");
    }
    Ok(())
}

/// Waits for the next command; `None` on shutdown. Fails if the controller stops, dies or
/// stays silent for the peer timeout.
/// How long a spinning wait spins before it starts yielding the core [ns].
const YIELD_AFTER_NS: u64 = 5_000;

fn wait_command(
    ports: &mut Ports,
    opts: &Options,
    shutdown: &Shutdown,
    seq: u64,
) -> Result<Option<ForceCommand>> {
    let start = now_ns();
    let mut next_check = start + CHECK_NS;
    loop {
        if let Some(c) = ports.command.try_recv()? {
            return Ok(Some(c));
        }
        let now = now_ns();
        match (opts.wait, &ports.command_ready) {
            (Wait::Event, Some(l)) => {
                l.wait(EVENT_BLOCK)?;
            }
            (Wait::Hybrid, Some(l)) if now - start >= HYBRID_SPIN_NS => {
                l.wait(HYBRID_BLOCK)?;
            }
            // Spinning, but give the core away once the answer is late: with three busy
            // processes on two cores, a spinner that never yields is preempted for a
            // whole timeslice instead.
            _ if now - start >= YIELD_AFTER_NS => std::thread::yield_now(),
            _ => std::hint::spin_loop(),
        }
        if now >= next_check {
            next_check = now + CHECK_NS;
            if shutdown.requested() {
                return Ok(None);
            }
            check_controller(ports, seq)?;
            if now - start > duration_ns(opts.peer_timeout) {
                bail!(
                    "no command answered measurement {seq} within {}",
                    humantime::format_duration(opts.peer_timeout)
                );
            }
        }
    }
}
