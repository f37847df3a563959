//! The real-time plant loop: the plant is the master clock and never waits for the controller.
//!
//! Tick k is released at `start + k * period` (`runtime::Pacer`, absolute deadlines). Between
//! releases the plant wakes every `--poll-us` (on `clock_nanosleep`, not on `command.ready`:
//! a timed listener wait lasts at least ~8 ms, see `poll_until`), and also when a delayed
//! measurement falls due. At each wake-up it takes the arriving commands, stamping each as it
//! is taken (`PlantLoop::submit_at`: a command is due at its receive time plus the drawn command
//! latency), and publishes the measurements that are due (sensed earlier, held back by the drawn
//! measurement latency). Both latencies are thus injected here, in nanoseconds, by the same
//! `common::sim::PlantLoop` that lockstep uses in whole ticks.
//!
//! At the release of tick k the plant takes the commands received so far, reads the rig and
//! queues measurement k (published at once without measurement latency, then notified),
//! applies the newest command due by the release or holds the last force (a missed cycle),
//! lets the supervisor decide the force, writes it, publishes the truth of tick k and moves to
//! k+1. A command answering measurement k therefore acts from tick k+1 at the earliest.
//!
//! A wake-up more than a period late is a stall, never a burst: the ticks whose release is
//! more than a period gone (`Pacer::stalled_ticks`) are not run back to back against a
//! controller that cannot answer them. They pass as a stall (`PlantLoop::stall`: the simulated
//! rig moves on with the held force, tick by tick; nothing is sensed, no command is taken), each
//! counted as an overrun and a missed cycle, each with its truth published flagged
//! `PlantTruth::STALLED` (the truth stays gapless), and no measurement; the next measurement
//! declares the stalled seqs as skipped, so that no gap counter takes them for lost. The stall
//! is reported as one `Stall` event (`link::protocol::stall_event`), and the loop goes on with
//! the first tick still on time, on the same grid of releases.
//!
//! At every tick, after taking the commands, the plant looks at the controller's process
//! (`crate::peers`): a controller that died is `controller_lost` at that tick, whose force is
//! zero, so a SIGKILL of the controller never leaves its last force held for longer than the tick
//! it is found at, whatever the watchdog allows.
//!
//! In the truth, `u_age_ns` is the actual release of the tick (nominal release plus lateness)
//! minus the release of the tick whose measurement the applied command answers; `round_trip_ns`
//! is the receive stamp of the tick's fresh command minus that release (0 without a fresh
//! command). Both include the injected latencies.
//!
//! The round trip is also taken apart (`common::round_trip`): as it takes a command, the plant
//! has every stamp of it (the nominal release and the publish stamp of the answered measurement,
//! the controller's receive and send stamps, its own take time), so it computes the command's
//! segments there, puts those of the tick's fresh command into the truth (`wake_ns`,
//! `compute_ns`, `delivery_ns`) and feeds a `MissLedger` that attributes each missed cycle; the
//! truth carries its running counts (`missed_by_cause`), settled at the last tick.

use anyhow::Result;
use common::rig::Rig;
use common::round_trip::{MissLedger, Segments, Stamps as TripStamps};
use common::sim::{Command, PlantLoop, TickRecord};
use link::protocol::{PlantPorts, stall_event};
use link::{Measurement, PlantTruth, TruthTiming};
use runtime::{Pacer, Shutdown, Sleep, now_ns, sleep_until};

use crate::lockstep::{CHECK_NS, End};
use crate::peers::Peers;
use crate::report::{Progress, Throttle, announce, report_changes, take_params, watch_trip};
use crate::{ControllerLost, controller_gone};

/// How many recent stamps are kept (by measurement seq).
const STAMPS: usize = 4096;

/// Stamps (or other values) of recent measurements, by sequence number.
#[derive(Debug, Clone)]
pub struct StampRing<T = u64> {
    slots: Box<[(u64, T)]>,
}

impl<T: Copy + Default> Default for StampRing<T> {
    fn default() -> Self {
        Self {
            slots: vec![(u64::MAX, T::default()); STAMPS].into_boxed_slice(),
        }
    }
}

