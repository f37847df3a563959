//! The real-time plant loop: the plant is the master clock and never waits for the controller.
//!
//! Tick k is released at `start + k * period` (`runtime::Pacer`, absolute deadlines). Between
//! releases the plant polls the command link every `--poll-us` (on `clock_nanosleep`, not on
//! `command.ready`: a timed listener wait lasts at least ~8 ms, see `poll_until`) and stamps
//! each command as it is taken; a command is due at its receive time plus the drawn command
//! latency (microseconds, `common::faults::DelayLine` keyed by nanoseconds). At the release of
//! tick k the plant takes the commands due by then, senses and publishes measurement k (then
//! notifies), hands the rig the due commands (the newest applies from tick k on, or the last
//! force is held: a missed cycle), publishes the truth of tick k and integrates to k+1. A
//! command answering measurement k therefore acts from tick k+1 at the earliest.
//!
//! In the truth, `u_age_ns` is the actual release of the tick (nominal release plus lateness,
//! when the due commands are taken) minus the publish stamp of the measurement the applied
//! command answers; `round_trip_ns` is the receive stamp of the tick's fresh command minus its
//! measurement's publish stamp (0 without a fresh command).

use anyhow::{Result, bail};
use common::faults::{DelayLine, LatencyModel};
use common::scenario::Scenario;
use common::sim::Command;
use link::{ForceCommand, Measurement, PlantTruth, Rx, TruthTiming};
use runtime::{Pacer, Shutdown, Sleep, now_ns, sleep_until};

use crate::lockstep::{CHECK_NS, End};
use crate::ports::Ports;
use crate::report::{Progress, Throttle, announce};
use crate::rig::Rig;

/// How many recent publish stamps are kept (by measurement seq).
const STAMPS: usize = 4096;

/// Publish stamps of recent measurements, by sequence number.
#[derive(Debug, Clone)]
pub struct StampRing {
    slots: Box<[(u64, u64)]>,
}

impl Default for StampRing {
    fn default() -> Self {
        Self {
            slots: vec![(u64::MAX, 0); STAMPS].into_boxed_slice(),
        }
    }
}

impl StampRing {
    /// Records that measurement `seq` was published at `stamp_ns`.
    pub fn put(&mut self, seq: u64, stamp_ns: u64) {
        self.slots[(seq % STAMPS as u64) as usize] = (seq, stamp_ns);
    }

    /// The publish stamp of measurement `seq`, if still kept.
    pub fn get(&self, seq: u64) -> Option<u64> {
        let (s, stamp) = self.slots[(seq % STAMPS as u64) as usize];
        (s == seq).then_some(stamp)
    }
}

/// Commands received and not yet due, with their receive stamps.
struct Inbox {
    line: DelayLine<(Command, u64)>,
    latency: LatencyModel,
}

impl Inbox {
    /// Takes every command pending on the link, stamping each with its receive time.
    fn drain(&mut self, rx: &mut Rx<ForceCommand>) -> Result<()> {
        while let Some(c) = rx.try_recv()? {
            let recv = now_ns();
            let latency_ns = (self.latency.draw_us() * 1e3).round() as u64;
            self.line.push(recv + latency_ns, (Command::from(&c), recv));
        }
        Ok(())
    }
}

/// How the real-time loop waits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    /// How to sleep to each release.
    pub sleep: Sleep,
    /// Interval of the command polls between releases [ns]; 0 takes commands only at releases.
    pub poll_ns: u64,
}