impl<T: Copy> StampRing<T> {
    /// Records `stamp` for measurement `seq`.
    pub fn put(&mut self, seq: u64, stamp: T) {
        self.slots[(seq % STAMPS as u64) as usize] = (seq, stamp);
    }

    /// The stamp of measurement `seq`, if still kept.
    pub fn get(&self, seq: u64) -> Option<T> {
        let (s, stamp) = self.slots[(seq % STAMPS as u64) as usize];
        (s == seq).then_some(stamp)
    }
}

/// How the real-time loop waits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    /// How to sleep to each release.
    pub sleep: Sleep,
    /// Interval of the command polls between releases [ns]; 0 takes commands only at releases.
    pub poll_ns: u64,
    /// Plant tick [ns].
    pub tick_ns: u64,
    /// The controller's stamps are on another host's clock (`--controller-remote`).
    pub controller_remote: bool,
}

/// The stamps the truth's timing is computed from.
#[derive(Default)]
struct Stamps {
    /// Release of the tick each measurement was sensed at, by its seq.
    sensed: StampRing,
    /// Publish stamp of each measurement, by its seq.
    published: StampRing,
    /// Receive time of the command answering each measurement, by the answered seq.
    received: StampRing,
    /// Round-trip segments of the command answering each measurement, by the answered seq.
    segments: StampRing<Segments>,
    /// The missed cycles' causes.
    misses: MissLedger,
    /// The controller's stamps are another host's ([`Options::controller_remote`]).
    controller_remote: bool,
}

impl Stamps {
    /// Hands the misses of tick `rec` (its running count above `previous`) to the ledger: a
    /// miss at tick k waits for the answer to k - 1 (k >= 1: no miss before a command). At the
    /// last tick, the misses still waiting are settled.
    fn count_misses(&mut self, rec: &TickRecord, previous: u64, last: bool) {
        for _ in previous..rec.missed_cycles {
            self.misses.missed(rec.tick.saturating_sub(1));
        }
        if last {
            self.misses.finish();
        }
    }

    /// The wall-clock part of the truth of tick `rec`, released at `released` with `lateness`
    /// and published at `now`; `fresh`: its command is new at this tick.
    fn truth_timing(
        &self,
        rec: &TickRecord,
        fresh: bool,
        released: u64,
        lateness: u64,
        now: u64,
    ) -> TruthTiming {
        let u_age_ns = rec
            .command_seq
            .and_then(|q| self.sensed.get(q))
            .map_or(0, |st| released.saturating_sub(st));
        let round_trip_ns = rec
            .command_seq
            .filter(|_| fresh)
            .and_then(|q| Some(self.received.get(q)?.saturating_sub(self.sensed.get(q)?)))
            .unwrap_or(0);
        let segments = rec
            .command_seq
            .filter(|_| round_trip_ns > 0)
            .and_then(|q| self.segments.get(q))
            .unwrap_or_default();
        TruthTiming {
            stamp_ns: now,
            u_age_ns,
            tick_lateness_ns: lateness,
            round_trip_ns,
            segments,
            missed_by_cause: self.misses.counts(),
        }
    }
}