/// Runs `rig` to its end in real time, counting into `progress`.
pub fn run(
    rig: &mut impl Rig,
    ports: &mut Ports,
    s: &Scenario,
    opts: Options,
    shutdown: &Shutdown,
    progress: &mut Progress,
) -> Result<End> {
    let tick_ns = s.tick_ns();
    let mut inbox = Inbox {
        line: DelayLine::default(),
        latency: LatencyModel::command(&s.faults, s.seed),
    };
    let mut stamps = StampRing::default();
    let mut due = Vec::with_capacity(16);
    let mut throttle = Throttle::default();
    let pacer = Pacer::new(now_ns() + tick_ns, tick_ns, opts.sleep);
    let mut next_check = pacer.release(0) + CHECK_NS;
    progress.started_ns = pacer.release(0);
    progress.finished_ns = progress.started_ns;
    while !rig.done() {
        if shutdown.requested() {
            return Ok(End::Interrupted);
        }
        let k = rig.tick();
        poll_until(
            pacer.release(k),
            opts.poll_ns,
            &mut inbox,
            &mut ports.command,
        )?;
        let lateness = pacer.wait(k);
        if lateness > tick_ns {
            progress.overruns += 1;
        }
        inbox.drain(&mut ports.command)?;
        // The actual release (nominal + lateness): what is due is decided now.
        let released = now_ns();
        due.clear();
        while let Some(c) = inbox.line.pop_due(released) {
            due.push(c);
        }

        rig.sense();
        while let Some(m) = rig.deliver() {
            let stamp = now_ns();
            ports
                .measurement
                .send(&Measurement::from_measured(&m, stamp))?;
            stamps.put(m.seq, stamp);
            ports.measurement_ready.notify()?;
        }
        let mut fresh = None;
        for &(c, recv) in &due {
            rig.submit(c);
            if !c.missed {
                fresh = Some((c.answers, recv));
            }
        }
        let rec = rig.finish_tick();
        let u_age_ns = rec
            .command_seq
            .and_then(|q| stamps.get(q))
            .map_or(0, |st| released.saturating_sub(st));
        let round_trip_ns = fresh
            .and_then(|(q, recv)| stamps.get(q).map(|st| recv.saturating_sub(st)))
            .unwrap_or(0);
        let now = now_ns();
        let timing = TruthTiming {
            stamp_ns: now,
            u_age_ns,
            tick_lateness_ns: lateness,
            round_trip_ns,
        };
        ports.truth.send(&PlantTruth::from_record(&rec, timing))?;
        progress.ticks += 1;
        progress.missed_cycles = rec.missed_cycles;
        progress.finished_ns = now;
        if let Some(r) = throttle.observe(now, rec.missed_cycles, progress.overruns, lateness) {
            announce(ports, &r, rec.t_ns)?;
        }
        if now >= next_check {
            next_check = now + CHECK_NS;
            ports.poll_events()?;
            if ports.peers.controller_stopped {
                bail!("the controller stopped before the run ended (at tick {k})");
            }
            if !ports.controller_alive()? {
                bail!("the controller is gone (at tick {k}): no live publisher of commands");
            }
        }
    }
    if let Some(r) = throttle.flush(progress.missed_cycles, progress.overruns) {
        announce(ports, &r, progress.ticks.saturating_sub(1) * tick_ns)?;
    }
    Ok(End::Finished)
}

/// Takes commands every `poll_ns` until the next poll would pass `until_ns`, so that their
/// receive stamps are accurate to about `poll_ns` (plus the timer slack).
///
/// Not a wait on `command.ready`: iceoryx2's timed listener wait is a socket receive timeout,
/// which Linux rounds up to whole jiffies (measured here: never under ~8 ms, in 4 ms steps), so
/// it would make the plant late by several periods.
fn poll_until(
    until_ns: u64,
    poll_ns: u64,
    inbox: &mut Inbox,
    rx: &mut Rx<ForceCommand>,
) -> Result<()> {
    if poll_ns == 0 {
        return Ok(());
    }
    loop {
        inbox.drain(rx)?;
        let next = now_ns() + poll_ns;
        if next >= until_ns {
            return Ok(());
        }
        sleep_until(next, Sleep::Absolute);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamp_ring_keeps_the_recent_and_forgets_the_old() {
        let mut r = StampRing::default();
        assert_eq!(r.get(0), None);
        r.put(0, 10);
        r.put(1, 11);
        assert_eq!((r.get(0), r.get(1), r.get(2)), (Some(10), Some(11), None));
        // Seq 4096 takes seq 0's slot.
        r.put(STAMPS as u64, 99);
        assert_eq!(r.get(0), None);
        assert_eq!(r.get(STAMPS as u64), Some(99));
    }
}