/// Runs `plant` to its end in real time, counting into `progress`.
pub fn run<R: Rig>(
    plant: &mut PlantLoop<R>,
    ports: &mut PlantPorts,
    peers: &Peers,
    opts: Options,
    shutdown: &Shutdown,
    progress: &mut Progress,
) -> Result<End> {
    let tick_ns = opts.tick_ns;
    let mut stamps = Stamps {
        controller_remote: opts.controller_remote,
        ..Stamps::default()
    };
    let mut throttle = Throttle::default();
    let mut previous_command = None;
    let mut previous_missed = 0;
    let mut lost: Option<String> = None;
    let pacer = Pacer::new(now_ns() + tick_ns, tick_ns, opts.sleep);
    let mut next_check = pacer.release(0) + CHECK_NS;
    progress.started_ns = pacer.release(0);
    progress.finished_ns = progress.started_ns;
    while !plant.done() {
        if shutdown.requested() {
            return Ok(End::Interrupted);
        }
        let k = plant.tick();
        if lost.is_none() && now_ns() >= next_check {
            // The peer check reads the events (and, when no controller process is watched, lists
            // iceoryx2's nodes: ~0.3-0.4 ms, every command arriving meanwhile waits). Right after
            // a release the listing held up the answer to that release's measurement (a
            // `delivery` mode at 300-400 us every 100 ticks), so it runs half a period before the
            // next release, when that answer has normally been taken.
            let half_way = pacer.release(k).saturating_sub(tick_ns / 2);
            poll_until(&pacer, half_way, opts.poll_ns, plant, ports, &mut stamps)?;
            next_check = now_ns() + CHECK_NS;
            if let Some(why) = controller_gone(ports, peers, k)? {
                plant.controller_lost();
                lost = Some(why);
            }
        }
        poll_until(
            &pacer,
            pacer.release(k),
            opts.poll_ns,
            plant,
            ports,
            &mut stamps,
        )?;
        let lateness = pacer.wait(k);
        let behind = pacer.stalled_ticks(lateness);
        if behind > 0 {
            stall(plant, ports, &mut stamps, &pacer, behind, progress)?;
            previous_missed = progress.missed_cycles;
            continue;
        }
        take_commands(&pacer, plant, ports, &mut stamps)?;
        // A dead controller's force is zero from this tick on (its last commands, taken above,
        // are recorded but not applied): one poll of its pidfd, ~0.6 us.
        if lost.is_none()
            && let Some(why) = peers.controller_dead(k)
        {
            plant.controller_lost();
            lost = Some(why);
        }
        // The actual release (nominal + lateness): what is due is decided now.
        take_params(plant, &mut ports.params)?;
        let released = now_ns();
        let m = plant.sense_at(released);
        stamps.sensed.put(m.seq, released);
        publish_due(plant, ports, &mut stamps)?;
        let rec = plant.finish_tick_at(released);
        stamps.count_misses(&rec, previous_missed, plant.done());
        previous_missed = rec.missed_cycles;
        let fresh = rec.command_seq.is_some() && rec.command_seq != previous_command;
        previous_command = rec.command_seq;
        let now = now_ns();
        let timing = stamps.truth_timing(&rec, fresh, released, lateness, now);
        ports.truth.send(&PlantTruth::from_record(&rec, timing))?;
        progress.ticks += 1;
        progress.missed_cycles = rec.missed_cycles;
        progress.finished_ns = now;
        watch_trip(plant, &mut ports.events, progress, tick_ns)?;
        report_changes(plant, &mut ports.events, tick_ns)?;
        if let Some(why) = lost {
            return Err(ControllerLost(why).into());
        }
        if let Some(r) = throttle.observe(now, rec.missed_cycles, progress.overruns, lateness) {
            announce(&mut ports.events, &r, rec.t_ns)?;
        }
        // A controller whose publisher is gone is lost at once (cheap); one that stopped or
        // died is found at the next check (above). Either way the next tick has zero force.
        if ports.command.rx.publisher_count() == 0 {
            plant.controller_lost();
            lost = Some(format!(
                "the controller is gone (at tick {k}): its command publisher left"
            ));
        }
    }
    if let Some(r) = throttle.flush(progress.missed_cycles, progress.overruns) {
        announce(
            &mut ports.events,
            &r,
            progress.ticks.saturating_sub(1) * tick_ns,
        )?;
    }
    if let Some(why) = lost {
        return Err(ControllerLost(why).into());
    }
    Ok(End::Finished)
}

/// Passes the `n` ticks from the current one as a stall (see the module docs), woken late for
/// the first of them.
fn stall<R: Rig>(
    plant: &mut PlantLoop<R>,
    ports: &mut PlantPorts,
    stamps: &mut Stamps,
    pacer: &Pacer,
    n: u64,
    progress: &mut Progress,
) -> Result<()> {
    let woke = now_ns();
    let woke_late_ns = woke.saturating_sub(pacer.release(plant.tick()));
    let mut missed = progress.missed_cycles;
    let misses = &mut stamps.misses;
    let sensed = &stamps.sensed;
    let st = plant.stall(n, |rec| {
        // A stalled tick's miss is the plant's own, whatever its answer does.
        misses.stalled(rec.missed_cycles - missed);
        missed = rec.missed_cycles;
        let timing = TruthTiming {
            stamp_ns: now_ns(),
            u_age_ns: rec
                .command_seq
                .and_then(|q| sensed.get(q))
                .map_or(0, |st| woke.saturating_sub(st)),
            tick_lateness_ns: woke.saturating_sub(pacer.release(rec.tick)),
            round_trip_ns: 0,
            segments: Segments::default(),
            missed_by_cause: misses.counts(),
        };
        ports.truth.send(&PlantTruth::from_record(rec, timing))
    })?;
    progress.ticks += st.ticks;
    progress.overruns += st.ticks;
    progress.missed_cycles = missed;
    if plant.done() {
        stamps.misses.finish();
    }
    progress.finished_ns = now_ns();
    let e = stall_event(&st, woke_late_ns, pacer.period_ns());
    eprintln!("plant-proc: stall: {}", e.text_str());
    ports.events.send(e)?;
    Ok(())
}

/// Takes every command pending on the link, stamped with its receive time, and takes its round
/// trip apart (the answered measurement's tick is its seq, released nominally by `pacer`).
fn take_commands<R: Rig>(
    pacer: &Pacer,
    plant: &mut PlantLoop<R>,
    ports: &mut PlantPorts,
    stamps: &mut Stamps,
) -> Result<()> {
    let join = if stamps.controller_remote {
        Segments::across_hosts
    } else {
        Segments::from_stamps
    };
    while let Some(c) = ports.command.try_recv()? {
        let recv = now_ns();
        let q = c.answers_seq;
        stamps.received.put(q, recv);
        let command = Command::from(&c);
        let nominal_release_ns = pacer.release(q);
        let segments = join(&TripStamps {
            nominal_release_ns,
            // Older than the ring (a stall of seconds): its wake holds all the wait.
            published_ns: stamps.published.get(q).unwrap_or(nominal_release_ns),
            controller_recv_ns: c.recv_stamp_ns,
            controller_send_ns: c.send_stamp_ns,
            taken_ns: recv,
        });
        stamps.segments.put(q, segments);
        stamps
            .misses
            .taken(q, (!command.missed).then_some(segments));
        plant.submit_at(command, recv);
    }
    Ok(())
}

/// Publishes every measurement due now, and notifies for each.
fn publish_due<R: Rig>(
    plant: &mut PlantLoop<R>,
    ports: &mut PlantPorts,
    stamps: &mut Stamps,
) -> Result<()> {
    while let Some(m) = plant.deliver_at(now_ns()) {
        let stamp = now_ns();
        stamps.published.put(m.seq, stamp);
        ports
            .measurement
            .send(&Measurement::from_measured(&m, stamp))?;
        ports.measurement_ready.notify()?;
    }
    Ok(())
}

/// Takes commands every `poll_ns`, and publishes delayed measurements when they fall due,
/// until the next wake-up would pass `until_ns`. Receive stamps are accurate to about
/// `poll_ns` (plus the timer slack).
///
/// Not a wait on `command.ready`: iceoryx2's timed listener wait is a socket receive timeout,
/// which Linux rounds up to whole jiffies (measured here: never under ~8 ms, in 4 ms steps), so
/// it would make the plant late by several periods.
fn poll_until<R: Rig>(
    pacer: &Pacer,
    until_ns: u64,
    poll_ns: u64,
    plant: &mut PlantLoop<R>,
    ports: &mut PlantPorts,
    stamps: &mut Stamps,
) -> Result<()> {
    loop {
        take_commands(pacer, plant, ports, stamps)?;
        publish_due(plant, ports, stamps)?;
        let now = now_ns();
        let poll = (poll_ns > 0).then(|| now + poll_ns);
        let next = match (poll, plant.next_delivery()) {
            (Some(p), Some(d)) => p.min(d),
            (p, d) => match p.or(d) {
                Some(n) => n,
                None => return Ok(()),
            },
        };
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
